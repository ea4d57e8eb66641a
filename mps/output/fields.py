"""How a run's snapshot fields are stored, and what is said when they hold nothing.

Snapshots are stored as float32 (half the memory of the run's float64 state) when that
keeps the field: a field whose largest nonzero magnitude is below float32's smallest
normal number (1.2e-38: every value would underflow) or above its largest (3.4e38: it
would overflow) is stored as float64 instead, so that a run at
an extreme but allowed density, gravity or viscosity (``rho=1e-300`` gives pressures near
1e-298 Pa) does not come out as zeros.  `field_warnings` says when the stored fields are
all zero or not finite.
"""
from __future__ import annotations

import numpy as np

_F32 = np.finfo(np.float32)


def stored(a) -> np.ndarray:
    """``a`` as float32 if the field survives the conversion, else as float64."""
    a = np.asarray(a, dtype=float)
    mags = np.abs(a[np.isfinite(a)])
    top = mags.max() if mags.size else 0.0
    if top > 0 and (top < _F32.tiny or top > _F32.max):
        return a.copy()
    return a.astype(np.float32)


def field_warnings(result) -> list[str]:
    """Sentences for every stored snapshot field of the fluid (pressure ``p``, velocity
    ``vel``) that is zero at every frame after the first, or holds a NaN or infinity."""
    from mps.physics.kinds import FLUID
    snap = result.snapshots
    out = []
    if "kind" not in snap or len(snap.get("t", ())) < 2:
        return out
    fluid = np.asarray(snap["kind"])[1:] == FLUID
    if not fluid.any():
        return out
    for name, what in (("p", "pressure"), ("vel", "velocity")):
        if name not in snap:
            continue
        a = np.asarray(snap[name])[1:][fluid]
        if not np.all(np.isfinite(a)):
            out.append(f"the stored {what} ({name}) of the fluid holds NaN or infinite "
                       f"values")
        elif not np.any(a):
            out.append(f"every stored {what} ({name}) of the fluid is 0 at every frame "
                       f"after the first: check rho, g and nu (an extreme value leaves "
                       f"nothing to see)")
    return out
