"""Correct ex06_predict, taken from the reference (the wrong module of this folder is ex07_pressure.py)."""
from mps.reference import predict  # noqa: F401
