"""Tank scenes: still water (hydrostatic pressure) and the dam break.

Geometry convention: the inner face of the left wall is x = 0, the bed is y = 0, fluid
particle centres sit at (i + 1/2) l0.  Walls are two layers of wall particles and two of
dummy particles, as in the textbook program.
"""
from __future__ import annotations

import math

from mps.params import Params, check_positive
from mps.scenes.base import Scene  # the return annotations
from mps.scenes.base import assemble_scene, fill_rectangle, estimate_count, check_particle_budget
from mps.scenes.registry import SceneEntry, SceneOption

#: Martin & Moyce (1952): column width a = 2.25 in [m]
MM_A = 0.05715

GEOMETRIES = ("textbook", "martin-moyce", "wet-bed")

#: the still tank's own parameters (checked by `hydrostatic_tank`)
HEIGHT_OPT = SceneOption("height", 0.5, "water depth [m]", lo=0.0, lo_open=True,
                         hi=100.0)
WIDTH_OPT = SceneOption("width", 0.5, "tank width [m]", lo=0.0, lo_open=True, hi=100.0)
GEOMETRY_OPT = SceneOption("geometry", "textbook", "textbook (Koshizuka's tank), "
                           "martin-moyce (the 1952 experiment, a = 2.25 in) or wet-bed "
                           "(Stoker's dam break over still water h1: --h0, --h1)", type=str,
                           choices=GEOMETRIES)
#: the wet bed's depths (`mps.scenes.flume.wet_bed_dam_break` checks them)
H0_OPT = SceneOption("h0", None, "wet-bed: still water depth behind the gate [m]",
                     lo=0.0, lo_open=True, hi=10.0, default_text="0.1 m with wet-bed")
H1_OPT = SceneOption("h1", None, "wet-bed: water depth in front of the gate [m], 0 < h1 < h0",
                     lo=0.0, lo_open=True, hi=10.0, default_text="h0/10 with wet-bed")
#: the wet-bed run's default end: t sqrt(g/h0) = 8.1, just past the bore's measuring window
WET_BED_TAU_END = 8.1


def _tank(name, l0, width, wall_height, water, params, info, what):
    """A rectangular tank [0, width] x [0, wall_height] with water blocks in it."""
    t = 4 * l0                              # wall + dummy thickness
    for (x0, x1, y0, y1) in water:
        if x1 - x0 < l0 or y1 - y0 < l0:
            raise ValueError(f"l0={l0:g} m is larger than the water column "
                             f"({x1 - x0:g} m x {y1 - y0:g} m); l0 must be at most "
                             f"{min(x1 - x0, y1 - y0):g} m")
        if x1 > width + 1e-12 or y1 > wall_height + 1e-12:
            raise ValueError(f"the water ({x1:g} m wide, {y1:g} m high) does not fit the "
                             f"tank ({width:g} m x {wall_height:g} m)")
    est = estimate_count((width + 2 * t) * (wall_height + t), l0)
    check_particle_budget(est, l0, params.max_particles, what)
    solids = [(-t, 0.0, -t, wall_height), (width, width + t, -t, wall_height),
              (-t, width + t, -t, 0.0)]
    blocks = [(fill_rectangle(x0, x1, y0, y1, l0), 1) for (x0, x1, y0, y1) in water]
    domain = (-t, width + t, -t, wall_height + max(0.5, wall_height))
    info = dict(info, tank_width=width, wall_height=wall_height, wall_face_x=0.0)
    return assemble_scene(name, blocks, solids, params, bbox=(0.0, width, 0.0, wall_height),
                          domain=domain, info=info)


def hydrostatic_tank(l0: float = 0.025, height: float = 0.5, width: float = 0.5,
                     dt: float | None = None, **params) -> "Scene":
    """Still water ``height`` deep in a tank ``width`` wide (walls 1.2 x height high).

    A pressure probe sits on the bed at mid-width (it averages the fluid particles within
    2 l0 of (width/2, l0/2): the bottom two rows); the reference is the hydrostatic
    pressure rho g (height - y) at the mean height y of the particles it averaged.  ``dt`` defaults to the textbook's 0.001 s
    at l0 = 0.025 m, scaled with l0.  Extra keywords go to `Params`.
    """
    l0 = check_positive("l0", l0, 1.0)
    height = HEIGHT_OPT.check(height)
    width = WIDTH_OPT.check(width)
    p = Params(l0=l0, dt=dt if dt is not None else 0.04 * l0, **params)
    probe = (width / 2, 0.5 * l0)
    return _tank("hydrostatic", l0, width, 1.2 * height, [(0.0, width, 0.0, height)], p,
                 dict(water_height=height, probe_point=probe, probe_radius=2.0 * l0),
                 "hydrostatic tank")


