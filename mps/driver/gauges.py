"""Gauges: probes that record while a run goes.

A gauge has ``record(t, state)``, called once at t = 0 and after every step, and
``series()``, the recorded values as arrays keyed by name (prefixed by the gauge's
name).  Gauges keep their own small buffers; the engine never looks inside them.
"""
from __future__ import annotations

import numpy as np

from mps.driver import loop_kernels
from mps.physics.kinds import FLUID, GHOST
class FrontGauge:
    """Surge front: distance from the wall face to the leading edge of the water.

    The leading edge is the foremost fluid particle's centre plus l0/2.
    """

    def __init__(self, face_x: float, l0: float, name: str = "front"):
        self.face_x, self.l0, self.name = face_x, l0, name
        self._v = []

    def record(self, t, state):
        if loop_kernels.AVAILABLE:
            nf, xmax = loop_kernels.front(state.pos, state.kind)
            self._v.append(float(xmax) + 0.5 * self.l0 - self.face_x if nf else 0.0)
            return
        fluid = state.kind == FLUID
        x = state.pos[fluid, 0]
        self._v.append(float(x.max()) + 0.5 * self.l0 - self.face_x if len(x) else 0.0)

    def series(self):
        return {self.name: np.asarray(self._v)}


class PressureProbe:
    """Mean pressure of the fluid particles within ``radius`` of ``point`` [Pa].

    Also records how many particles were averaged (0 means no water there; the
    pressure is then recorded as 0) and their mean height.
    """

    def __init__(self, point, radius: float, name: str = "probe"):
        self.point = np.asarray(point, dtype=float)
        self.radius, self.name = radius, name
        self._p, self._n, self._y = [], [], []

    def record(self, t, state):
        fluid = state.kind == FLUID
        d = state.pos[fluid] - self.point
        near = (d[:, 0] ** 2 + d[:, 1] ** 2) < self.radius ** 2
        k = int(near.sum())
        self._n.append(k)
        self._p.append(float(state.p[fluid][near].mean()) if k else 0.0)
        self._y.append(float(state.pos[fluid][near, 1].mean()) if k else float(self.point[1]))

    def series(self):
        return {f"{self.name}_p": np.asarray(self._p), f"{self.name}_n": np.asarray(self._n),
                f"{self.name}_y": np.asarray(self._y)}


class Totals:
    """Particle counts by kind, kinetic and potential energy per unit width [J/m].

    Particle mass per unit width is rho l0^2; potential energy is measured against the
    direction of gravity (zero at the origin of the scene coordinates).
    """

    def __init__(self, l0: float, rho: float, gravity, name: str = "totals"):
        self.m = rho * l0 * l0
        self.gravity = np.asarray(gravity, dtype=float)
        self.name = name
        self._rows = []

    def record(self, t, state):
        if loop_kernels.AVAILABLE:
            nf, ng, v2, rg = loop_kernels.totals(state.pos, state.vel, state.kind,
                                                 self.gravity[0], self.gravity[1])
            self._rows.append((int(nf), int(ng), 0.5 * self.m * v2, -self.m * rg))
            return
        fluid = state.kind == FLUID
        v = state.vel[fluid]
        ke = 0.5 * self.m * float(np.sum(v * v))
        pe = -self.m * float(np.sum(state.pos[fluid] @ self.gravity))
        self._rows.append((int(fluid.sum()), int(np.sum(state.kind == GHOST)), ke, pe))

    def series(self):
        a = np.asarray(self._rows, dtype=float).reshape(-1, 4)
        return {"n_fluid": a[:, 0].astype(np.int64), "n_ghost": a[:, 1].astype(np.int64),
                "kinetic_energy": a[:, 2], "potential_energy": a[:, 3]}


