"""Khayyer & Gotoh's (2009) higher-order source (Dn/Dt)*/(n0 dt)
(`mps.physics.pressure.hs_source_term`, the rate by
`mps.physics.operators.number_density_rate`; compiled: `mps.fast.stages.hs_source`)."""
from __future__ import annotations

from mps.physics import operators as ops
from mps.physics import pressure as ppe
from mps.schemes import SourceTerm
from mps.schemes.common import velocity_terms


def number_density_rate(pairs_lap, kind, vel_star, params):
    pairs_n, u = velocity_terms(pairs_lap, kind, vel_star, params)
    return ops.number_density_rate(pairs_n, u, params.re_n, len(kind))


def numpy_source(pairs_lap, bc, n_star, kind, vel_star, params, consts, dt):
    dndt = number_density_rate(pairs_lap, kind, vel_star, params)
    return ppe.hs_source_term(bc, dndt, consts.n0_n, dt)


def compiled(pos, vel, kind, bc, off, offn, nbr, inv, params, consts, dt, n_star, b,
             ecs=False):
    """The inner rows of ``b`` replaced by the HS source (serial kernel, also on threads)."""
    from mps.fast import stages
    stages.hs_source(pos, vel, kind, bc, off, offn, nbr, inv, params.re_n, consts.n0_n, dt,
                     n_star, ecs, b)


TERM = SourceTerm("hs", numpy_source, fused="textbook", compiled=compiled)
