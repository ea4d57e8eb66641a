"""The HS source plus Khayyer & Gotoh's (2011) error-compensating source
(`mps.physics.pressure.hs_source_term` + `ecs_term`; compiled: `mps.fast.stages.hs_source`
with ``ecs``)."""
from __future__ import annotations

import functools

from mps.physics import pressure as ppe
from mps.schemes import SourceTerm
from mps.schemes import hs


def numpy_source(pairs_lap, bc, n_star, kind, vel_star, params, consts, dt):
    dndt = hs.number_density_rate(pairs_lap, kind, vel_star, params)
    b = ppe.hs_source_term(bc, dndt, consts.n0_n, dt)
    return b + ppe.ecs_term(bc, n_star, dndt, consts.n0_n, dt)


TERM = SourceTerm("hs-ecs", numpy_source, fused="textbook",
                  compiled=functools.partial(hs.compiled, ecs=True))
