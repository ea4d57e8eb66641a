"""Particle interaction models, written as sums over neighbour pairs (numpy reference).

Each function takes the ordered neighbour pairs (`mps.physics.neighbors.Pairs`) over which its
sum runs, so the caller decides which particles count as j (e.g. "non-dummy neighbours").
A sum over j != i becomes ``np.bincount(pairs.i, weights=..., minlength=n)``.
d = 2 throughout (a 2D engine).
"""
from __future__ import annotations

import numpy as np

from mps.physics.kernel import weight, hl_weight

DIM = 2


def _sum_over_j(pairs, values, n):
    """Sigma_{j != i} values_ij, for every i (rows of a length-n result)."""
    return np.bincount(pairs.i, weights=values, minlength=n)


def _difference(phi, pairs):
    """phi_j - phi_i for every pair (phi a 1-d array)."""
    d = phi.take(pairs.j)
    d -= phi.take(pairs.i)
    return d


def number_density(pairs, re: float, n: int) -> np.ndarray:
    """Particle number density n_i = Sigma_{j != i} w(|r_j - r_i|), Eq. (5)'s weight.

    The same sum as Eq. (4), evaluated at the current positions instead of the lattice.
    """
    return _sum_over_j(pairs, weight(pairs.r, re), n)


def gradient(pairs, phi: np.ndarray, re: float, n0: float, n: int,
             phi_i: np.ndarray | None = None) -> np.ndarray:
    """Eq. (3): gradient model <grad phi>_i = (d/n0) Sigma (phi_j - phi_i)/r_ij^2 (r_j - r_i) w(r_ij).

    ``phi_i`` replaces phi_i in the difference when given: the textbook passes the
    neighbourhood minimum pressure P-hat_i there, which keeps every term repulsive.
    Returns an (n, 2) array.
    """
    phi = np.asarray(phi, dtype=float)
    own = phi if phi_i is None else np.asarray(phi_i, dtype=float)
    f = phi.take(pairs.j)
    f -= own.take(pairs.i)
    f = f / (pairs.r * pairs.r) * weight(pairs.r, re)
    gx = _sum_over_j(pairs, f * pairs.dx, n)
    gy = _sum_over_j(pairs, f * pairs.dy, n)
    return (DIM / n0) * np.column_stack([gx, gy])


def laplacian(pairs, phi: np.ndarray, re: float, n0: float, lambda0: float,
              n: int) -> np.ndarray:
    """Eq. (6): Laplacian model <lap phi>_i = (2d/(lambda0 n0)) Sigma (phi_j - phi_i) w(r_ij).

    ``phi`` has shape (n,) for a scalar field or (n, 2) for a vector field (velocity).
    ``n0`` and ``lambda0`` are those of the Laplacian's own radius (3.1 l0).
    """
    phi = np.asarray(phi, dtype=float)
    w = weight(pairs.r, re)
    coef = 2 * DIM / (lambda0 * n0)
    if phi.ndim == 1:
        return coef * _sum_over_j(pairs, _difference(phi, pairs) * w, n)
    # component by component: gathers from a contiguous column are much faster
    return coef * np.column_stack([_sum_over_j(pairs, _difference(
        np.ascontiguousarray(phi[:, k]), pairs) * w, n) for k in range(phi.shape[1])])


def laplacian_coefficients(r, re: float, n0: float, lambda0: float, form: str = "textbook"):
    """The pair coefficients c_ij of a Laplacian model <lap phi>_i = Sigma c_ij (phi_j - phi_i).

    ``form`` 'textbook': Eq. (6), c = 2d/(lambda0 n0) w(r) (the PPE's and the viscosity's);
    'higher-order': Khayyer & Gotoh's higher-order Laplacian (HL; Applied Ocean Research
    32 (2010) 124-131) in its 2D form c = (1/n0) (d^2w/dr^2 - (1/r) dw/dr) = 3 re/(n0 r^3)
    (`mps.physics.kernel.hl_weight`), with ``n0`` of the same radius.

    What was checked and what was not: the kernel (the derivatives of the weight (5)) is
    checked against a finite difference of `mps.physics.kernel.weight`
    (tests/schemes/test_schemes.py); the constant 1/n0 is the model as it is usually quoted, not
    verified against the paper's text (not available here).  It is not normalised like
    (6) by (7): on the square lattice (re = 3.1 l0) it gives 1.86 times the Laplacian of
    |r|^2 (1.5 times in the continuum limit).  A variant normalised to be exact there
    (2d/sum_lattice(r^2 3re/r^3) in place of 1/n0) was measured and left out: it did not
    lower the HS+ECS still tank's noise (65% -> 66%), while the quoted constant does (65%
    -> 27%, issue 18): with the HS source, whose Dn/Dt is 1.42 x -n0 div u on the
    lattice, a stronger Laplacian removes less of the divergence per step, which damps
    the step-to-step overshoot (lag-1 correlation of the bed pressure -0.69) that makes
    HS noisy.  A steady pressure is set by the force balance, not by this constant (the
    tank's mean stays hydrostatic); both models are exact (zero) for linear fields on a
    full neighbourhood."""
    if form == "textbook":
        return (2 * DIM / (lambda0 * n0)) * weight(r, re)
    if form == "higher-order":
        return hl_weight(r, re) / n0
    raise ValueError(f"laplacian={form!r} is not allowed; laplacian must be one of "
                     f"'textbook', 'higher-order'")


