"""One semi-implicit MPS step, Eq. (2) split as in the textbook program (numpy reference).

    1. viscosity (6) + gravity  -> acceleration          `viscosity_and_gravity`
    2. u* = u + dt a,  r* = r + dt u*                    `predict`
    3. collision                                         `collision`
    4. number density n* at r*                           `operators.number_density`
    5-9. pressure Poisson equation (8), P >= 0, P-hat    `pressure_step`
    10. pressure gradient (3) -> u, r at k+1             `correct`
    11. fluid that left the domain becomes ghost         `remove_outflow`

Every function here is pure: it takes arrays and returns new ones.  `step` strings them
together; a lesson can pass its own versions of the stages through ``stages``.
"""
from __future__ import annotations

from dataclasses import dataclass
from types import MappingProxyType
from typing import NamedTuple

import numpy as np

from mps.physics import operators as ops
from mps.physics import pressure as ppe
from mps.physics.kernel import reference_density, reference_lambda
from mps.physics.neighbors import neighbor_pairs, NeighborCache
from mps.physics.kinds import FLUID, WALL, DUMMY, GHOST
from mps.schemes import source_term
@dataclass(frozen=True)
class Constants:
    """Lattice constants of a run: Eqs. (4) and (7) at the run's l0 and radii."""
    n0_n: float        # Eq. (4) with re = 2.1 l0: number density and gradient
    n0_lap: float      # Eq. (4) with re = 3.1 l0: Laplacian
    lambda0: float     # Eq. (7) with re = 3.1 l0 [m^2]

    @classmethod
    def of(cls, params) -> "Constants":
        return cls(reference_density(params.l0, params.re_n),
                   reference_density(params.l0, params.re_lap),
                   reference_lambda(params.l0, params.re_lap))


@dataclass
class State:
    """The particles at one instant. ``p`` is the pressure of the last step [Pa]."""
    pos: np.ndarray
    vel: np.ndarray
    p: np.ndarray
    kind: np.ndarray

    def copy(self) -> "State":
        return State(self.pos.copy(), self.vel.copy(), self.p.copy(), self.kind.copy())


class StepInfo(NamedTuple):
    """Diagnostics of one step."""
    cg_iterations: int
    cg_residual: float
    courant: float          # max |u| dt / l0 over fluid particles at the end of the step
    n_surface: int          # particles with a Dirichlet (P = 0) condition
    n_inner: int            # rows of the pressure system
    n_unconnected: int      # inner particles with no path to a free surface (diagonal doubled)
    n_outflow: int          # fluid particles that left the domain in this step
    n_fluid_inner: int      # fluid particles with a pressure equation (0: pressure vanishes)


def viscosity_and_gravity(pairs_lap, vel, kind, nu, gravity, re_lap, n0_lap, lambda0):
    """Step 1: a_i = nu <lap u>_i + g for fluid particles (Eq. (1) without pressure).

    ``pairs_lap`` covers every non-ghost neighbour within re_lap: walls and dummies count
    with their (zero) velocity, as in the textbook.  Non-fluid rows get zero.
    """
    n = len(vel)
    acc = nu * ops.laplacian(pairs_lap, vel, re_lap, n0_lap, lambda0, n) + np.asarray(gravity)
    return np.where((kind == FLUID)[:, None], acc, 0.0)


def predict(pos, vel, acc, kind, dt):
    """Step 2 (Eq. (2), explicit part): u* = u + dt a, r* = r + dt u*, fluid only."""
    fluid = (kind == FLUID)[:, None]
    vel_star = np.where(fluid, vel + dt * acc, vel)
    pos_star = np.where(fluid, pos + dt * vel_star, pos)
    return pos_star, vel_star


