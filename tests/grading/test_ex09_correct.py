"""Exercise 9: the pressure correction.
P-hat_i = min(P_i, P_j over r_ij < re);  <grad P>_i by Eq. (3) with (P_j - P-hat_i);
u = u* - (dt/rho) <grad P>_i;  r = r* + dt (u - u*)."""
import numpy as np
import pytest

import grading_support as gs
import mistakes as M
from grading_support import Mistake, expect_close, expect_unchanged

EXERCISE = "ex09_correct"
#: edge cases and properties (symmetry, scaling, one particle, an empty system): they gate
#: nothing on their own (gradebook.grade_exercise: 10% of the points, scaled by the
#: share of the main tests, which check values on the main cases, passed)
EDGE = frozenset({
        "test_uniform_pressure_changes_nothing",
        "test_one_particle_and_a_lone_particle",
        "test_inputs_are_not_changed",
})
L0 = 0.02
RE = 2.1 * L0
DT, RHO = 1e-3, 1000.0
CALL = "correct(pos, vel, p, dt, rho, re, n0)"


def corr(sub):
    return sub.function("ex09_correct", "correct")


def n0():
    return gs.reference().reference_density(L0, RE)


def _check(sub, pos, vel, p, inputs, *, re=RE, n0_=None, expected=None, hint=None):
    n0_ = n0() if n0_ is None else n0_
    pos0, vel0 = pos.copy(), vel.copy()
    if expected is None:
        ep, ev = gs.reference().correct(pos.copy(), vel.copy(), p.copy(), DT, RHO, re, n0_)
        against = "the reference solution (mps.course.solutions)"
    else:
        ep, ev = expected
        against = "u and r worked out by hand"
    wp, wv = M.correct_without_phat(pos.copy(), vel.copy(), p.copy(), DT, RHO, re, n0_)
    fp, _ = M.correct_moved_with_full_velocity(pos.copy(), vel.copy(), p.copy(), DT, RHO, re,
                                                n0_)
    dv_mistakes = [
        Mistake("P-hat was forgotten: the gradient uses (P_j - P_i) instead of (P_j - P-hat_i), "
                "P-hat_i = the minimum of P over i and its neighbours", wv - vel0),
        Mistake("u = u* + (dt/rho) <grad P>: the pressure gradient must be SUBTRACTED (water "
                "is pushed from high to low pressure)", factor=-1.0)]
    dr_mistakes = [
        Mistake("r = r* + dt u moves the particle again by its whole velocity: only the "
                "change moves it, r = r* + dt (u - u*)", fp - pos0)]
    got = corr(sub)(pos, vel, p, DT, RHO, re, n0_)
    if not isinstance(got, (tuple, list)) or len(got) != 2:
        raise gs.GradingFailure(f"{CALL} should return two arrays, (pos, vel); it returned "
                                f"{type(got).__name__}.\n  input: {inputs}")
    gp = gs.as_array(got[0], what="pos", call=CALL, shape=pos.shape, inputs=inputs)
    gv = gs.as_array(got[1], what="vel", call=CALL, shape=pos.shape, inputs=inputs)
    # compare the changes u - u* and r - r*: they are what this stage adds
    ref_dv = ev - vel0
    scale = float(np.max(np.abs(ref_dv))) if ref_dv.size else 0.0
    scale = scale if scale > 0.0 else 1.0      # [m/s]; 1 m/s where nothing should change
    expect_close(gv - vel0, ref_dv, call=CALL, what="the velocity change u - u* (second "
                 "returned array minus vel)", inputs=inputs, compared_with=against,
                 scale=scale, hint=hint, mistakes=dv_mistakes)
    expect_close(gp - pos0, ep - pos0, call=CALL, what="the displacement r - r* (first "
                 "returned array minus pos)", inputs=inputs, compared_with=against,
                 scale=DT * scale, mistakes=dr_mistakes,
                 hint="r = r* + dt (u - u*): only the CHANGE of velocity moves the particle "
                      "again (r* already contains dt u*)")


