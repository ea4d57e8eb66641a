"""The impact-capable pressure schemes of issue 18, each against an independent reference.

- HS (Khayyer & Gotoh 2009): its Dn/Dt is the exact time derivative of the number
  density (5) under the motion, checked against a central difference of
  `number_density` itself;
- ECS (Khayyer & Gotoh 2011): the two terms, evaluated by hand for one particle;
- CMPS (Khayyer & Gotoh 2008): the pressure forces conserve linear and angular momentum
  (Newton's third law, pair by pair), which the textbook gradient does not; its gradient
  of a linear field on a lattice is the analytic one; the still tank is hydrostatic;
- the quasi-compressible form: a pressure field that solves the incompressible system is
  its solution at every dt and every c (the textbook form pulls it towards 0 by a
  dt-dependent amount), and the still tank's bed pressure does not change with dt by more
  than its noise.
(numba = numpy for every option: tests/fast/test_backends.py; every scheme on the hard cases:
tests/driver/test_hard_cases.py and tests/driver/test_stability.py.)
"""
from __future__ import annotations

import numpy as np
import pytest

from mps.params import Params, SCHEMES, SOURCES, GRADIENTS
from mps.physics import operators as ops
from mps.physics import pressure as ppe
from mps.physics.kernel import reference_density
from mps.physics.neighbors import neighbor_pairs
from mps.physics.step import Constants, State, step, pressure_source
from mps.physics.kinds import FLUID
from mps.scenes import hydrostatic_tank
from mps.driver.simulate import run
from mps.validation import hydrostatic_errors, TANK_MEAN_BOUND


def _jittered_lattice(l0=0.02, n=12, jitter=0.15, seed=3):
    rng = np.random.default_rng(seed)
    ix, iy = np.meshgrid(np.arange(n), np.arange(n), indexing="ij")
    pos = l0 * np.column_stack([ix.ravel(), iy.ravel()]).astype(float)
    pos += jitter * l0 * rng.uniform(-1, 1, pos.shape)
    vel = rng.normal(0.0, 1.0, pos.shape)
    return pos, vel


def test_number_density_rate_is_the_time_derivative_of_the_number_density():
    """(Dn/Dt)_i = d/dt n_i(r + t u) at t = 0, the reference a central difference of
    `operators.number_density` with step h: its error is O(h^2 |u|^2 n''), below 1e-7 of
    the largest rate for h |u| ~ 1e-7 l0 (round-off of n ~ 1e-16 n0 / h is smaller still)."""
    l0, re = 0.02, 2.1 * 0.02
    pos, vel = _jittered_lattice(l0)
    n = len(pos)
    everyone = np.ones(n, bool)
    rate = ops.number_density_rate(neighbor_pairs(pos, re, everyone), vel, re, n)
    h = 1e-7 * l0
    nd = lambda p: ops.number_density(neighbor_pairs(p, re, everyone), re, n)
    fd = (nd(pos + h * vel) - nd(pos - h * vel)) / (2 * h)
    scale = float(np.max(np.abs(rate)))
    assert scale > 1.0
    assert np.max(np.abs(rate - fd)) <= 1e-6 * scale


def test_hs_source_is_positive_where_the_particles_approach():
    """A lattice compressed uniformly (u = -eps (r - centre)): every interior particle's
    density rises, so Dn/Dt > 0 and b = (Dn/Dt)/(n0 dt) > 0 -- the sign that makes a
    pressure peak (the textbook source's (n* - n0) > 0 does the same)."""
    l0, re, dt = 0.02, 2.1 * 0.02, 1e-3
    pos, _ = _jittered_lattice(l0, jitter=0.0)
    vel = -0.5 * (pos - pos.mean(axis=0))
    pairs = neighbor_pairs(pos, re, np.ones(len(pos), bool))
    rate = ops.number_density_rate(pairs, vel, re, len(pos))
    n0 = reference_density(l0, re)
    bc = np.full(len(pos), ppe.INNER, np.int8)
    b = ppe.hs_source_term(bc, rate, n0, dt)
    interior = np.all(np.abs(pos - pos.mean(axis=0)) < 3 * l0, axis=1)
    # on the perfect lattice Dn/Dt = eps sum_j re/r_ij: d/dt of sum w(r (1 - eps t))
    r = np.hypot(pairs.dx, pairs.dy)
    expect = 0.5 * np.bincount(pairs.i, weights=re / r, minlength=len(pos))
    assert np.all(b[interior] > 0)
    np.testing.assert_allclose(rate[interior], expect[interior], rtol=1e-12)


