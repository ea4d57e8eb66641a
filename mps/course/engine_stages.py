"""The engine's own functions under the exercises' signatures: what a lesson uses where it
needs a stage that is already solved (a plot drawn before the student has written
``ex01_weight``, the stages of lesson 07b's step not written yet, a comparison "yours
against the engine").

This is the engine (`mps.physics`), called on a cloud in which every particle is fluid
and every pair counts, as the exercises define it; it ships with the student edition
(`python -m lessons.release`).  The grader's oracle, `mps.course.solutions`, is not
this module and is not shipped: it checks every input and is what a submission is
graded against.

| function | the engine's function | equation |
|---|---|---|
| `weight`, `reference_density`, `reference_lambda` | `mps.physics.kernel` | (5), (4), (7) |
| `number_density`, `gradient`, `laplacian` | `mps.physics.operators` | n_i, (3), (6) |
| `assemble`, `solve`, `pressure` | `mps.physics.pressure` (no compressibility term, no doubled diagonal) | (8) |
| `predict`, `correct` | `mps.physics.step` | (2), (3) with P-hat |
"""
from __future__ import annotations

import numpy as np

from mps.physics import operators as ops
from mps.physics import pressure as ppe
from mps.physics import step as stp
from mps.physics.kernel import reference_density, reference_lambda, weight
from mps.physics.kinds import FLUID
from mps.physics.neighbors import neighbor_pairs

__all__ = ["weight", "reference_density", "reference_lambda", "number_density", "gradient",
           "laplacian", "assemble", "solve", "pressure", "predict", "correct"]


def _fluid(n):
    return np.full(n, FLUID, dtype=np.int8)


def number_density(pos, re):
    """n_i = sum_{j != i} w(r_ij), Eq. (5)'s weight: `mps.physics.operators.number_density`."""
    cloud = np.asarray(pos, dtype=float)
    return ops.number_density(neighbor_pairs(cloud, re), re, cloud.shape[0])


def gradient(pos, phi, re, n0):
    """Eq. (3) at every particle: `mps.physics.operators.gradient`."""
    cloud = np.asarray(pos, dtype=float)
    return ops.gradient(neighbor_pairs(cloud, re), np.asarray(phi, dtype=float), re, n0,
                        cloud.shape[0])


def laplacian(pos, phi, re, n0, lam):
    """Eq. (6) at every particle (scalar or vector field): `mps.physics.operators.laplacian`."""
    cloud = np.asarray(pos, dtype=float)
    return ops.laplacian(neighbor_pairs(cloud, re), np.asarray(phi, dtype=float), re, n0, lam,
                         cloud.shape[0])


def _classes(cloud, re_n, n0_n, beta):
    pairs = neighbor_pairs(cloud, re_n)
    n_star = ops.number_density(pairs, re_n, cloud.shape[0])
    return n_star, ppe.classify(_fluid(cloud.shape[0]), n_star, n0_n, beta)


def assemble(pos, dt, rho, beta, re_n, n0_n, re_lap, n0_lap, lam, gamma=1.0):
    """Eq. (8) as the system (A, b, inner): `mps.physics.pressure.assemble` with the
    free-surface test, the source and the rows of the engine, no compressibility term and
    every row counted as connected (the exercise's form, lesson 06a)."""
    cloud = np.asarray(pos, dtype=float)
    n_star, bc = _classes(cloud, re_n, n0_n, beta)
    source = ppe.source_term(bc, n_star, n0_n, dt, gamma)
    system = ppe.assemble(neighbor_pairs(cloud, re_lap), bc, source, n0_lap, lam, re_lap, rho,
                          dt, 0.0, np.ones(cloud.shape[0], dtype=bool))
    return system.dense(), np.asarray(system.b, dtype=float), system.rows.astype(np.int64)


def solve(A, b, inner, n):
    """The pressures of all ``n`` particles from the system: the engine's dense solve
    (`mps.physics.pressure.solve_dense` does the same), 0 where not an unknown."""
    out = np.zeros(int(n))
    rows = np.asarray(inner, dtype=np.int64)
    if rows.size:
        out[rows] = np.linalg.solve(np.asarray(A, dtype=float), np.asarray(b, dtype=float))
    return out


def pressure(pos, dt, rho, beta, re_n, n0_n, re_lap, n0_lap, lam, gamma=1.0):
    """Eq. (8) solved, ``solve(*assemble(...), N)``; a ValueError where some inner particle
    has no chain of neighbours to the free surface (`mps.physics.pressure.dirichlet_connected`:
    Eq. (8) alone is singular there)."""
    cloud = np.asarray(pos, dtype=float)
    _, bc = _classes(cloud, re_n, n0_n, beta)
    reach = ppe.dirichlet_connected(neighbor_pairs(cloud, re_lap), bc)
    cut = np.flatnonzero((bc == ppe.INNER) & ~reach)
    if cut.size:
        raise ValueError(f"pos: {cut.size} inner particle(s) (e.g. index {int(cut[0])}) have "
                         f"no chain of neighbours within re_lap to a free-surface particle "
                         f"(n < beta n0_n); Eq. (8) has no Dirichlet boundary there and the "
                         f"system is singular")
    return solve(*assemble(cloud, dt, rho, beta, re_n, n0_n, re_lap, n0_lap, lam, gamma),
                 cloud.shape[0])


def predict(pos, vel, dt, nu, g, re, n0, lam):
    """Eq. (2) without pressure: `mps.physics.step.viscosity_and_gravity`, then
    `mps.physics.step.predict`; returns (r*, u*)."""
    cloud = np.asarray(pos, dtype=float)
    u = np.asarray(vel, dtype=float)
    kind = _fluid(cloud.shape[0])
    a = stp.viscosity_and_gravity(neighbor_pairs(cloud, re), u, kind, nu,
                                  np.asarray(g, dtype=float), re, n0, lam)
    return stp.predict(cloud, u, a, kind, dt)


def correct(pos, vel, p, dt, rho, re, n0):
    """Eq. (3) with the minimum pressure P-hat, then Eq. (2)'s pressure part:
    `mps.physics.pressure.minimum_pressure`, `mps.physics.step.correct`."""
    cloud = np.asarray(pos, dtype=float)
    pairs = neighbor_pairs(cloud, re)
    p = np.asarray(p, dtype=float)
    everyone = np.ones(cloud.shape[0], dtype=bool)
    return stp.correct(pairs, cloud, np.asarray(vel, dtype=float), p,
                       ppe.minimum_pressure(pairs, p, everyone), _fluid(cloud.shape[0]), rho,
                       re, n0, dt)
