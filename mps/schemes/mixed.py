"""Tanaka & Masunaga's (2010) mixed source: density and divergence
(`mps.physics.pressure.mixed_source_term`, the divergence by
`mps.physics.operators.divergence`)."""
from __future__ import annotations

from mps.physics import operators as ops
from mps.physics import pressure as ppe
from mps.schemes import SourceTerm
from mps.schemes.common import velocity_terms


def numpy_source(pairs_lap, bc, n_star, kind, vel_star, params, consts, dt):
    pairs_n, u = velocity_terms(pairs_lap, kind, vel_star, params)
    div = ops.divergence(pairs_n, u, params.re_n, consts.n0_n, len(kind))
    return ppe.mixed_source_term(bc, n_star, consts.n0_n, div, dt, params.mixed_weight)


#: computed whole by the fused kernel with its ``mixed`` switch on
TERM = SourceTerm("mixed", numpy_source, fused="mixed", reads=("mixed_weight",))