def _cloud(seed):
    c = gs.jittered(7, 6, L0, seed)
    rng = np.random.default_rng(50 + seed)
    vel = rng.uniform(-0.5, 0.5, c.pos.shape)
    p = rng.uniform(0.0, 2000.0, c.n)
    return c, vel, p


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_matches_reference_on_a_disordered_cloud(sub, seed):
    c, vel, p = _cloud(seed)
    _check(sub, c.pos, vel, p, f"{c.label}; random u* in [-0.5, 0.5] m/s, random P in "
                               f"[0, 2000] Pa; dt = {DT}, rho = {RHO:g}, re = 2.1 l0",
           hint="P-hat_i = min over i and its neighbours within re; the gradient uses "
                "(P_j - P-hat_i); u = u* MINUS (dt/rho) grad P")


def test_uniform_pressure_changes_nothing(sub):
    c, vel, _ = _cloud(4)
    p = np.full(c.n, 1500.0)
    _check(sub, c.pos, vel, p, f"{c.label}; P = 1500 Pa everywhere",
           expected=(c.pos.copy(), vel.copy()),
           hint="with P_j - P-hat_i = 0 for every pair nothing moves")


def test_two_particles_only_the_low_pressure_one_is_pushed(sub):
    """P = (1000, 3000): P-hat = 1000 for both.  Particle 0 feels (3000 - 1000) and is
    pushed away from particle 1; particle 1 feels (1000 - 1000) = 0 and keeps u*."""
    r = 0.6 * RE
    e = np.array([0.8, 0.6])
    pos = np.array([[0.0, 0.0], r * e])
    vel = np.array([[0.1, 0.0], [0.0, -0.2]])
    p = np.array([1000.0, 3000.0])
    g0 = (2 / n0()) * (3000.0 - 1000.0) / r * (RE / r - 1.0) * e
    v = vel.copy()
    v[0] -= DT / RHO * g0
    _check(sub, pos, vel, p, "two particles 0.6 re apart, P = (1000, 3000) Pa",
           expected=(pos + DT * (v - vel), v),
           hint="use P-hat_i = min(P_i, P_j) in place of P_i: particle 1 then feels no force")


def test_minimum_pressure_counts_only_neighbours_closer_than_re(sub):
    """Three particles on a line: 0 at x = 0, 1 at re/2, 2 at exactly re.  Particle 2 is
    not a neighbour of 0 (w(re) = 0), so its P = 0 must not lower P-hat_0."""
    re = 1.0
    pos = np.array([[0.0, 0.0], [0.5, 0.0], [1.0, 0.0]])
    vel = np.zeros((3, 2))
    p = np.array([2000.0, 3000.0, 0.0])
    _check(sub, pos, vel, p, "particles at x = 0, 0.5, 1.0 m with re = 1 m, P = (2000, 3000, "
                             "0) Pa", re=re, n0_=4.0,
           hint="P-hat_i is the minimum over neighbours with r_ij < re (strictly); a particle "
                "at exactly re is not a neighbour")


def test_one_particle_and_a_lone_particle(sub):
    pos = np.array([[0.0, 0.0]])
    vel = np.array([[0.3, 0.1]])
    _check(sub, pos, vel, np.array([500.0]), "a single particle with P = 500 Pa",
           expected=(pos.copy(), vel.copy()))
    c, vel, p = _cloud(5)
    pos = np.vstack([c.pos, [[4.0, 4.0]]])
    vel = np.vstack([vel, [[0.2, 0.2]]])
    p = np.append(p, 800.0)
    _check(sub, pos, vel, p, f"{c.label}, plus one particle (the last) far away at (4, 4) m")


def test_inputs_are_not_changed(sub):
    c, vel, p = _cloud(6)
    before = (c.pos.copy(), vel.copy(), p.copy())
    f = corr(sub)
    f(c.pos, vel, p, DT, RHO, RE, n0())
    for k, (name, b, a) in enumerate(zip(("pos", "vel", "p"), before, (c.pos, vel, p))):
        expect_unchanged(b, a, call=CALL, name=name, inputs=c.label, fn=f, arg=k)
