"""`mps.course.engine_stages` (the engine's functions under the exercises' signatures, what
the lessons use in the student edition) against an independent implementation: the
grader's plain-loop alternatives (tests/grading/alternatives/plain_loops, pair by pair in
pure Python, written apart from the engine).

Tolerance 1e-9 of the result's scale, the grader's RTOL (tests/grading/grading_support.py:
sums of at most ~30 terms in another order differ by ~1e-14 of the largest; every real
mistake changes results by more than 1e-4), and 1e-8 for the solved pressure (a linear
solve: condition number below ~1e4 times rounding).
"""
from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import numpy as np
import pytest

from mps.course import engine_stages as E

LOOPS = Path(__file__).resolve().parents[1] / "grading" / "alternatives" / "plain_loops"
L0 = 0.02
RE, RE_LAP = 2.1 * L0, 3.1 * L0


@pytest.fixture(scope="module")
def loops():
    sys.path.insert(0, str(LOOPS))
    # the folder's own modules (helpers, ex01_weight, ...) by their names, as a student's
    saved = {k: sys.modules.pop(k) for k in [m for m in sys.modules
                                             if m == "helpers" or m.startswith("ex0")]}
    mods = {}
    try:
        for p in sorted(LOOPS.glob("ex*.py")):
            spec = importlib.util.spec_from_file_location(f"loops_{p.stem}", p)
            m = importlib.util.module_from_spec(spec)
            spec.loader.exec_module(m)
            mods[p.stem[:4]] = m
    finally:
        sys.path.remove(str(LOOPS))
        for k in [m for m in sys.modules if m == "helpers" or m.startswith("ex0")]:
            del sys.modules[k]
        sys.modules.update(saved)
    return mods


def _cloud(seed, nx=8, ny=6, amp=0.15):
    ix, iy = np.meshgrid(np.arange(nx), np.arange(ny), indexing="ij")
    pos = np.column_stack([ix.ravel(), iy.ravel()]).astype(float) * L0
    return pos + np.random.default_rng(seed).uniform(-amp, amp, pos.shape) * L0


def _close(got, want, rtol=1e-9):
    got, want = np.asarray(got, float), np.asarray(want, float)
    assert got.shape == want.shape
    scale = max(float(np.max(np.abs(want))), 1e-300) if want.size else 1.0
    assert np.max(np.abs(got - want), initial=0.0) <= rtol * scale


def _constants():
    return (E.reference_density(L0, RE), E.reference_density(L0, RE_LAP),
            E.reference_lambda(L0, RE_LAP))


@pytest.mark.parametrize("seed", [0, 1])
def test_operators_match_plain_loops(loops, seed):
    pos = _cloud(seed)
    rng = np.random.default_rng(10 + seed)
    phi, vel = rng.uniform(-1, 1, len(pos)), rng.normal(0, 0.1, (len(pos), 2))
    n0, n0_lap, lam = _constants()
    _close(E.reference_density(L0, RE), loops["ex02"].reference_density(L0, RE))
    _close(E.reference_lambda(L0, RE_LAP), loops["ex02"].reference_lambda(L0, RE_LAP))
    r = np.linspace(0.1, 1.5, 15) * RE
    _close(E.weight(r, RE), loops["ex01"].weight(r, RE))
    _close(E.number_density(pos, RE), loops["ex03"].number_density(pos, RE))
    _close(E.gradient(pos, phi, RE, n0), loops["ex04"].gradient(pos, phi, RE, n0))
    _close(E.laplacian(pos, vel, RE_LAP, n0_lap, lam),
           loops["ex05"].laplacian(pos, vel, RE_LAP, n0_lap, lam))


@pytest.mark.parametrize("seed", [2, 3])
def test_pressure_and_step_stages_match_plain_loops(loops, seed):
    pos = _cloud(seed, 9, 7, amp=0.05) * 0.99          # squeezed: inner particles exist
    vel = np.random.default_rng(20 + seed).normal(0, 0.1, pos.shape)
    n0, n0_lap, lam = _constants()
    args = (pos, 1e-3, 1000.0, 0.97, RE, n0, RE_LAP, n0_lap, lam, 1.0)
    A, b, inner = E.assemble(*args)
    A2, b2, inner2 = loops["ex06"].assemble(*args)
    assert len(inner) > 5 and np.array_equal(inner, inner2)
    _close(A, A2)
    _close(b, b2)
    P = E.pressure(*args)
    _close(P, loops["ex07"].solve(A2, b2, inner2, len(pos)), rtol=1e-8)
    g = np.array([0.0, -9.81])
    for got, want in zip(E.predict(pos, vel, 1e-3, 1e-6, g, RE_LAP, n0_lap, lam),
                         loops["ex08"].predict(pos, vel, 1e-3, 1e-6, g, RE_LAP, n0_lap, lam)):
        _close(got, want)
    for got, want in zip(E.correct(pos, vel, P, 1e-3, 1000.0, RE, n0),
                         loops["ex09"].correct(pos, vel, P, 1e-3, 1000.0, RE, n0)):
        _close(got, want)


def test_pressure_refuses_a_region_without_free_surface():
    """A tightly packed 3 x 3 cluster: n > beta n0 everywhere, no Dirichlet boundary."""
    ix, iy = np.meshgrid(np.arange(3), np.arange(3))
    pos = 0.3 * L0 * np.column_stack([ix.ravel(), iy.ravel()]).astype(float)
    n0, n0_lap, lam = _constants()
    with pytest.raises(ValueError, match="no chain of neighbours"):
        E.pressure(pos, 1e-3, 1000.0, 0.97, RE, n0, RE_LAP, n0_lap, lam)
