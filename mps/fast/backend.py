"""The numba path's backend: the same step as `mps.physics.step`, compiled, with no
per-step search; same interface and meaning as `mps.physics.step.NumpyBackend`.

`NumbaBackend.step` strings the compiled stages together as `mps.physics.step.step` does
the numpy ones (the tests hold the two to 1e-9):

==========================================  ==========================================
stage                                       fast path
==========================================  ==========================================
active particles (idle walls)               `mps.fast.stages.active_mask`
neighbour search at r^k, r*, r**            `mps.fast.neighbors` (one Verlet list)
1-2  viscosity (6) + gravity, u*, r*        `mps.fast.stages.viscosity_and_gravity`
3    collision                              `mps.fast.stages.collision`
4-6  n* (4), boundary class, source (8)     `mps.fast.stages.number_density_and_source`
6    HS/ECS source, quasi-compressibility   `mps.fast.stages.hs_source`, `quasi_compressible`
7-8  matrix of Eq. (8), connectivity        `mps.fast.sparse.assemble`
9    CG                                     `mps.fast.solvers.solve_twolevel`
9b-11 P >= 0, P-hat, gradient (3), outflow  `mps.fast.stages.correct` (CMPS: `correct_cmps`)
==========================================  ==========================================

What makes it fast: one Verlet candidate list for all three searches
(`mps.fast.neighbors`); the pressure system solved by CG preconditioned with symmetric
Gauss-Seidel and a coarse grid, warm-started from the previous pressure
(`mps.fast.solvers`); every work array allocated once per backend (grown when the
neighbour count grows); kernels that are plain serial loops (``cache=True``), bitwise
reproducible by construction.  ``NumbaBackend(threads=K)`` (opt-in) runs the same row
kernels on K ranges of particles of equal work and the pressure solve on K blocks of rows
(`mps.fast.threaded`): 0.76-0.87x the serial time per step on the paper scene with 2
threads on a quiet machine; on a busy one its `mps.fast.thread_guard.ThreadGuard` steps
serially while threaded steps are slower.  Earlier attempts with ``prange`` over the
particle index gained 3-9%: the fluid is numbered first, so equal halves of the index
range gave one thread nearly all the work.  Kernels compiled with ``parallel`` were 5-8%
slower on one thread, so the serial path never calls them (nor the guard's serial steps).
"""
from __future__ import annotations

import time

import numpy as np

from mps.errors import PressureSolveError
from mps.fast import neighbors, stages, threaded
from mps.fast.solvers import TwoLevelWork, solve_twolevel, pcg_sgs
from mps.fast.sparse import assemble, assemble_blocks, x_cuts, gather_rows
from mps.fast.thread_guard import ThreadGuard
from mps.physics.operators import DIM
from mps.physics.step import State, StepInfo
from mps.schemes import source_term


