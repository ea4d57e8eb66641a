"""MUTANT ex01_not_elementwise: `if r < re:` works for one number, not for arrays.

A deliberately wrong ex01_weight.py; every other module of this folder is correct.
"""
def weight(r, re):
    if r < re:
        return re / r - 1.0
    return 0.0