def column_surface(x, y, edges, l0):
    """Free-surface height [m] in each bin of ``edges``: the top of the water column
    standing on the bed, i.e. the highest particle reached from the lowest one in the bin
    through vertical gaps of at most 2 l0, plus l0/2 (0 where the bin holds no water).

    Spray and drops above a gap do not count; the column need not be one particle wide.
    """
    nb = len(edges) - 1
    out = np.zeros(nb)
    b = np.searchsorted(edges, x, side="right") - 1
    ok = (b >= 0) & (b < nb)
    b, y = b[ok], y[ok]
    if len(b) == 0:
        return out
    order = np.lexsort((y, b))
    b, y = b[order], y[order]
    brk = np.ones(len(b), dtype=bool)                 # a new segment starts here
    brk[1:] = (b[1:] != b[:-1]) | (y[1:] - y[:-1] > 2.0 * l0)
    seg = np.cumsum(brk)
    first = np.ones(len(b), dtype=bool)               # first particle of its bin
    first[1:] = b[1:] != b[:-1]
    first_seg = np.zeros(nb, dtype=np.int64)
    first_seg[b[first]] = seg[first]
    keep = seg == first_seg[b]
    np.maximum.at(out, b[keep], y[keep] + 0.5 * l0)
    return out


class DepthProfile:
    """Water depth along x: every ``interval`` seconds, in bins of width ``bin_width``
    between ``x0`` and ``x1``, two measures [m]:

    - ``depth``: the fluid particles counted, times l0^2 (a particle's volume per unit
      width when it keeps its initial spacing), over the bin width: the volume (mass)
      per unit length of bed, what mass conservation in a shallow-water model means;
    - ``surface``: the height of the free surface, `column_surface`: what the eye and a
      gauge see, and what drives the pressure (P = 0 there, rho g per metre below).

    The two differ where the particles spread apart: the textbook scheme lets moving
    water expand by a few per cent, so the surface stands higher than the count says.
    Samples are taken at the first record at or after each multiple of ``interval``.
    """

    def __init__(self, x0: float, x1: float, bin_width: float, l0: float,
                 interval: float, name: str = "depth"):
        self.edges = np.arange(x0, x1 + 0.5 * bin_width, bin_width)
        self.l0, self.interval, self.name = l0, interval, name
        self.w = float(bin_width)
        self._t, self._rows, self._surf = [], [], []
        self._next = 0.0

    def record(self, t, state):
        if t < self._next - 1e-9 * self.interval:
            return
        self._next = (np.floor(t / self.interval + 1e-9) + 1.0) * self.interval
        fluid = state.kind == FLUID
        x, y = state.pos[fluid, 0], state.pos[fluid, 1]
        n, _ = np.histogram(x, bins=self.edges)
        self._t.append(t)
        self._rows.append(n * (self.l0 * self.l0 / self.w))
        self._surf.append(column_surface(x, y, self.edges, self.l0))

    def series(self):
        return {}

    def extra(self):
        """``depth_t`` (S,), ``depth_x`` bin centres (B,), ``depth`` and ``depth_surface``
        (S, B) [m]."""
        nb = len(self.edges) - 1
        return {f"{self.name}_t": np.asarray(self._t),
                f"{self.name}_x": 0.5 * (self.edges[1:] + self.edges[:-1]),
                self.name: np.asarray(self._rows).reshape(len(self._t), nb),
                f"{self.name}_surface": np.asarray(self._surf).reshape(len(self._t), nb)}


def default_gauges(scene, t_end):
    """The gauges a scene asks for through its ``info``: totals, the surge front (from
    ``wall_face_x``), a pressure probe (``probe_point``), hydrographs (``sections``), a
    depth profile (``depth_profile``: dict x0, x1, bin_width, interval)."""
    from mps.driver.hydrograph import HydrographGauge
    p = scene.params
    gravity = np.asarray(scene.gravity_dir) * p.g
    gauges = [Totals(p.l0, p.rho, gravity)]
    if "wall_face_x" in scene.info:
        gauges.append(FrontGauge(scene.info["wall_face_x"], p.l0))
    if "sections" in scene.info:
        gauges.append(HydrographGauge(scene.info["sections"], p.l0, t_end,
                                      gauged=scene.info.get("gauged")))
    if "depth_profile" in scene.info:
        d = scene.info["depth_profile"]
        gauges.append(DepthProfile(d["x0"], d["x1"], d["bin_width"], p.l0, d["interval"]))
    if "probe_point" in scene.info:
        gauges.append(PressureProbe(scene.info["probe_point"], scene.info["probe_radius"]))
    return gauges
