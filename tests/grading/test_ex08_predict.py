"""Exercise 8: the explicit part of Eq. (2):
u* = u + dt (nu <lap u> + g),   r* = r + dt u*   (the NEW velocity moves the particles)."""
import numpy as np
import pytest

import grading_support as gs
import mistakes as M
from grading_support import Mistake, expect_close, expect_unchanged

EXERCISE = "ex08_predict"
#: edge cases and properties (symmetry, scaling, one particle, an empty system): they gate
#: nothing on their own (gradebook.grade_exercise: 10% of the points, scaled by the
#: share of the main tests, which check values on the main cases, passed)
EDGE = frozenset({
        "test_one_particle",
        "test_inputs_are_not_changed",
})
L0 = 0.02
RE = 3.1 * L0
DT = 1e-3
G = np.array([0.0, -9.81])
CALL = "predict(pos, vel, dt, nu, g, re, n0, lam)"


def pred(sub):
    return sub.function("ex08_predict", "predict")


def consts():
    R = gs.reference()
    return R.reference_density(L0, RE), R.reference_lambda(L0, RE)


def _pair(got, call, inputs, n):
    if not isinstance(got, (tuple, list)) or len(got) != 2:
        raise gs.GradingFailure(f"{call} should return two arrays, (pos_star, vel_star); it "
                                f"returned {type(got).__name__}.\n  input: {inputs}")
    p = gs.as_array(got[0], what="pos_star", call=call, shape=(n, 2), inputs=inputs)
    v = gs.as_array(got[1], what="vel_star", call=call, shape=(n, 2), inputs=inputs)
    return p, v


MISTAKES = [
    ("gravity was subtracted: u* = u + dt (nu <lap u> + g), and g already points down",
     M.predict_gravity_subtracted),
    ("the particles moved with the old velocity u: r* = r + dt u* uses the NEW velocity u*",
     M.predict_moved_with_old_velocity),
    ("the viscous term has the wrong sign: u* = u + dt (+nu <lap u> + g)",
     M.predict_viscosity_sign),
]


def _check(sub, pos, vel, nu, g, inputs, *, hint_v=None, hint_r=None, expected=None):
    n0, lam = consts()
    before = (pos.copy(), vel.copy())
    wrong = [(text, f(pos.copy(), vel.copy(), DT, nu, g, RE, n0, lam)) for text, f in MISTAKES]
    if expected is None:
        ep, ev = gs.reference().predict(pos.copy(), vel.copy(), DT, nu, g, RE, n0, lam)
        against = "the reference solution (mps.course.solutions)"
    else:
        ep, ev = expected
        against = "u* and r* worked out by hand"
    got = pred(sub)(pos, vel, DT, nu, g, RE, n0, lam)
    p, v = _pair(got, CALL, inputs, len(pos))
    expect_close(v, ev, call=CALL, what="the velocity u* (second returned array)",
                 inputs=inputs, compared_with=against, hint=hint_v,
                 mistakes=[Mistake(t, wv) for t, (_, wv) in wrong])
    # the displacement r* - r = dt u* is compared, not r* itself: it is what the step adds
    expect_close(p - before[0], ep - before[0], call=CALL,
                 what="the displacement r* - r (first returned array minus pos)",
                 inputs=inputs, compared_with=against, hint=hint_r,
                 mistakes=[Mistake(t, wp - before[0]) for t, (wp, _) in wrong])
    return before


@pytest.mark.parametrize("nu", [1e-6, 1e-2])
def test_matches_reference_on_a_disordered_cloud(sub, nu):
    c = gs.jittered(7, 7, L0, 2)
    vel = gs.rng_field(2, c.n, (2,))
    _check(sub, c.pos, vel, nu, G, f"{c.label}; random velocities in [-1, 1] m/s; nu = {nu:g} "
                                   f"m^2/s, dt = {DT}, g = (0, -9.81)",
           hint_v="u* = u + dt (nu <lap u> + g): the viscous term has a + sign, gravity is "
                  "added, nu multiplies the Laplacian",
           hint_r="r* = r + dt u* with the NEW velocity u*")


def test_gravity_alone_from_rest(sub):
    c = gs.jittered(5, 5, L0, 3)
    vel = np.zeros_like(c.pos)
    g = np.array([1.7, -9.66])     # a sloping channel: gravity has an x component too
    exp = (c.pos + DT * DT * g, np.tile(DT * g, (c.n, 1)))
    _check(sub, c.pos, vel, 1e-6, g, f"{c.label}; all particles at rest; g = (1.7, -9.66)",
           expected=exp, hint_v="u* = 0 + dt g", hint_r="r* = r + dt u* = r + dt^2 g: with "
           "the old velocity (0) the particles would not move at all")


def test_uniform_flow_feels_no_viscosity(sub):
    c = gs.jittered(6, 6, L0, 4)
    U = np.array([0.3, -0.1])
    vel = np.tile(U, (c.n, 1))
    vs = U + DT * G
    _check(sub, c.pos, vel, 1e-2, G, f"{c.label}; every particle moving at (0.3, -0.1) m/s; "
                                     f"nu = 0.01",
           expected=(c.pos + DT * vs, np.tile(vs, (c.n, 1))),
           hint_v="the Laplacian of a uniform velocity is 0, so u* = u + dt g",
           hint_r="r* = r + dt u* (u* includes dt g)")


def test_two_particles_sliding_past_each_other(sub):
    n0, lam = consts()
    r = 0.5 * RE
    pos = np.array([[0.0, 0.0], [0.0, r]])
    vel = np.array([[1.0, 0.0], [-1.0, 0.0]])
    nu = 1e-2
    a0 = nu * 4.0 / (lam * n0) * (vel[1] - vel[0]) * (RE / r - 1.0) + G
    a1 = nu * 4.0 / (lam * n0) * (vel[0] - vel[1]) * (RE / r - 1.0) + G
    vs = np.array([vel[0] + DT * a0, vel[1] + DT * a1])
    _check(sub, pos, vel, nu, G, "two particles 0.5 re apart, velocities (1, 0) and (-1, 0) "
                                 "m/s, nu = 0.01", expected=(pos + DT * vs, vs),
           hint_v="viscosity slows both: u*_0 = u_0 + dt (nu (2d/(lam n0)) (u_1 - u_0) w + g)")


def test_one_particle(sub):
    pos, vel = np.array([[0.2, 0.3]]), np.array([[0.5, 0.0]])
    vs = vel + DT * G
    _check(sub, pos, vel, 1e-6, G, "a single particle moving at (0.5, 0) m/s",
           expected=(pos + DT * vs, vs))


def test_inputs_are_not_changed(sub):
    c = gs.jittered(5, 5, L0, 5)
    vel = gs.rng_field(5, c.n, (2,))
    pos0, vel0 = c.pos.copy(), vel.copy()
    n0, lam = consts()
    f = pred(sub)
    f(c.pos, vel, DT, 1e-2, G, RE, n0, lam)
    expect_unchanged(pos0, c.pos, call=CALL, name="pos", inputs=c.label, fn=f, arg=0)
    expect_unchanged(vel0, vel, call=CALL, name="vel", inputs=c.label, fn=f, arg=1)
