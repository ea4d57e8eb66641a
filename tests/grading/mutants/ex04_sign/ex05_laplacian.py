"""Correct ex05_laplacian, taken from the reference (the wrong module of this folder is ex04_gradient.py)."""
from mps.reference import laplacian  # noqa: F401