def dam_break(geometry: str = "textbook", l0: float | None = None, dt: float | None = None,
              h0: float | None = None, h1: float | None = None, **params) -> "Scene":
    """A water column released at t = 0 against the left wall of a tank.

    ``geometry="textbook"``: a column 0.25 m wide and 0.5 m high in a tank whose inner
    faces are 1.0 m apart, walls 0.6 m high, l0 = 0.025 m, dt = 0.001 s (the textbook).
    ``geometry="martin-moyce"``: the experiment whose data ship in ``mps/data``: a column a x 2a with
    a = 0.05715 m in a tank 6a long; default l0 = a/20.  ``dt`` defaults to 0.04 s/m x l0
    (the textbook's ratio, a Courant number near 0.1 for these falls).
    ``geometry="wet-bed"``: Stoker's dam break over still water,
    `mps.scenes.flume.wet_bed_dam_break` with depths ``h0`` (default 0.1 m) and ``h1``
    (default h0/10); the depths are refused with a dry bed.
    """
    if geometry not in GEOMETRIES:
        raise ValueError(f"geometry={geometry!r} is not known; geometry must be one of "
                         f"{', '.join(GEOMETRIES)}")
    if geometry == "wet-bed":
        from mps.scenes.flume import wet_bed_dam_break
        h0 = 0.1 if h0 is None else h0
        return wet_bed_dam_break(h0=h0, h1=h0 / 10 if h1 is None else h1, l0=l0, dt=dt,
                                 **params)
    if h0 is not None or h1 is not None:
        raise ValueError(f"h0 and h1 are the depths of geometry 'wet-bed' only; with "
                         f"geometry={geometry!r} leave them out")
    if geometry == "textbook":
        l0 = check_positive("l0", 0.025 if l0 is None else l0, 1.0)
        width, height, tank, wall = 0.25, 0.5, 1.0, 0.6
        info = dict(column_width=width, column_height=height)
    else:
        a = MM_A
        l0 = check_positive("l0", a / 20 if l0 is None else l0, 1.0)
        width, height, tank, wall = a, 2 * a, 6 * a, 3 * a
        info = dict(column_width=a, column_height=2 * a, mm_a=a)
    p = Params(l0=l0, dt=dt if dt is not None else 0.04 * l0, **params)
    return _tank(f"dam-break-{geometry}", l0, tank, wall, [(0.0, width, 0.0, height)], p,
                 dict(info, geometry=geometry), "dam break")


def _dam_break_t_end(options) -> float:
    geometry = options.get("geometry", "textbook")
    if geometry == "wet-bed":
        h0 = options.get("h0") or 0.1
        return round(WET_BED_TAU_END * math.sqrt(h0 / 9.81), 4)
    return 1.0 if geometry == "textbook" else 0.2


#: the tank scenes for the scene registry (`mps.scenes.registry`)
SCENES = (
    SceneEntry("dam-break", "dam break (textbook, Martin & Moyce, or Stoker's wet bed)",
               dam_break, options=(GEOMETRY_OPT, H0_OPT, H1_OPT),
               t_end=_dam_break_t_end,
               t_end_text="1 s for the textbook tank, 0.2 s for martin-moyce, "
                          "t sqrt(g/h0) = 8.1 for wet-bed",
               param_defaults=dict(l0="0.025 m (textbook) or a/20 (martin-moyce)",
                                   dt="0.04 s/m x l0")),
    SceneEntry("hydrostatic", "still water in a tank", hydrostatic_tank,
               options=(HEIGHT_OPT, WIDTH_OPT), t_end=lambda o: 2.0,
               t_end_text="2 s",
               param_defaults=dict(l0="0.025 m", dt="0.04 s/m x l0")),
)
