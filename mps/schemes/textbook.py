"""The textbook's PPE source: gamma/dt^2 (n* - n0)/n0 (`mps.physics.pressure.source_term`)."""
from __future__ import annotations

from mps.physics import pressure as ppe
from mps.schemes import SourceTerm


def numpy_source(pairs_lap, bc, n_star, kind, vel_star, params, consts, dt):
    return ppe.source_term(bc, n_star, consts.n0_n, dt, params.gamma)


#: computed whole by the fused kernel (`mps.fast.stages.number_density_and_source`)
TERM = SourceTerm("textbook", numpy_source, fused="textbook", reads=("gamma",))