def collision(pairs_col, pos, vel, kind, restitution, dt):
    """Step 3: the textbook's collision model between particles closer than 0.5 l0.

    For each fluid particle i, its neighbours j (any non-ghost kind) are visited in
    index order; where j approaches i, the approaching part of the relative normal
    velocity v_n = (u_i - u_j).n is removed with restitution e: u_i -= (1 + e)/2 v_n n
    (equal masses).  As in the textbook, u_i is updated as the visits go on while every
    u_j is read from before the collision stage (j is not changed in i's pass).  Then
    r_i += (u_i,new - u_i) dt.  Collisions are rare, so a plain loop over the close pairs
    (sorted by i, then j) is the clearest way to write it.
    """
    new = vel.copy()
    for i, j, dx, dy, r in zip(*pairs_col):
        if kind[i] != FLUID:
            continue
        nx, ny = dx / r, dy / r
        vn = (new[i, 0] - vel[j, 0]) * nx + (new[i, 1] - vel[j, 1]) * ny
        if vn > 0.0:
            f = 0.5 * (1.0 + restitution) * vn
            new[i, 0] -= f * nx
            new[i, 1] -= f * ny
    return pos + (new - vel) * dt, new


def pressure_source(name, pairs_lap, bc, n_star, kind, vel_star, params, consts, dt):
    """Step 6: the right-hand side b of Eq. (8) by the scheme ``name`` (Params.source).

    'textbook' `mps.physics.pressure.source_term`; 'mixed' `mixed_source_term`; 'hs'
    `hs_source_term`; 'hs-ecs' `hs_source_term` + `ecs_term` (each a module of
    `mps.schemes`, found in its table `mps.schemes.table`).  The velocity terms sum over
    the non-dummy neighbours within re_n (``pairs_lap`` within re_n) with u* of fluid
    particles and zero for walls.
    """
    # each scheme is a registered object (mps/schemes/): its numpy function computes b
    term = source_term(name)
    return term.numpy(pairs_lap, bc, n_star, kind, vel_star, params, consts, dt)


def pressure_step(pairs_lap, n_star, kind, vel_star, p_prev, params, consts, dt,
                  solver="cg", precond=None, trace=None):
    """Steps 5-9: Eq. (8) for the pressure at k+1, then P >= 0 and P-hat.

    ``pairs_lap`` holds every pair of non-dummy, non-ghost particles within re_lap.
    ``precond``, when given, is a function system -> (r -> M^-1 r) that supplies the CG
    preconditioner (`NumpyBackend` passes a `mps.physics.pressure.CoarseCorrection`); by default
    CG uses Jacobi.  Either way the pressure is the solution to cg_tol.
    ``trace``, a dict, receives the stage's arrays: ``classes`` (bc), ``source`` (b),
    ``connected``, ``system`` (the `mps.physics.pressure.PPESystem`; ``.dense()`` is the
    matrix), ``cg_residuals`` (the relative residual at each CG iteration; empty for the
    dense solve), ``P_solved`` (before P >= 0), ``P`` and ``P_hat``.
    Returns (P, P-hat, bc, StepInfo-like dict).
    """
    bc = ppe.classify(kind, n_star, consts.n0_n, params.beta)
    b = pressure_source(params.source, pairs_lap, bc, n_star, kind, vel_star, params, consts, dt)
    if params.compressibility_form == "quasi-compressible":
        b = b + ppe.quasi_compressible_term(bc, p_prev, params.compressibility, dt)
    connected = ppe.dirichlet_connected(pairs_lap, bc)
    system = ppe.assemble(pairs_lap, bc, b, consts.n0_lap, consts.lambda0, params.re_lap,
                          params.rho, dt, params.compressibility, connected, params.laplacian)
    residuals = []
    if solver == "dense":
        x, iters, res = ppe.solve_dense(system), 0, 0.0
    else:
        x, iters, res = ppe.solve_cg(system, p_prev[system.rows], params.cg_tol,
                                     params.cg_maxiter,
                                     None if precond is None else precond(system),
                                     callback=None if trace is None else
                                     lambda k, r: residuals.append(r))
    p = np.zeros(len(kind))
    p[system.rows] = x
    p_solved = p
    p = ppe.clip_negative(p)
    takes = (kind == FLUID) | (kind == WALL)
    phat = ppe.minimum_pressure(pairs_lap.within(params.re_n), p, takes)
    if trace is not None:
        trace.update(classes=bc, source=b, connected=connected, system=system,
                     cg_residuals=np.asarray(residuals), P_solved=p_solved, P=p, P_hat=phat)
    info = dict(cg_iterations=iters, cg_residual=res, n_surface=int(np.sum(bc == ppe.SURFACE)),
                n_inner=len(system.rows), n_unconnected=system.n_unconnected,
                n_fluid_inner=int(np.sum((bc == ppe.INNER) & (kind == FLUID))))
    return p, phat, bc, info


