"""Scenes as data: particle kinds, the `Scene` record and the builders that fill it.

A scene is a set of particles on a square lattice of spacing l0: fluid particles fill
regions of water, and solids (walls, the bed, a weir) are given as rectangles whose
cells become WALL particles (the first two layers behind an open face, which take a
pressure equation) and DUMMY particles (the next two, which only complete the number
density of the walls).  Coordinates are metres; for a sloping channel they are
channel-aligned (x along the bed) and the slope enters only through gravity's direction.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from mps.params import Params
from mps.physics.kinds import FLUID, WALL, DUMMY, GHOST, KIND_NAMES


#: bytes of memory per particle a run needs, to refuse scenes that would not fit: the
#: benchmark's peak allocations at 2,162 particles were 13 MB on the numpy path (6 kB per
#: particle; neighbour pairs within 3.1 l0 dominate) and 4.6 MB on the numba path.
BYTES_PER_PARTICLE = 6000


@dataclass(frozen=True, eq=False)
class Scene:
    """One scene: the initial particles and what a run needs to know about the geometry.

    Attributes
    ----------
    name : str
    pos, vel : (N, 2) float arrays [m], [m/s]
    kind : (N,) int8 array of FLUID, WALL, DUMMY
    group : (N,) int8 array, a label per particle for colouring views (0 = solid; 1, 2, ...
        as named in ``group_names``, e.g. block water and pond water)
    params : Params the scene is meant to be run with (its l0 and dt)
    gravity_dir : unit vector of gravity in scene coordinates, (sin theta, -cos theta)
    domain : (xmin, xmax, ymin, ymax) [m]; a fluid particle outside becomes a ghost
    solids : rectangles (x0, x1, y0, y1) [m] of solid; a fluid particle whose centre lies
        more than l0 inside one (past the first wall layer) has gone through a wall
    info : geometry facts for gauges and views (wall face, probe points, sections, ...)
    """
    name: str
    pos: np.ndarray
    vel: np.ndarray
    kind: np.ndarray
    group: np.ndarray
    params: Params
    gravity_dir: tuple = (0.0, -1.0)
    domain: tuple = (-math.inf, math.inf, -math.inf, math.inf)
    solids: tuple = ()
    info: dict = field(default_factory=dict)
    group_names: dict = field(default_factory=lambda: {0: "solid", 1: "water"})

    @property
    def l0(self) -> float:
        return self.params.l0

    @property
    def n(self) -> int:
        return len(self.pos)

    def counts(self) -> dict:
        """Number of particles of each kind: {'fluid': ..., 'wall': ..., 'dummy': ...}
        (plus 'later': water released during the run, if the scene has any)."""
        c = {KIND_NAMES[k]: int(np.sum(self.kind == k)) for k in (FLUID, WALL, DUMMY)}
        later = sum(r["stop"] - r["start"] for r in self.info.get("releases", ()))
        if later:
            c["later"] = int(later)
        return c

    def with_params(self, **changes) -> "Scene":
        """The same scene run with changed parameters (l0 cannot change: rebuild instead)."""
        if "l0" in changes and changes["l0"] != self.params.l0:
            raise ValueError(f"l0={changes['l0']!r} differs from the scene's l0="
                             f"{self.params.l0!r}; build the scene again at the new l0")
        return Scene(self.name, self.pos, self.vel, self.kind, self.group,
                     self.params.replace(**changes), self.gravity_dir, self.domain,
                     self.solids, self.info, self.group_names)


def cells(lo: float, hi: float, l0: float) -> np.ndarray:
    """Centres of the lattice cells that fill [lo, hi]: lo + l0/2, lo + 3 l0/2, ..."""
    k = int(math.floor((hi - lo) / l0 + 1e-9))
    return lo + l0 * (np.arange(k) + 0.5)


#: tolerance of the cell test, in units of l0: a centre within 1e-9 l0 of an edge counts as
#: lying on it (float rounding of (i + 1/2) l0 must not move a cell across an edge)
CELL_TOL = 1e-9


def in_cell_region(c, lo, hi, l0):
    """The one cell test of every scene region, solid or fluid: True where the lattice cell
    of centre ``c`` belongs to the interval [lo, hi) along one axis.

    A cell belongs to a region when its centre lies inside it, an edge through a centre
    giving the cell to the region above the edge (half-open [lo, hi): two regions that
    share an edge never both take, nor both leave, a cell).  So every edge of a region
    as built lies within l0/2 of the edge asked for, at any l0, for water and walls alike.
    """
    eps = CELL_TOL * l0
    return (c >= lo - eps) & (c < hi - eps)


def lattice_centres(lo, hi, l0) -> np.ndarray:
    """Centres (i + 1/2) l0 of the scene lattice (origin 0) whose cells belong to [lo, hi)
    by `in_cell_region`."""
    i0 = int(math.floor(lo / l0)) - 1
    i1 = int(math.ceil(hi / l0)) + 1
    c = (np.arange(i0, i1) + 0.5) * l0
    return c[in_cell_region(c, lo, hi, l0)]


def fill_rectangle(x0, x1, y0, y1, l0) -> np.ndarray:
    """Fluid particle centres filling the rectangle [x0, x1] x [y0, y1] on the lattice."""
    xs, ys = cells(x0, x1, l0), cells(y0, y1, l0)
    gx, gy = np.meshgrid(xs, ys, indexing="ij")
    return np.column_stack([gx.ravel(), gy.ravel()])


def estimate_count(area: float, l0: float) -> int:
    """Particles needed to fill ``area`` m^2 at spacing l0 (divided twice: l0^2 underflows
    to 0 for l0 below 1e-154 m; a count past any budget comes out huge, never an error)."""
    count = area / l0 / l0
    return int(math.ceil(count)) if math.isfinite(count) else 2 ** 63


def check_particle_budget(estimated: int, l0: float, max_particles: int, what="scene"):
    """Refuse a scene that would need more than ``max_particles`` particles."""
    if estimated > max_particles:
        mb = estimated * BYTES_PER_PARTICLE / 1e6
        raise ValueError(
            f"l0={l0:g} m makes the {what} need about {estimated:,} particles "
            f"(about {mb:,.0f} MB); the limit is max_particles={max_particles:,}. "
            f"Use a larger l0 or raise max_particles")


def solid_particles(rects, l0, bbox, n_wall=2, n_dummy=2):
    """Wall and dummy particles of a union of solid rectangles.

    ``rects`` are (x0, x1, y0, y1) [m], their edges on the lattice (multiples of l0 from
    the lattice origin 0).  ``bbox`` = (x0, x1, y0, y1) bounds the open space: a lattice
    cell inside ``bbox`` that is not solid is open (water may go there).  A solid cell at
    Chebyshev distance 1..n_wall cells from an open cell is WALL, the next n_dummy layers
    are DUMMY, deeper cells are left out (they would never be within reach).
    Returns (pos, kind).
    """
    bx0, bx1, by0, by1 = bbox
    ix0 = int(math.floor(min(bx0, *(r[0] for r in rects)) / l0 + 1e-9)) - 1
    ix1 = int(math.ceil(max(bx1, *(r[1] for r in rects)) / l0 - 1e-9)) + 1
    iy0 = int(math.floor(min(by0, *(r[2] for r in rects)) / l0 + 1e-9)) - 1
    iy1 = int(math.ceil(max(by1, *(r[3] for r in rects)) / l0 - 1e-9)) + 1
    xs = (np.arange(ix0, ix1) + 0.5) * l0
    ys = (np.arange(iy0, iy1) + 0.5) * l0
    gx, gy = np.meshgrid(xs, ys, indexing="ij")
    solid = np.zeros(gx.shape, dtype=bool)
    for x0, x1, y0, y1 in rects:     # the same cell test as the water's (in_cell_region)
        solid |= in_cell_region(gx, x0, x1, l0) & in_cell_region(gy, y0, y1, l0)
    inside = (gx > bx0) & (gx < bx1) & (gy > by0) & (gy < by1)
    reach = inside & ~solid             # open cells
    depth = np.zeros(gx.shape, dtype=np.int64)
    for layer in range(1, n_wall + n_dummy + 1):
        grown = reach.copy()
        grown[1:, :] |= reach[:-1, :]
        grown[:-1, :] |= reach[1:, :]
        grown[:, 1:] |= reach[:, :-1]
        grown[:, :-1] |= reach[:, 1:]
        grown[1:, 1:] |= reach[:-1, :-1]
        grown[:-1, :-1] |= reach[1:, 1:]
        grown[1:, :-1] |= reach[:-1, 1:]
        grown[:-1, 1:] |= reach[1:, :-1]
        new = grown & solid & (depth == 0)
        depth[new] = layer
        reach = grown
    keep = depth > 0
    pos = np.column_stack([gx[keep], gy[keep]])
    kind = np.where(depth[keep] <= n_wall, WALL, DUMMY).astype(np.int8)
    return pos, kind


def assemble_scene(name, fluid_blocks, solid_rects, params, bbox, *, gravity_dir=(0.0, -1.0),
                   domain=None, info=None, group_names=None, fluid_vel=None,
                   later_blocks=()) -> Scene:
    """Put fluid blocks and solids together into a checked `Scene`.

    ``fluid_blocks`` is a list of (positions, group) with group >= 1.  ``later_blocks`` is
    a list of (positions, group, t_release): water released during the run (a surge
    train); its particles are stored as GHOST after the walls and listed in
    ``info["releases"]`` ({t, start, stop, group}), and the run turns them into fluid at
    t_release once their space is free of water.  Checks: every position finite; no two
    particles closer than 0.99 l0 (no overlap, in particular no fluid inside a wall; later
    blocks are checked against the walls); every fluid particle inside ``domain``.
    """
    from mps.physics.neighbors import neighbor_pairs
    l0 = params.l0
    wall_pos, wall_kind = solid_particles(solid_rects, l0, bbox)
    parts = [p for p, _ in fluid_blocks if len(p)]
    fluid = np.concatenate(parts) if parts else np.zeros((0, 2))
    groups = np.concatenate([np.full(len(p), g, dtype=np.int8) for p, g in fluid_blocks]) \
        if fluid_blocks else np.zeros(0, np.int8)
    if len(fluid) == 0:
        raise ValueError(f"scene {name!r} has no fluid particles at l0={l0:g} m: the water "
                         f"regions are smaller than one particle; use a smaller l0")
    pos = np.concatenate([fluid, wall_pos])
    kind = np.concatenate([np.full(len(fluid), FLUID, np.int8), wall_kind])
    group = np.concatenate([groups, np.zeros(len(wall_pos), np.int8)])
    if len(pos) > params.max_particles:
        check_particle_budget(len(pos), l0, params.max_particles, f"scene {name!r}")
    if not np.all(np.isfinite(pos)):
        raise ValueError(f"scene {name!r}: particle positions must be finite")
    close = neighbor_pairs(pos, 0.99 * l0)
    for block, group_id, t_rel in later_blocks:
        both = np.concatenate([wall_pos, block])
        c = neighbor_pairs(both, 0.99 * l0)
        if np.any((c.i < len(wall_pos)) != (c.j < len(wall_pos))):
            raise ValueError(f"scene {name!r}: the block released at t={t_rel:g} s overlaps "
                             f"a wall")
    if len(close.i):
        i, j = int(close.i[0]), int(close.j[0])
        raise ValueError(
            f"scene {name!r}: particles {i} ({KIND_NAMES[int(kind[i])]}) and {j} "
            f"({KIND_NAMES[int(kind[j])]}) overlap at ({pos[i, 0]:.4f}, {pos[i, 1]:.4f}) m "
            f"(distance {close.r[0]:.3g} m < l0={l0:g} m); water must not overlap walls")
    if domain is None:
        lo, hi = pos.min(axis=0) - 2 * l0, pos.max(axis=0) + 2 * l0
        domain = (lo[0], hi[0], lo[1], hi[1] + 1.0)
    out = ((fluid[:, 0] < domain[0]) | (fluid[:, 0] > domain[1]) |
           (fluid[:, 1] < domain[2]) | (fluid[:, 1] > domain[3]))
    if out.any():
        k = int(np.argmax(out))
        raise ValueError(f"scene {name!r}: fluid particle at ({fluid[k, 0]:.3f}, "
                         f"{fluid[k, 1]:.3f}) m lies outside the domain {domain}")
    vel = np.zeros_like(pos)
    if fluid_vel is not None:
        vel[:len(fluid)] = fluid_vel
    info = dict(info or {})
    releases = []
    for block, group_id, t_rel in later_blocks:
        start = len(pos)
        pos = np.concatenate([pos, block])
        vel = np.concatenate([vel, np.zeros_like(block)])
        kind = np.concatenate([kind, np.full(len(block), GHOST, np.int8)])
        group = np.concatenate([group, np.full(len(block), group_id, np.int8)])
        releases.append(dict(t=float(t_rel), start=start, stop=len(pos), group=int(group_id)))
    if releases:
        info["releases"] = releases
    return Scene(name=name, pos=pos, vel=vel, kind=kind, group=group, params=params,
                 gravity_dir=tuple(float(v) for v in gravity_dir), domain=tuple(domain),
                 solids=tuple(tuple(float(v) for v in r) for r in solid_rects),
                 info=info, group_names=group_names or {0: "solid", 1: "water"})
