"""What the lessons read from the engine instead of retyping it: every stage's arrays of
one step (`mps.physics.step.step(..., trace=dict)`) and the residual history of the
pressure solve (`mps.physics.pressure.solve_cg(..., callback=)`).

The trace is checked against the stages called by hand, in the order of the step's
docstring, from a non-trivial state (the textbook dam break after 0.1 s: the column is
collapsing, with free surface, walls and dummies; one particle is put 0.3 l0 from a
neighbour and moving into it, so that the collision stage acts).  The same functions on the
same arrays give the same bits, so the comparison is exact.
"""
from __future__ import annotations

import numpy as np
import pytest

from mps.driver.simulate import run
from mps.physics import operators as ops
from mps.physics import pressure as ppe
from mps.physics import step as stp
from mps.physics.kinds import DUMMY
from mps.physics.neighbors import neighbor_pairs
from mps.scenes import dam_break


@pytest.fixture(scope="module")
def moving():
    scene = dam_break("textbook", l0=0.025)
    res = run(scene, 0.1, backend="numpy", snapshot_interval=0.1)
    s = res.snapshots
    state = stp.State(s["pos"][-1].astype(float), s["vel"][-1].astype(float),
                      s["p"][-1].astype(float), s["kind"][-1].copy())
    fluid = np.flatnonzero(state.kind == stp.FLUID)
    i, j = fluid[len(fluid) // 2], fluid[len(fluid) // 2 + 1]
    state.pos[i] = state.pos[j] + [0.3 * scene.l0, 0.0]
    state.vel[i] = state.vel[j] + [-0.5, 0.0]
    return scene, state


def by_hand(scene, state):
    """One step of `mps.physics.step.step` (cg solver, default search), stage by stage."""
    P, C = scene.params, stp.Constants.of(scene.params)
    g = np.asarray(scene.gravity_dir) * P.g
    kind, n, dt = state.kind, len(state.kind), P.dt
    out = {}
    out["active"] = active = stp.active_mask(kind, state.pos, P)
    pairs = neighbor_pairs(state.pos, P.re_lap, active)
    out["acceleration"] = acc = stp.viscosity_and_gravity(pairs, state.vel, kind, P.nu, g,
                                                          P.re_lap, C.n0_lap, C.lambda0)
    pos, vel = stp.predict(state.pos, state.vel, acc, kind, dt)
    out["pos_predicted"], out["vel_predicted"] = pos, vel
    close = neighbor_pairs(pos, P.collision_distance, active)
    pos, vel = stp.collision(close, pos, vel, kind, P.restitution, dt)
    out["pos_star"], out["vel_star"] = pos, vel
    pairs = neighbor_pairs(pos, P.re_lap, active)
    out["n_star"] = n_star = ops.number_density(pairs.within(P.re_n), P.re_n, n)
    takes = active & (kind != DUMMY)
    pairs_p = pairs.where(takes[pairs.i] & takes[pairs.j])
    out["classes"] = bc = ppe.classify(kind, n_star, C.n0_n, P.beta)
    out["source"] = b = ppe.source_term(bc, n_star, C.n0_n, dt, P.gamma)
    out["connected"] = conn = ppe.dirichlet_connected(pairs_p, bc)
    system = ppe.assemble(pairs_p, bc, b, C.n0_lap, C.lambda0, P.re_lap, P.rho, dt,
                          P.compressibility, conn)
    x, _, _ = ppe.solve_cg(system, state.p[system.rows], P.cg_tol, P.cg_maxiter)
    p = np.zeros(n)
    p[system.rows] = x
    out["P_solved"] = p
    out["P"] = p = ppe.clip_negative(p)
    out["P_hat"] = phat = ppe.minimum_pressure(pairs_p.within(P.re_n), p,
                                               (kind == stp.FLUID) | (kind == stp.WALL))
    out["gradient"] = ops.gradient(pairs_p.within(P.re_n), p, P.re_n, C.n0_n, n, phi_i=phat)
    pos, vel = stp.correct(pairs_p.within(P.re_n), pos, vel, p, phat, kind, P.rho, P.re_n,
                           C.n0_n, dt)
    out["pos_corrected"], out["vel_corrected"] = pos, vel
    out["kind"], _ = stp.remove_outflow(pos, kind, scene.domain)
    return out, system


def test_trace_holds_every_stage_as_called_by_hand(moving):
    scene, state = moving
    P, C = scene.params, stp.Constants.of(scene.params)
    g = np.asarray(scene.gravity_dir) * P.g
    trace = {}
    new, info = stp.step(state, P, C, g, scene.domain, P.dt, trace=trace)
    plain, plain_info = stp.step(state, P, C, g, scene.domain, P.dt)
    # tracing changes nothing in the step
    for a, b in zip((new.pos, new.vel, new.p, new.kind),
                    (plain.pos, plain.vel, plain.p, plain.kind)):
        assert np.array_equal(a, b)
    assert info == plain_info
    hand, system = by_hand(scene, state)
    assert set(hand) <= set(trace)
    for k, v in hand.items():
        assert np.array_equal(trace[k], v), k
    # the matrix, the collision pairs and the pairs at r* are the ones the step used
    assert np.array_equal(trace["system"].dense(), system.dense())
    assert np.array_equal(trace["system"].rows, system.rows)
    assert np.array_equal(trace["pos_corrected"], new.pos)
    assert len(trace["collision_pairs"].i) > 0, "the test state should have collisions"
    assert not np.array_equal(trace["vel_star"], trace["vel_predicted"])   # and they acted
    assert np.array_equal(trace["pairs_pressure"].i, trace["pairs_star"].where(
        (trace["active"] & (state.kind != DUMMY))[trace["pairs_star"].i] &
        (trace["active"] & (state.kind != DUMMY))[trace["pairs_star"].j]).i)
    # the CG's history: one residual per iterate, the last the one reported
    h = trace["cg_residuals"]
    assert len(h) == info.cg_iterations + 1 and h[-1] == info.cg_residual <= P.cg_tol
    # a state with pressure, surface and rows (the comparison means something)
    assert trace["P"].max() > 100.0 and info.n_surface > 0 and info.n_inner > 100


def test_trace_of_a_replaced_pressure_stage_has_no_pressure_internals(moving):
    """A replaced ``pressure_step`` is called as before (without ``trace``); the trace still
    holds what the step itself sees: P, P-hat and the stages around it."""
    scene, state = moving
    P, C = scene.params, stp.Constants.of(scene.params)
    g = np.asarray(scene.gravity_dir) * P.g

    def my_pressure(pairs, n_star, kind, vel, p_prev, params, consts, dt, solver):
        return stp.pressure_step(pairs, n_star, kind, vel, p_prev, params, consts, dt, solver)
    trace = {}
    new, _ = stp.step(state, P, C, g, scene.domain, P.dt,
                      stages={"pressure_step": my_pressure}, trace=trace)
    assert "system" not in trace and "cg_residuals" not in trace
    hand, _ = by_hand(scene, state)
    for k in ("P", "P_hat", "n_star", "gradient", "pos_corrected"):
        assert np.array_equal(trace[k], hand[k]), k


def jacobi_cg_history(A, b, diag, tol, maxiter):
    """Jacobi-preconditioned CG on the dense matrix A from x = 0, written out here from the
    textbook algorithm (independent of `solve_cg`): the relative residual of each iterate."""
    x = np.zeros_like(b)
    r = b.copy()
    z = r / diag
    d = z.copy()
    rz = r @ z
    hist = [np.linalg.norm(r) / np.linalg.norm(b)]
    for _ in range(maxiter):
        Ad = A @ d
        alpha = rz / (d @ Ad)
        x = x + alpha * d
        r = r - alpha * Ad
        hist.append(np.linalg.norm(r) / np.linalg.norm(b))
        if hist[-1] <= tol:
            break
        z = r / diag
        rz_new = r @ z
        d = z + (rz_new / rz) * d
        rz = rz_new
    return np.array(hist)


def test_cg_callback_gives_the_residual_history_down_to_tol(moving):
    scene, state = moving
    P, C = scene.params, stp.Constants.of(scene.params)
    g = np.asarray(scene.gravity_dir) * P.g
    trace = {}
    stp.step(state, P, C, g, scene.domain, P.dt, trace=trace)
    system = trace["system"]
    tol = 1e-10
    seen = []
    x, iters, res = ppe.solve_cg(system, None, tol, 2000,
                                 callback=lambda k, r: seen.append((k, r)))
    ks, h = np.array([k for k, _ in seen]), np.array([r for _, r in seen])
    assert np.array_equal(ks, np.arange(iters + 1))        # every iterate, from k = 0
    assert h[0] == 1.0                                     # x0 = 0: r = b
    assert h[-1] == res <= tol and (h[:-1] > tol).all()    # it stops at the first below tol
    # CG minimises the error in the A-norm, so the residual's 2-norm may rise for an
    # iteration; over five iterations it falls, all the way down
    assert (h[5:] < h[:-5]).all()
    assert iters > 10                                      # a real solve, not one step
    # against the dense textbook CG: the same iterates up to rounding, which grows with
    # the iteration count (the two sum in different orders), so 1e-6 over the first 15
    ref = jacobi_cg_history(system.dense(), system.b, np.asarray(system.diag, float), tol,
                            2000)
    np.testing.assert_allclose(h[:15], ref[:15], rtol=1e-6)
    assert abs(len(ref) - len(h)) <= 2
    # the callback changes nothing, and the answer is the dense solve's (to cg's 1e-10
    # relative residual: 1e-6 of the largest pressure is far above that)
    x_plain, it_plain, _ = ppe.solve_cg(system, None, tol, 2000)
    assert np.array_equal(x, x_plain) and it_plain == iters
    xd = ppe.solve_dense(system)
    np.testing.assert_allclose(x, xd, rtol=0, atol=1e-6 * np.abs(xd).max())


def test_cg_callback_on_an_empty_or_zero_system():
    """No unknowns or b = 0: the answer is x = 0 at once, and the history is that one 0."""
    seen = []
    none = np.zeros(0, np.int64)
    empty = ppe.PPESystem(rows=none, diag=np.zeros(0), k=none, l=none, coef=np.zeros(0),
                          b=np.zeros(0), n_unconnected=0)
    x, it, res = ppe.solve_cg(empty, None, 1e-8, 10, callback=lambda k, r: seen.append((k, r)))
    assert len(x) == 0 and (it, res) == (0, 0.0) and seen == [(0, 0.0)]
    seen.clear()
    zero = ppe.PPESystem(rows=np.arange(2), diag=np.ones(2), k=none, l=none,
                         coef=np.zeros(0), b=np.zeros(2), n_unconnected=0)
    x, it, res = ppe.solve_cg(zero, None, 1e-8, 10, callback=lambda k, r: seen.append((k, r)))
    assert np.array_equal(x, [0.0, 0.0]) and (it, res) == (0, 0.0) and seen == [(0, 0.0)]