class NumbaBackend:
    """The fast path; same interface and meaning as `mps.physics.step.NumpyBackend`.

    ``skin`` (in l0) is the Verlet skin of the candidate list; ``rebuilds`` counts the
    list builds (diagnostics).  ``two_level`` solves systems of `mps.fast.solvers.MIN_ROWS`
    rows or more with the two-level (coarse-grid) PCG of `mps.fast.solvers`, smaller ones
    with `mps.fast.solvers.pcg_sgs`; False: always `pcg_sgs`.  ``threads`` (1 to 64) > 1
    runs the row kernels and the pressure solve on that many threads
    (`mps.fast.threaded`); the default 1 is the serial path.  On threads, ``guard``
    (default True; or a `mps.fast.thread_guard.ThreadGuard` of one's own) times the
    steps and takes serial steps while threaded ones are slower (a busy machine): the
    run is then a mix of serial and threaded steps, which differ in the last bits (the
    solve's numbering), so it is reproducible to the solver tolerance, not bitwise;
    ``guard=False``: every step on threads, bitwise reproducible.  ``meta`` (read by
    `mps.driver.simulate.run` into the result's metadata) says what the guard did.

    After a step the backend holds that step's arrays (the tests read them): the candidate
    list ``coff, cand`` (CSR, `candidate_list`) and its static part ``soff, scol``; the
    neighbours ``off, offn, nbr, inv`` at r**; the scaled system ``ptr, mid, col, vs, sq,
    b, x`` of ``rows``; with threads, the x ``cuts`` and row ``blocks`` of the solve
    (`mps.fast.sparse.assemble_blocks`; ``block_parts`` is its scratch)."""
    name = "numba"

    def __init__(self, scene, params, consts, skin=0.6, two_level=True, threads=1,
                 guard=True):
        if isinstance(threads, bool) or not isinstance(threads, (int, np.integer)) \
                or not 1 <= threads <= 64:
            raise ValueError(f"threads={threads!r} is out of range; threads must be an "
                             f"integer in [1, 64]")
        if threads > 1:
            import numba
            if threads > numba.config.NUMBA_NUM_THREADS:
                raise ValueError(
                    f"threads={threads} is more than numba's {numba.config.NUMBA_NUM_THREADS}"
                    f" (NUMBA_NUM_THREADS): threads must be in [1, "
                    f"{numba.config.NUMBA_NUM_THREADS}] in this process")
            threaded.prefer_short_wait()
        self.threads = int(threads)
        if isinstance(guard, ThreadGuard):
            self.guard = guard if self.threads > 1 else None
        elif guard is True or guard is False:
            self.guard = ThreadGuard() if guard and self.threads > 1 else None
        else:
            raise ValueError(f"guard={guard!r}: must be True, False or a ThreadGuard")
        self._par = self.threads > 1              # this step on threads
        self._bf = np.zeros(self.threads + 1, np.int64)   # ranges of equal fluid work
        self._ba = np.zeros(self.threads + 1, np.int64)   # ranges of equal row work
        self._ends = np.zeros(self.threads, np.int64)
        self.block_parts = np.zeros((3, self.threads), np.int64)
        self.cuts = np.zeros(self.threads - 1)                 # x cuts of the solve's blocks
        self.blocks = np.zeros(self.threads + 2, np.int64)
        self._hist_x = np.zeros(512)
        self.params, self.c = params, consts
        g = np.asarray(scene.gravity_dir, dtype=float) * params.g
        self.gx, self.gy = float(g[0]), float(g[1])
        self.domain = tuple(float(v) for v in scene.domain)
        self.skin = float(skin) * params.l0
        self.rebuilds = 0
        n = scene.n
        self._n = n
        f = lambda: np.empty(n)
        self.awake = np.empty(n, np.bool_)
        self.pos1, self.vel1 = np.empty((n, 2)), np.empty((n, 2))
        self.pos2, self.vel2 = np.empty((n, 2)), np.empty((n, 2))
        self.n_star, self.b_all, self.phat = f(), f(), f()
        self.bc = np.empty(n, np.int8)
        self.conn = np.empty(n, np.bool_)
        self.queue = np.empty(n, np.int64)
        self.local = np.empty(n, np.int64)
        self.rows = np.empty(n, np.int64)
        self.ptr = np.empty(n + 1, np.int64)
        self.mid = np.empty(n, np.int64)
        self.sq, self.dh, self.b, self.x = f(), f(), f(), f()
        self.work = [f() for _ in range(6)]
        self.off = np.empty(n + 1, np.int64)
        self.offn = np.empty(n, np.int64)
        self.pm = f()
        self.tmpj = np.empty(4096, np.int32)
        self.tmpd = np.empty(4096)
        self._cap = -1
        self.coff = self.cand = None              # the candidate list
        self._ref = np.empty((n, 2))
        self.xy = np.empty((n, 2))
        self.soff = self.scol = None             # the static (wall) part of the list
        self._spos = np.empty((n, 2))
        self._skind = np.empty(n, np.int8)
        self._ghost = np.zeros(n, np.bool_)
        # warm-start history: unclipped solutions of the last two steps of this backend's
        # own run (used only when the incoming state is the one this backend returned)
        self._x1, self._x2 = np.zeros(n), np.zeros(n)
        self._hist = 0
        self._last_p = None
        self.warm = 2   # 2: extrapolate 2 x^k - x^(k-1); 1: x^k; 0: the state's (clipped) P
        # the two-level solver (mps.fast.solvers) for systems of MIN_ROWS rows or more
        self.two_level = two_level
        self.tlwork = TwoLevelWork()

    def candidate_list(self, pos, kind, awake):
        """The candidate list (CSR ``coff, cand``), rebuilt at ``pos`` if it is missing or
        stale (`mps.fast.neighbors.moved`); ``coff = None`` forces a rebuild."""
        if self.coff is None or neighbors.moved(pos, self._ref, kind, awake, self.skin,
                                                self._ghost):
            R = self.params.re_lap + self.skin
            if self.soff is None or neighbors.static_changed(pos, kind, self._spos,
                                                             self._skind):
                self.soff, self.scol = neighbors.static_list(pos, kind, R)
                self._spos[:] = pos
                self._skind[:] = kind
            if self._par:
                self.coff, self.cand, width = threaded.candidates(
                    pos, kind, R, self.soff, self.scol, self.threads)
            else:
                self.coff, self.cand, width = neighbors.candidates(pos, kind, R, self.soff,
                                                                   self.scol)
            neighbors.remember(pos, kind, self._ref, self._ghost)
            self.rebuilds += 1
            cap = len(self.cand)
            # each thread's part of the scratch holds two of the widest rows
            # (`mps.fast.stages.fluid_row`)
            if 2 * self.threads * width > len(self.tmpj):
                self.tmpj = np.empty(4 * self.threads * width, np.int32)
                self.tmpd = np.empty(4 * self.threads * width)
            if self.threads > 1:
                threaded.balanced_bounds(self.coff, kind, True, self._bf)
                threaded.balanced_bounds(self.coff, kind, False, self._ba)
            if cap > self._cap:
                self._cap = int(cap * 1.25) + 16
                self.nbr = np.empty(self._cap, np.int32)
                self.inv = np.empty(self._cap)
                self.col = np.empty(self._cap, np.int32)
                self.vs = np.empty(self._cap)
        return self.coff, self.cand

    @property
    def meta(self):
        """What a run's metadata gains from this backend: with the guard, its report
        (``threads_guard``: summary, step counts, decisions) and numba's threading layer."""
        if self.guard is None:
            return {}
        return dict(threads_guard=dict(self.guard.report(),
                                       threading_layer=threaded.layer_name()))

    def step(self, state, dt):
        """One step of ``dt`` from ``state``; returns (State, StepInfo)."""
        if self.guard is None:
            return self._step(state, dt, self.threads > 1)
        g = self.guard
        if g.threaded_steps == 0 and g.serial_steps > 0 and threaded.ready(
                self.two_level and self.tlwork.used == "two-level"):
            g.warmed(True)              # the threaded kernels are loaded: no warm-up
        par = g.threaded_next()
        t = time.perf_counter()
        out = self._step(state, dt, par)
        g.record(par, time.perf_counter() - t)
        return out

    def _step(self, state, dt, par):
        P, C = self.params, self.c
        self._par = par
        pos, vel = state.pos, state.vel
        if pos.shape[0] != self._n:
            raise ValueError(f"state has {pos.shape[0]} particles, the backend was built for "
                             f"{self._n}")
        kind = state.kind.astype(np.int8)
        n = len(kind)
        awake = self.awake
        stages.active_mask(kind, pos, P.idle_walls, 2 * P.re_lap + P.l0, awake)
        # 1-2 at r^k
        coff, cand = self.candidate_list(pos, kind, awake)
        coef_visc = P.nu * 2 * DIM / (C.lambda0 * C.n0_lap)
        pos1, vel1 = self.pos1, self.vel1
        if par:
            threaded.viscosity_and_gravity(self._bf, pos, vel, kind, awake, coff, cand,
                                           P.re_lap, coef_visc, self.gx, self.gy, dt, pos1,
                                           vel1, self.tmpj, self.tmpd)
        else:
            stages.viscosity_and_gravity(pos, vel, kind, awake, coff, cand, P.re_lap,
                                         coef_visc, self.gx, self.gy, dt, pos1, vel1,
                                         self.tmpj, self.tmpd)
        # 3 at r*
        coff, cand = self.candidate_list(pos1, kind, awake)
        pos2, vel2 = self.pos2, self.vel2
        if par:
            threaded.collision(self._bf, pos1, vel1, kind, awake, coff, cand,
                               P.collision_distance, P.restitution, dt, pos2, vel2)
        else:
            stages.collision(pos1, vel1, kind, awake, coff, cand, P.collision_distance,
                             P.restitution, dt, pos2, vel2)
        # 4-10 at r**
        coff, cand = self.candidate_list(pos2, kind, awake)
        off, offn, nbr, inv = self.off, self.offn, self.nbr, self.inv
        term = source_term(P.source)          # the scheme's object (mps/schemes/)
        mixed = term.fused == "mixed"
        args = (pos2, vel2, kind, awake, coff, cand, P.re_lap, P.re_n, C.n0_n, P.beta, mixed,
                P.gamma, P.mixed_weight, dt, off, offn, nbr, inv, self.tmpj, self.tmpd,
                self.n_star, self.bc, self.b_all)
        if par:
            n_surface, n_inner, n_fluid_inner = threaded.number_density_and_source(
                self._ba, *args, self._ends)
        else:
            n_surface, n_inner, n_fluid_inner = stages.number_density_and_source(*args)
        # the schemes of issue 18: the HS/ECS source replaces the textbook one, the
        # quasi-compressible partner is added (serial kernels, also on threads)
        p_state = np.ascontiguousarray(state.p, dtype=float)
        if term.compiled is not None:
            term.compiled(pos2, vel2, kind, self.bc, off, offn, nbr, inv, P, C, dt,
                          self.n_star, self.b_all)
        if P.compressibility_form == "quasi-compressible":
            stages.quasi_compressible(self.bc, p_state, P.compressibility / (dt * dt),
                                      self.b_all)
        hl = P.laplacian == "higher-order"
        a_coef = (1.0 / C.n0_lap if hl else 2 * DIM / (C.n0_lap * C.lambda0)) / P.rho
        own = self._last_p is not None and state.p is self._last_p
        if not own:
            self._hist = 0
        warm = min(self.warm, self._hist)       # 2: 2 x^k - x^(k-1); 1: x^k; 0: state's P
        args = (self.bc, kind, off, nbr, inv, self.conn, self.queue, P.re_lap, a_coef, hl,
                P.compressibility / (dt * dt), self.b_all, warm, self._x1, self._x2,
                p_state, self.local, self.rows, self.ptr,
                self.mid, self.col, self.vs, self.sq, self.dh, self.b, self.x, self.tmpj,
                self.tmpd)
        if par:
            # rows in blocks of equal work along x, for the solve on threads
            x_cuts(self.bc, pos2, off, self.domain[0], self.domain[1], self._hist_x,
                   self.cuts)
            m, n_unconn = assemble_blocks(*args, pos2, self.cuts, self.blocks,
                                          self.block_parts)
        else:
            m, n_unconn = assemble(*args)
        if self.two_level:
            # Eq. (8) unchanged, solved faster: CG with a coarse-grid (two-level) cycle;
            # it hands small systems (m < MIN_ROWS) to the same pcg_sgs as below
            iters, res, ok = solve_twolevel(
                m, self.ptr, self.mid, self.col, self.vs, self.sq, self.b, self.x,
                gather_rows(pos2, self.rows, m, self.xy), P.l0, P.cg_tol, P.cg_maxiter,
                self.tlwork, blocks=self.blocks if par else None)
        else:
            w = self.work
            iters, res, ok = pcg_sgs(m, self.ptr, self.mid, self.col, self.vs, self.sq,
                                     self.dh, self.b, self.x, P.cg_tol, P.cg_maxiter, w[0],
                                     w[1], w[2], w[3], w[4], w[5])
        if not ok:
            raise PressureSolveError(
                f"pressure solve did not converge: relative residual {res:.3e} after "
                f"{iters} iterations (cg_tol={P.cg_tol:g}, cg_maxiter={P.cg_maxiter}); "
                f"raise cg_maxiter or check the scene", iterations=iters, residual=res)
        p = np.empty(n)
        pos3, vel3 = np.empty((n, 2)), np.empty((n, 2))
        self._x1, self._x2 = self._x2, self._x1          # x2 is now the older solution
        xmin, xmax, ymin, ymax = self.domain
        args = (m, self.rows, self.x, pos2, vel2, kind, awake, off, offn, nbr, inv, P.re_n,
                DIM / (C.n0_n * P.rho), dt, xmin, xmax, ymin, ymax, p, self._x1, self.pm,
                self.phat, pos3, vel3)
        cmps = P.gradient == "cmps"                # the same rows, serial or on threads
        if par:
            n_out, umax = threaded.correct(self._ba, *args, cmps)
        else:
            n_out, umax = stages.correct(*args, cmps)
        self._hist += 1
        self._last_p = p
        return State(pos3, vel3, p, kind), StepInfo(
            int(iters), float(res), umax * dt / P.l0, int(n_surface), int(m),
            int(n_unconn), int(n_out), int(n_fluid_inner))