def pressure_gradient(pairs_n, p, phat, re_n, n0_n, gradient="textbook"):
    """Step 10's <grad P>: Eq. (3) with (P_j - P-hat_i) (``gradient`` 'textbook') or the
    antisymmetric CMPS form with (P_i + P_j) ('cmps', `operators.gradient_cmps`, which
    takes no P-hat)."""
    if gradient == "cmps":
        return ops.gradient_cmps(pairs_n, p, re_n, n0_n, len(p))
    return ops.gradient(pairs_n, p, re_n, n0_n, len(p), phi_i=phat)


def correct(pairs_n, pos_star, vel_star, p, phat, kind, rho, re_n, n0_n, dt,
            gradient="textbook"):
    """Step 10: u = u* - dt/rho <grad P>,  r = r* - dt^2/rho <grad P>  (fluid only).

    The gradient is Eq. (3) with (P_j - P-hat_i) over non-dummy neighbours within re_n,
    or with ``gradient`` 'cmps' Khayyer & Gotoh's antisymmetric form (`pressure_gradient`).
    """
    grad = pressure_gradient(pairs_n, p, phat, re_n, n0_n, gradient)
    fluid = (kind == FLUID)[:, None]
    vel = np.where(fluid, vel_star - dt / rho * grad, vel_star)
    pos = np.where(fluid, pos_star - dt * dt / rho * grad, pos_star)
    return pos, vel


def remove_outflow(pos, kind, domain):
    """Step 11: fluid particles outside ``domain`` = (xmin, xmax, ymin, ymax) become ghosts."""
    x, y = pos[:, 0], pos[:, 1]
    out = (kind == FLUID) & ((x < domain[0]) | (x > domain[1]) | (y < domain[2]) |
                             (y > domain[3]))
    return np.where(out, GHOST, kind).astype(np.int8), int(out.sum())


def active_mask(kind, pos, params):
    """Particles that take part in the loops: not ghosts, and, with ``idle_walls``, only
    walls and dummies that fluid could reach through the equations this step.

    A wall row uses neighbours within re_lap, and the fluid that couples to it lies within
    re_lap, so every wall or dummy within R = 2 re_lap + l0 of a fluid particle is kept
    awake.  Found on a grid of cells of side R: a solid particle is awake when any fluid
    particle is in its cell or the eight around it (that covers everything within R).
    """
    active = kind != GHOST
    if not params.idle_walls:
        return active
    fluid = kind == FLUID
    if not fluid.any():
        return fluid
    R = 2 * params.re_lap + params.l0
    origin = pos[active].min(axis=0)
    cell = np.floor((pos - origin) / R).astype(np.int64) + 1
    cell[~active] = 0
    nx, ny = int(cell[:, 0].max()) + 2, int(cell[:, 1].max()) + 2
    wet = np.zeros((nx, ny), dtype=bool)
    wet[cell[fluid, 0], cell[fluid, 1]] = True
    near = wet.copy()
    for ox in (-1, 0, 1):
        for oy in (-1, 0, 1):
            near[1:-1, 1:-1] |= wet[1 + ox:nx - 1 + ox, 1 + oy:ny - 1 + oy]
    return active & (fluid | near[cell[:, 0], cell[:, 1]])


