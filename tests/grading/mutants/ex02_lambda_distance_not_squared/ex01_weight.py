"""Correct ex01_weight, taken from the reference (the wrong module of this folder is ex02_reference.py)."""
from mps.reference import weight  # noqa: F401