def test_ecs_terms_by_hand():
    """One inner particle, n = 1.01 n0, Dn/Dt = 2 /s, dt = 1 ms, n0 = 6.5396969620:
    |0.01| 2/(n0 1e-3) = 3.0583 and |1e-3 2/n0| 0.01/1e-6 = 3.0583 (the two terms are equal
    here by construction: both are |err| |rate| / (n0 dt)); a second particle with
    n = 0.99 n0 and Dn/Dt = -2 gets -6.1166 (the density and its rate both fall: suction);
    a particle with the density right and steady gets 0."""
    n0, dt = 6.5396969620, 1e-3
    bc = np.array([ppe.INNER, ppe.INNER, ppe.INNER, ppe.SURFACE], np.int8)
    n = np.array([1.01, 0.99, 1.0, 1.01]) * n0
    rate = np.array([2.0, -2.0, 0.0, 2.0])
    b = ppe.ecs_term(bc, n, rate, n0, dt)
    one = 0.01 * 2.0 / (n0 * dt)
    np.testing.assert_allclose(b, [2 * one, -2 * one, 0.0, 0.0], rtol=1e-12)
    assert abs(2 * one - 6.1166) < 1e-3


def test_cmps_gradient_conserves_momentum_the_textbook_one_does_not():
    """Forces F_i = -V grad P_i over a closed set of particles (every neighbour in the
    sum): the CMPS pair terms are antisymmetric and along r_ij, so sum F_i = 0 and
    sum r_i x F_i = 0 to round-off (1e-12 of sum |F|); the textbook form (P_j - P-hat_i)
    is not antisymmetric: its net force is a fraction of a percent of sum |F|."""
    l0, re = 0.02, 2.1 * 0.02
    pos, _ = _jittered_lattice(l0, jitter=0.2, seed=5)
    n = len(pos)
    rng = np.random.default_rng(7)
    p = 1000.0 + 500.0 * rng.random(n)
    pairs = neighbor_pairs(pos, re, np.ones(n, bool))
    phat = ppe.minimum_pressure(pairs, p, np.ones(n, bool))
    n0 = reference_density(l0, re)
    scale_of = lambda g: float(np.sum(np.hypot(g[:, 0], g[:, 1])))
    g = ops.gradient_cmps(pairs, p, re, n0, n)
    torque = float(np.sum(pos[:, 0] * g[:, 1] - pos[:, 1] * g[:, 0]))
    assert np.all(np.abs(g.sum(axis=0)) <= 1e-12 * scale_of(g))
    assert abs(torque) <= 1e-12 * scale_of(g) * l0 * 12
    t = ops.gradient(pairs, p, re, n0, n, phi_i=phat)
    # here 0.7% of sum |F|: nine orders of magnitude above the CMPS round-off
    assert np.max(np.abs(t.sum(axis=0))) > 1e-3 * scale_of(t)


def _tank_state(steps=40):
    scene = hydrostatic_tank(l0=0.05, height=0.3, width=0.3, compressibility=0.0)
    P = scene.params
    c = Constants.of(P)
    st = State(scene.pos.copy(), scene.vel.copy(), np.zeros(scene.n), scene.kind.copy())
    g = np.asarray(scene.gravity_dir) * P.g
    trace = {}
    for k in range(steps):
        trace = {}
        st, _ = step(st, P, c, g, scene.domain, P.dt, solver="dense", trace=trace)
    return scene, c, trace