class NumpyBackend:
    """The reference path: `step` on whole arrays, one call per step.

    A backend of the driver (`mps.driver.backend`): ``NumpyBackend(scene, params, consts)``
    is built for a scene; ``NumpyBackend(solver=..., stages=...)`` is built by ``run``'s
    call of `prepare`.  ``search``, a function (pos, radius, active) -> pairs, replaces the
    Verlet neighbour cache (every search afresh by that function, e.g.
    `mps.physics.neighbors.brute_force_pairs`, the textbook's all-pairs search).
    """
    name = "numpy"

    #: Verlet skin of the neighbour cache, in l0 (a rebuild when a particle moved skin/2)
    skin = 0.6
    #: cell side of the CG coarse correction, in l0 (None: plain Jacobi), and how many
    #: steps its inverted coarse matrix is kept
    coarse_cell = 3.0
    coarse_refresh = 20

    def __init__(self, scene=None, params=None, consts=None, solver="cg", stages=None,
                 search=None):
        self.solver, self.stages, self.search = solver, stages, search
        if scene is not None:
            self.prepare(scene, scene.params if params is None else params, consts)

    def prepare(self, scene, params, consts=None):
        """Set up for a run of ``scene`` with ``params``: constants, gravity, domain, and a
        fresh neighbour cache and coarse correction (nothing is kept from an earlier run)."""
        self.params = params
        self.consts = Constants.of(params) if consts is None else consts
        self.gravity = np.asarray(scene.gravity_dir, dtype=float) * params.g
        self.domain = scene.domain
        self.neighbors = (None if self.search is not None else
                          NeighborCache(self.skin * params.l0))
        self.coarse = (None if self.coarse_cell is None else
                       ppe.CoarseCorrection(self.coarse_cell * params.l0, self.coarse_refresh))

    def step(self, state, dt, trace=None):
        search = self.search if self.neighbors is None else self.neighbors.pairs
        return step(state, self.params, self.consts, self.gravity, self.domain, dt,
                    self.solver, self.stages, search=search, coarse=self.coarse, trace=trace)


#: the stages ``step`` calls, by the names ``stages=`` replaces them by (read-only)
STAGES = MappingProxyType(dict(viscosity_and_gravity=viscosity_and_gravity, predict=predict,
                               collision=collision, number_density=ops.number_density,
                               pressure_step=pressure_step, correct=correct))


