"""What the velocity-based source terms share: the pairs within re_n and u* of the fluid."""
from __future__ import annotations

import numpy as np

from mps.physics.kinds import FLUID


def velocity_terms(pairs_lap, kind, vel_star, params):
    """(pairs within re_n, velocity with u* of fluid particles and zero for walls)."""
    pairs_n = pairs_lap.within(params.re_n)
    u = np.where((kind == FLUID)[:, None], vel_star, 0.0)
    return pairs_n, u