def divergence(pairs, u: np.ndarray, re: float, n0: float, n: int) -> np.ndarray:
    """Divergence model <div u>_i = (d/n0) Sigma (u_j - u_i).(r_j - r_i)/r_ij^2 w(r_ij).

    The companion of Eq. (3); used by the 'mixed' source term (not in the paper).
    """
    u = np.asarray(u, dtype=float)
    dux = _difference(np.ascontiguousarray(u[:, 0]), pairs)
    duy = _difference(np.ascontiguousarray(u[:, 1]), pairs)
    f = (dux * pairs.dx + duy * pairs.dy) / (pairs.r * pairs.r) * weight(pairs.r, re)
    return (DIM / n0) * _sum_over_j(pairs, f, n)


def number_density_rate(pairs, u: np.ndarray, re: float, n: int) -> np.ndarray:
    """The time derivative of the number density, Dn_i/Dt = Sigma_{j != i} Dw(r_ij)/Dt.

    Khayyer & Gotoh, Coastal Eng. 56 (2009) 419-440, the higher-order source (HS): the
    weight (5) w = re/r - 1 differentiated along the motion, dw/dr = -re/r^2 and
    dr_ij/dt = (r_j - r_i).(u_j - u_i)/r_ij, so

        Dn_i/Dt = -Sigma_{j != i} re/r_ij^3 ((x_j - x_i)(u_j - u_i) + (y_j - y_i)(v_j - v_i))

    (positive where particles approach: the density is rising).  ``u`` has shape (n, 2);
    the caller decides which velocities count (the pressure stage passes u* of fluid
    particles and zero for walls).  It is the exact rate of change of `number_density`
    under the motion r -> r + t u at t = 0, which tests/schemes/test_schemes.py checks against a
    finite difference of `number_density`.
    """
    u = np.asarray(u, dtype=float)
    dux = _difference(np.ascontiguousarray(u[:, 0]), pairs)
    duy = _difference(np.ascontiguousarray(u[:, 1]), pairs)
    inside = pairs.r < re
    f = np.where(inside, -re / (pairs.r * pairs.r * pairs.r), 0.0)
    return _sum_over_j(pairs, f * (dux * pairs.dx + duy * pairs.dy), n)


def gradient_cmps(pairs, p: np.ndarray, re: float, n0: float, n: int) -> np.ndarray:
    """The antisymmetric, momentum-conserving pressure gradient of the CMPS method
    (Khayyer & Gotoh, Coastal Eng. J. 50 (2008) 179-207), in the form implemented here:

        <grad P>_i = (d/n0) Sigma_{j != i} (P_i + P_j) / r_ij^2 (r_j - r_i) w(r_ij)

    The pair term is antisymmetric in i and j (the force of j on i is minus that of i on
    j, along r_ij), so the pressure forces conserve linear and angular momentum exactly.
    Every pair pushes apart, as the textbook gradient (3) with (P_j - P-hat_i) does,
    because P >= 0 after `mps.physics.pressure.clip_negative`.  On a full neighbourhood of
    a regular lattice Sigma_j (r_j - r_i) w/r^2 = 0, so the P_i term drops out and the
    sum is Eq. (3) itself: exact for a linear field, like (3) (tests/schemes/test_schemes.py).
    Returns an (n, 2) array.

    Why not the form with P-hat: the published pair term is usually quoted as
    (P_i + P_j) - (P-hat_i + P-hat_j).  With P-hat the textbook's neighbourhood minimum
    (`mps.physics.pressure.minimum_pressure`), on a full lattice neighbourhood that sum
    is the gradient of (P - P-hat); for a linear field P - P-hat is a constant, so it has
    no gradient at all where (3) is exact (the still tank, H/l0 = 10, then settled at
    +74% of hydrostatic on the bed, with a spread of 120%: measured, issue 18).  The same
    holds for any P-hat that varies with position (the pairwise min(P_i, P_j) gives
    |P_i - P_j|, zero on a lattice too): an antisymmetric pair term (P_i + P_j - 2 m_ij)
    is exact for linear fields only if m is locally constant, and m = 0 is the choice
    that keeps every pair repulsive.  The paper's own text was not available to check
    how its P-hat is defined; the form here is derived from these two requirements
    (antisymmetry, exactness for a linear field) and is the plain symmetric form that
    public MPS codes also offer (e.g. polymps' pressure-gradient type (P_j + P_i)).
    Near a free surface (a truncated neighbourhood) the P_i term does not vanish: there
    it is first order wrong, like SPH's symmetric gradient, but P_i is small there.
    """
    p = np.asarray(p, dtype=float)
    f = p.take(pairs.i) + p.take(pairs.j)
    f = f / (pairs.r * pairs.r) * weight(pairs.r, re)
    gx = _sum_over_j(pairs, f * pairs.dx, n)
    gy = _sum_over_j(pairs, f * pairs.dy, n)
    return (DIM / n0) * np.column_stack([gx, gy])
