"""What the common mistakes give: the grader's deliberately wrong formulas.

Each function returns what a student who made that mistake gets on the same input, so that
``grading_support.expect_close`` can name the mistake (a ``diagnosis:`` line) instead of
only showing two different numbers.  Where a mistake is a change the oracle can express
(gamma = 1, another n0, the other radius) the oracle itself is called with it; the rest
are a few lines of numpy on all pairs (the inputs have at most ~120 particles).
Every mistake named here has a mutant in mutants/ whose message must show it.
"""
from __future__ import annotations

import numpy as np

from mps.course import solutions as R

D = 2   # dimensions


def _pairs(pos, re):
    """dx[i, j] = r_j - r_i, r[i, j], with r_ii = inf so that j = i drops out."""
    pos = np.asarray(pos, dtype=float)
    dx = pos[None, :, :] - pos[:, None, :]
    r = np.sqrt(np.sum(dx * dx, axis=-1))
    np.fill_diagonal(r, np.inf)
    return dx, r


# ---------------------------------------------------------------- ex01, ex02
def weight_without_cutoff(r, re):
    return re / np.asarray(r, float) - 1.0


def weight_without_minus_one(r, re):
    r = np.asarray(r, float)
    return np.where(r < re, re / r, 0.0)


def weight_squared(r, re):
    r = np.asarray(r, float)
    return np.where(r < re, (re / r - 1.0) ** 2, 0.0)


def _lattice(l0, re, half):
    k = np.arange(-half, half + 1)
    ix, iy = np.meshgrid(k, k)
    r = l0 * np.hypot(ix, iy).ravel()
    r = r[r > 0]
    return r, R.weight(r, re)


def lambda_with_r_not_r2(l0, re):
    r, w = _lattice(l0, re, int(np.ceil(re / l0)) + 1)
    return float(np.sum(r * w) / np.sum(w))


def n0_on_a_5x5_patch(l0, re):
    return float(np.sum(_lattice(l0, re, 2)[1]))


def lambda_on_a_5x5_patch(l0, re):
    r, w = _lattice(l0, re, 2)
    return float(np.sum(r * r * w) / np.sum(w))


# ---------------------------------------------------------------- ex03
def density_counting_neighbours(pos, re):
    _, r = _pairs(pos, re)
    return np.sum(r < re, axis=1).astype(float)


def density_half_pairs(pos, re):
    _, r = _pairs(pos, re)
    w = np.where(r < re, re / r - 1.0, 0.0)
    return np.sum(np.triu(w, k=1), axis=1)


def density_without_cutoff(pos, re):
    _, r = _pairs(pos, re)
    return np.sum(np.where(np.isfinite(r), re / r - 1.0, 0.0), axis=1)


# ---------------------------------------------------------------- ex04, ex05
def gradient_with_local_n(pos, phi, re, n0):
    """(d/n_i) instead of (d/n0): n_i of the particle itself, with the same re."""
    n = R.number_density(pos, re)
    with np.errstate(divide="ignore", invalid="ignore"):
        return R.gradient(pos, phi, re, n0) * np.where(n > 0, n0 / n, 0.0)[:, None]


def gradient_weight_of_r2(pos, phi, re, n0):
    """w(r_ij^2) instead of w(r_ij): the squared distance handed to the weight."""
    dx, r = _pairs(pos, re)
    r2 = r * r
    w = np.where(r2 < re, re / r2 - 1.0, 0.0)
    f = (phi[None, :] - phi[:, None]) / r2 * w
    return D / n0 * np.einsum("ij,ijk->ik", f, dx)


def gradient_over_r(pos, phi, re, n0):
    dx, r = _pairs(pos, re)
    w = np.where(r < re, re / r - 1.0, 0.0)
    f = (phi[None, :] - phi[:, None]) / r * w
    return D / n0 * np.einsum("ij,ijk->ik", f, dx)


def laplacian_with_local_n(pos, phi, re, n0, lam):
    n = R.number_density(pos, re)
    out = R.laplacian(pos, phi, re, n0, lam)
    scale = np.where(n > 0, n0 / np.where(n > 0, n, 1.0), 0.0)
    return out * (scale if out.ndim == 1 else scale[:, None])


# ---------------------------------------------------------------- ex08
def predict_gravity_subtracted(pos, vel, dt, nu, g, re, n0, lam):
    p, v = R.predict(pos, vel, dt, nu, g, re, n0, lam)
    return p - 2 * dt * dt * np.asarray(g), v - 2 * dt * np.asarray(g)


def predict_moved_with_old_velocity(pos, vel, dt, nu, g, re, n0, lam):
    _, v = R.predict(pos, vel, dt, nu, g, re, n0, lam)
    return pos + dt * vel, v


def predict_viscosity_sign(pos, vel, dt, nu, g, re, n0, lam):
    _, v = R.predict(pos, vel, dt, nu, g, re, n0, lam)
    wrong = 2 * (vel + dt * np.asarray(g)) - v      # u + dt (-nu lap u + g)
    return pos + dt * wrong, wrong


# ---------------------------------------------------------------- ex09
def correct_without_phat(pos, vel, p, dt, rho, re, n0):
    u = vel - dt / rho * R.gradient(pos, p, re, n0)
    return pos + dt * (u - vel), u


def correct_moved_with_full_velocity(pos, vel, p, dt, rho, re, n0):
    _, u = R.correct(pos, vel, p, dt, rho, re, n0)
    return pos + dt * u, u