def step(state: State, params, consts: Constants, gravity, domain, dt: float,
         solver: str = "cg", stages=None, search=None, coarse=None, trace=None):
    """Advance ``state`` by one step ``dt``; returns (new State, StepInfo).

    ``gravity`` is the acceleration vector [m/s^2] (the scene's direction times g).
    ``stages`` may replace stage functions by name (``predict``, ``collision``,
    ``pressure_step``, ``correct``, ...) — the lessons plug students' code in here.
    ``search(pos, radius, active)`` finds the neighbour pairs; it defaults to
    `neighbor_pairs`, and `NumpyBackend` passes a `NeighborCache` (the same pairs, found
    mostly by filtering a Verlet list kept from step to step).  ``coarse``, a
    `mps.physics.pressure.CoarseCorrection`, preconditions the built-in `pressure_step`'s CG
    (the same pressure to cg_tol, in fewer iterations); a replaced ``pressure_step`` is
    called as before.

    ``trace``, a dict, receives every stage's arrays (the lessons read them instead of
    retyping the step): ``active``; 1-2 ``acceleration``, ``pos_predicted``,
    ``vel_predicted``; 3 ``collision_pairs``, ``pos_star``, ``vel_star`` (r*, u* after the
    collisions); 4 ``pairs_star`` (the pairs within re_lap at r*), ``pairs_pressure`` (the
    same without dummies), ``n_star``; 5-9 what `pressure_step` puts in it (``classes``,
    ``source``, ``connected``, ``system``, ``cg_residuals``, ``P_solved``; a replaced
    ``pressure_step`` gives none of these) and ``P``, ``P_hat``; 10 ``gradient`` (Eq. (3)
    with P-hat, the engine's operator), ``pos_corrected``, ``vel_corrected``; 11 ``kind``
    (after the outflow).  Filling it changes nothing in the step; pass a fresh dict for
    each step (keys are overwritten, not cleared).
    """
    if search is None:
        search = neighbor_pairs
    S = dict(STAGES)
    if stages:
        unknown = set(stages) - set(S)
        if unknown:
            raise ValueError(f"unknown stage(s) {sorted(unknown)}; stages are {sorted(S)}")
        S.update(stages)
    kind = state.kind
    n = len(kind)
    active = active_mask(kind, state.pos, params)
    # 1-2: viscosity + gravity at r^k, then the provisional u*, r*
    pairs = search(state.pos, params.re_lap, active)
    acc = S["viscosity_and_gravity"](pairs, state.vel, kind, params.nu, gravity,
                                     params.re_lap, consts.n0_lap, consts.lambda0)
    pos, vel = S["predict"](state.pos, state.vel, acc, kind, dt)
    # 3: collisions at r*
    pairs_col = search(pos, params.collision_distance, active)
    if trace is not None:
        trace.update(active=active, acceleration=acc, pos_predicted=pos, vel_predicted=vel,
                     collision_pairs=pairs_col)
    pos, vel = S["collision"](pairs_col, pos, vel, kind, params.restitution, dt)
    # 4: number density n* at r* (walls and dummies included)
    pairs = search(pos, params.re_lap, active)
    n_star = S["number_density"](pairs.within(params.re_n), params.re_n, n)
    # 5-9: pressure; its pairs leave dummies out
    takes = active & (kind != DUMMY)
    pairs_p = pairs.where(takes[pairs.i] & takes[pairs.j])
    extra = {}
    if coarse is not None and S["pressure_step"] is pressure_step:
        extra["precond"] = lambda system: coarse.operator(system, pos[system.rows])
    if trace is not None and S["pressure_step"] is pressure_step:
        extra["trace"] = trace
    p, phat, bc, info = S["pressure_step"](pairs_p, n_star, kind, vel, state.p, params,
                                           consts, dt, solver, **extra)
    if trace is not None:
        trace.update(pos_star=pos, vel_star=vel, pairs_star=pairs, pairs_pressure=pairs_p,
                     n_star=n_star, P=p, P_hat=phat,
                     gradient=pressure_gradient(pairs_p.within(params.re_n), p, phat,
                                                params.re_n, consts.n0_n, params.gradient))
    # 10: pressure gradient corrects u* and r*
    scheme = {} if params.gradient == "textbook" else dict(gradient=params.gradient)
    if scheme and S["correct"] is not correct:
        raise ValueError(f"gradient={params.gradient!r} needs the engine's 'correct' stage; "
                         f"a replaced 'correct' takes gradient='textbook' only")
    pos, vel = S["correct"](pairs_p.within(params.re_n), pos, vel, p, phat, kind,
                            params.rho, params.re_n, consts.n0_n, dt, **scheme)
    # 11: outflow
    kind_new, n_out = remove_outflow(pos, kind, domain)
    if trace is not None:
        trace.update(pos_corrected=pos, vel_corrected=vel, kind=kind_new)
    fluid = kind_new == FLUID
    umax = float(np.sqrt(np.max(np.sum(vel[fluid] ** 2, axis=1)))) if fluid.any() else 0.0
    p = np.where(kind_new == GHOST, 0.0, p)
    return State(pos, vel, p, kind_new), StepInfo(
        info["cg_iterations"], info["cg_residual"], umax * dt / params.l0,
        info["n_surface"], info["n_inner"], info["n_unconnected"], n_out,
        info["n_fluid_inner"])