@pytest.mark.parametrize("dt", [1e-3, 1e-4])
def test_quasi_compressible_form_keeps_an_incompressible_solution_at_every_dt(dt):
    """Take the last system of a settled tank, P0 its incompressible solution (c = 0,
    dense solve).  With P^k = P0 the quasi-compressible rows c (P - P^k)/dt^2 vanish at
    P = P0: the solution is P0 at every dt (to the dense solve's round-off, 1e-9).  The
    textbook form's c/dt^2 P pulls the solution towards 0 by an amount that grows as
    dt falls: more than 1% at c = 1e-7 and dt = 0.1 ms (c/dt^2 = 10 against a Laplacian
    diagonal of about 2d/(lambda0 rho) = 0.65 at l0 = 0.05 m)."""
    scene, c, tr = _tank_state()
    P = scene.params
    bc, b, conn = tr["classes"], tr["source"], tr["connected"]
    pairs = tr["pairs_pressure"]
    def solve(rhs, cq):
        return ppe.solve_dense(ppe.assemble(pairs, bc, rhs, c.n0_lap, c.lambda0, P.re_lap,
                                            P.rho, dt, cq, conn))
    s0 = ppe.assemble(pairs, bc, b, c.n0_lap, c.lambda0, P.re_lap, P.rho, dt, 0.0, conn)
    p0 = ppe.solve_dense(s0)
    assert len(p0) > 10 and np.max(p0) > 100.0
    full = np.zeros(len(bc))
    full[s0.rows] = p0
    cq = 1e-7
    b_q = b + ppe.quasi_compressible_term(bc, full, cq, dt)
    pq = solve(b_q, cq)
    np.testing.assert_allclose(pq, p0, rtol=0, atol=1e-9 * np.max(p0))
    pt = solve(b, cq)
    if dt <= 1e-4:
        assert np.max(np.abs(pt - p0)) > 1e-2 * np.max(p0)


def test_still_tank_pressure_does_not_change_with_dt_in_the_quasi_compressible_form():
    """The still tank (H/l0 = 10, 1 s) with the mixed source and c = 1e-6 (strong: an
    artificial sound speed of 32 m/s): in the quasi-compressible form the bed probe's
    time-mean at dt = 1 ms and 0.25 ms differ by less than its spread (the noise) and both
    are hydrostatic within that spread.  In the textbook form the same c lowers the mean
    by about 10% at both steps (the target density n0 (1 + c P) is a compressed column),
    more than its spread: the test can tell the forms apart."""
    out = {}
    for form in ("quasi-compressible", "textbook"):
        for dt in (1e-3, 2.5e-4):
            sc = hydrostatic_tank(l0=0.025, height=0.25, dt=dt, source="mixed",
                                  mixed_weight=0.02, compressibility=1e-6,
                                  compressibility_form=form)
            r = run(sc, 1.0, backend="numba", snapshot_interval=1.0)
            e = hydrostatic_errors(r)
            out[form, dt] = (e["error_mean"], e["error_std"])
    print(out)
    (m1, s1), (m2, s2) = out["quasi-compressible", 1e-3], out["quasi-compressible", 2.5e-4]
    assert abs(m1 - m2) <= min(s1, s2)
    assert abs(m1) <= s1 and abs(m2) <= s2
    for dt in (1e-3, 2.5e-4):
        m, s = out["textbook", dt]
        assert m < -s


def test_every_scheme_is_valid_params_and_bad_names_are_refused():
    for name, changes in SCHEMES.items():
        Params(**changes)
    assert set(s for ch in SCHEMES.values() for s in [ch.get("source", "textbook")]) \
        <= set(SOURCES)
    for bad in (dict(source="hs-ecs2"), dict(gradient="weird"),
                dict(compressibility_form="qc")):
        with pytest.raises(ValueError, match=list(bad)[0]):
            Params(**bad)
    assert GRADIENTS == ("textbook", "cmps")


def test_pressure_source_dispatch_matches_the_functions():
    """`step.pressure_source` is the sum of the named functions (its only job)."""
    scene, c, tr = _tank_state(5)
    P = scene.params
    bc, pairs, n_star = tr["classes"], tr["pairs_pressure"], tr["n_star"]
    kind, vel = scene.kind, tr["vel_star"]
    u = np.where((kind == FLUID)[:, None], vel, 0.0)
    rate = ops.number_density_rate(pairs.within(P.re_n), u, P.re_n, len(kind))
    hs = pressure_source("hs", pairs, bc, n_star, kind, vel, P, c, P.dt)
    ecs = pressure_source("hs-ecs", pairs, bc, n_star, kind, vel, P, c, P.dt)
    np.testing.assert_array_equal(hs, ppe.hs_source_term(bc, rate, c.n0_n, P.dt))
    np.testing.assert_allclose(ecs - hs, ppe.ecs_term(bc, n_star, rate, c.n0_n, P.dt),
                               rtol=1e-12, atol=1e-9 * np.max(np.abs(hs)))


@pytest.mark.parametrize("slope", [(0.0, -9810.0), (3000.0, -9810.0), (-2500.0, 700.0)])
def test_cmps_gradient_is_exact_for_a_linear_field_on_a_lattice(slope):
    """P = 20000 + a.r on a regular lattice (P > 0 everywhere, as after the clip): the CMPS
    gradient of every particle whose neighbourhood (2.1 l0) is full equals the analytic
    gradient a, to round-off (1e-9 of |a|).  Why exact: the pair term is P_i + P_j; the
    P_i part multiplies sum_j (r_j - r_i) w/r^2, zero on a full symmetric neighbourhood,
    and the P_j part is Eq. (3), which the lattice's isotropy (sum x^2 w/r^2 = sum y^2
    w/r^2 = n0/2, sum x y w/r^2 = 0) makes exact.  (The quoted form that also subtracts
    P-hat_i + P-hat_j gives the gradient of P - P-hat, a constant here: zero; see
    `operators.gradient_cmps`.)  The textbook gradient with P-hat is exact here too: the
    same reference checks both."""
    l0, re, n = 0.02, 2.1 * 0.02, 15
    ix, iy = np.meshgrid(np.arange(n), np.arange(n), indexing="ij")
    pos = l0 * np.column_stack([ix.ravel(), iy.ravel()]).astype(float)
    a = np.asarray(slope)
    p = 20000.0 + pos @ a
    assert p.min() > 0
    everyone = np.ones(len(pos), bool)
    pairs = neighbor_pairs(pos, re, everyone)
    n0 = reference_density(l0, re)
    inside = np.all(np.abs(pos - pos.mean(axis=0)) < (n // 2 - 2) * l0 + 1e-9, axis=1)
    assert inside.sum() >= 100
    c = ops.gradient_cmps(pairs, p, re, n0, len(p))[inside]
    phat = ppe.minimum_pressure(pairs, p, everyone)
    t = ops.gradient(pairs, p, re, n0, len(p), phi_i=phat)[inside]
    scale = float(np.hypot(*a))
    np.testing.assert_allclose(c, np.tile(a, (len(c), 1)), rtol=0, atol=1e-9 * scale)
    np.testing.assert_allclose(t, np.tile(a, (len(t), 1)), rtol=0, atol=1e-9 * scale)


def test_still_tank_is_hydrostatic_with_the_cmps_gradient():
    """The validation's still tank (l0 = 0.025 m, 0.5 m deep, 2 s; tests/validation/test_validation.py
    says why its bound is 3%) with ``gradient='cmps'``: the bed probe's time-mean over the
    last second is hydrostatic within the same TANK_MEAN_BOUND (measured -1.4%, spread
    14%: the textbook gradient gives +2.0%, spread 30%).  The form with P-hat failed this
    by +74% (H/l0 = 10)."""
    r = run(hydrostatic_tank(l0=0.025, height=0.5, gradient="cmps"), 2.0, backend="numba",
            snapshot_interval=2.0)
    e = hydrostatic_errors(r, t_from=1.0)
    print(f"cmps still tank: mean {100 * e['error_mean']:+.2f}%, spread "
          f"{100 * e['error_std']:.1f}%")
    assert r.series["n_ghost"][-1] == 0
    assert abs(e["error_mean"]) <= TANK_MEAN_BOUND


def test_higher_order_laplacian_kernel_is_the_weights_derivatives():
    """Khayyer & Gotoh's 2D higher-order Laplacian: c_ij = (d^2w/dr^2 - (1/r) dw/dr)/n0
    of the weight (5).  Reference: central differences of `kernel.weight` itself (step
    1e-4 l0: truncation ~1e-8 of the value, far below the 1e-6 asserted); outside re the
    coefficient is 0.  On a full lattice neighbourhood a linear field has zero Laplacian
    (sum_j c_ij (r_j - r_i) = 0 by symmetry), to round-off."""
    from mps.physics.kernel import weight
    l0, re = 0.02, 3.1 * 0.02
    n0 = reference_density(l0, re)
    r = np.array([0.5, 0.9, 1.0, 1.7, 2.5, 3.05]) * l0
    h = 1e-4 * l0
    w1 = (weight(r + h, re) - weight(r - h, re)) / (2 * h)
    w2 = (weight(r + h, re) - 2 * weight(r, re) + weight(r - h, re)) / (h * h)
    c = ops.laplacian_coefficients(r, re, n0, 1.0, "higher-order")
    np.testing.assert_allclose(c, (w2 - w1 / r) / n0, rtol=1e-6)
    assert ops.laplacian_coefficients(np.array([re, 1.2 * re]), re, n0, 1.0,
                                      "higher-order").tolist() == [0.0, 0.0]
    n = 15
    ix, iy = np.meshgrid(np.arange(n), np.arange(n), indexing="ij")
    pos = l0 * np.column_stack([ix.ravel(), iy.ravel()]).astype(float)
    pairs = neighbor_pairs(pos, re, np.ones(len(pos), bool))
    phi = 3.0 + pos @ np.array([2.0, -5.0])
    cij = ops.laplacian_coefficients(pairs.r, re, n0, 1.0, "higher-order")
    lap = np.bincount(pairs.i, weights=cij * (phi[pairs.j] - phi[pairs.i]), minlength=len(pos))
    inside = np.all(np.abs(pos - pos.mean(axis=0)) < 3 * l0 + 1e-9, axis=1)
    assert np.max(np.abs(lap[inside])) <= 1e-9 * np.max(np.abs(cij)) * l0
    with pytest.raises(ValueError, match="laplacian"):
        ops.laplacian_coefficients(r, re, n0, 1.0, "fourth-order")


def test_the_accurate_preset_is_a_named_scheme_and_bad_names_are_refused():
    from mps.params import PRESETS
    p = Params.preset("accurate", l0=0.02)
    assert PRESETS["accurate"] in SCHEMES
    assert p == Params(l0=0.02, **SCHEMES[PRESETS["accurate"]])
    with pytest.raises(ValueError, match="preset='fast' is not known"):
        Params.preset("fast")


def test_scheme_table_refuses_bad_input_before_any_run(capsys):
    """``python -m mps bench --schemes``: an unknown scheme, an l0 outside [0.005, 0.1] m
    and an ensemble of 0 are refused with exit 2, naming the flag (nothing runs)."""
    from mps.cli.main import main
    for argv, flag in ((["--schemes", "nope"], "--schemes"),
                       (["--schemes", "textbook", "--l0", "0.5"], "--l0"),
                       (["--schemes", "textbook", "--members", "0"], "--members")):
        assert main(["bench", *argv, "--out", "/nonexistent/never-written"]) == 2
        assert flag in capsys.readouterr().err


def test_mixed_source_at_a_fixed_step_is_refused_on_the_paper_weir_scene(tmp_path, capsys):
    """Issue 18: the 'mixed' source at the paper's fixed 1 ms blows up at the impact on the
    weir at l0 = 0.02 m (measured: 1.43 s at mixed_weight 0.01 and 0.2, 2.0 s with
    mixed+QC), so the weir scene refuses it there, naming the parameters (command line:
    exit 2, nothing run); with the adaptive step, or at the class scene's l0 = 0.04 m (the
    hard cases run it there), it is built."""
    from mps.scenes.weir import weir_surge
    from mps.cli.main import main
    for kw in (dict(source="mixed"), dict(SCHEMES["mixed+QC"])):
        with pytest.raises(ValueError, match=r"source='mixed' with adaptive_dt=False"):
            weir_surge(l0=0.02, **kw)
    assert weir_surge(l0=0.02, source="mixed", adaptive_dt=True).params.source == "mixed"
    assert weir_surge(l0=0.04, source="mixed").params.adaptive_dt is False
    assert main(["weir", "--l0", "0.02", "--source", "mixed", "--quiet",
                 "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert "adaptive_dt" in err and "source='mixed'" in err
    assert not (tmp_path / "out" / "result.npz").exists()
