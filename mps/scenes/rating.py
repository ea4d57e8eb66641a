"""A weir's rating curve: a reservoir on a horizontal bed draining over the paper's weir.

Coordinates: the weir's upstream face is x = 0, the bed is y = 0.  The reservoir runs
from its end wall at x = -``reservoir`` to the weir, still water at the level
``weir_height`` + ``head`` (``head`` H above the crest).  The weir is a solid block
``weir_thickness`` long (the crest length L in the flow direction) and ``weir_height``
(P) high; past it a horizontal apron runs to ``x_end`` where the water leaves the
computation, so the overflow falls freely and never drowns the weir.  At t = 0 the
water above crest level starts to spill: the first drawdown wave runs up the reservoir,
after which the reservoir drains quasi-steadily through a rating q(H).

The gauges (`mps.driver.gauges.DepthProfile` over the reservoir, the count-form section of
`mps.driver.hydrograph.HydrographGauge` at the crest's middle, x = L/2) give the head at
the station ``station`` upstream (default 5 H, the rating formulas' "at least 4 H") and
the discharge over the crest; `mps.validation.rating_measurement` compares them with the
weir formulas.
"""
from __future__ import annotations

import math

from mps.params import Params, check_positive
from mps.scenes.base import Scene  # the return annotations
from mps.scenes.base import assemble_scene, fill_rectangle, estimate_count, check_particle_budget
from mps.scenes.registry import SceneEntry, SceneOption

#: the paper's weir (Section 3): 0.2 m high; its thickness is not given, 0.1 m is this
#: project's default (as in `mps.scenes.weir`)
WEIR_HEIGHT, WEIR_THICKNESS = 0.2, 0.1
#: head-gauge sampling interval and depth-bin width (in l0)
SAMPLE_DT, BIN_L0 = 0.01, 2


def weir_rating(l0: float = 0.01, head: float = 0.1, weir_thickness: float = WEIR_THICKNESS,
                weir_height: float = WEIR_HEIGHT, reservoir: float = 1.2,
                wall_height: float = 0.45, apron: float = 0.2, station: float | None = None,
                dt: float | None = None, **params) -> "Scene":
    """Build the rating scene (see the module docstring).  Extra keywords go to `Params`.

    The defaults are the tested case (tests/validation/test_validation_weir.py): H/l0 = 10 at the
    start; at l0 = 0.01 m a head of 0.08 m over a 0.8 m reservoir (H/l0 from 6 down to 3)
    missed the formula by 40% RMS: too few particles over the crest.
    ``dt`` defaults to 0.04 s/m x l0 (the textbook's ratio).  Dimensions are rounded down
    to whole particles.  Raises ``ValueError`` naming the parameter for: a weir thinner
    than 2 l0 (its crest particles would see too few neighbours to hold a pressure); a
    head above the reservoir's walls (weir_height + head > wall_height) or thinner than
    2 l0; a head station outside the reservoir or nearer the weir than 4 H; a weir lower
    than 2 l0.
    """
    l0 = check_positive("l0", l0, 0.1)
    weir_height = check_positive("weir_height", weir_height, 10.0)
    weir_thickness = check_positive("weir_thickness", weir_thickness, 10.0)
    head = check_positive("head", head, 10.0)
    reservoir = check_positive("reservoir", reservoir, 100.0)
    wall_height = check_positive("wall_height", wall_height, 20.0)
    apron = check_positive("apron", apron, 100.0)
    if weir_thickness < 2 * l0 - 1e-12:
        raise ValueError(f"weir_thickness={weir_thickness:g} m is thinner than two particles; "
                         f"weir_thickness must be at least 2 l0 = {2 * l0:g} m (l0={l0:g} m)")
    if weir_height < 2 * l0 - 1e-12:
        raise ValueError(f"weir_height={weir_height:g} m must be at least 2 l0 = {2 * l0:g} m")
    if weir_height + head > wall_height + 1e-12:
        raise ValueError(f"head={head:g} m puts the water at {weir_height + head:g} m, above "
                         f"the reservoir's walls (wall_height={wall_height:g} m); head must be "
                         f"in [2 l0, {wall_height - weir_height:g}] m")
    if head < 2 * l0 - 1e-12:
        raise ValueError(f"head={head:g} m is thinner than two particles; head must be at "
                         f"least 2 l0 = {2 * l0:g} m (l0={l0:g} m)")
    station = 5.0 * head if station is None else check_positive("station", station, 100.0)
    if station < 4.0 * head - 1e-12 or station > reservoir - 4 * l0:
        raise ValueError(f"station={station:g} m upstream of the weir must be in "
                         f"[4 head = {4 * head:g}, reservoir - 4 l0 = {reservoir - 4 * l0:g}] m")
    snap = lambda v: math.floor(v / l0 + 1e-9) * l0       # noqa: E731  (onto the lattice)
    L, P, R = snap(weir_thickness), snap(weir_height), snap(reservoir)
    top, x_end = snap(wall_height), snap(weir_thickness) + snap(apron)
    level = P + head
    p = Params(l0=l0, dt=dt if dt is not None else 0.04 * l0, **params)
    t = 4 * l0
    check_particle_budget(estimate_count(R * level + (R + x_end + t) * t + top * t + L * P, l0),
                          l0, p.max_particles, "weir-rating scene")
    solids = [(-R - t, -R, -t, top),            # the reservoir's end wall
              (-R - t, x_end, -t, 0.0),         # the bed and apron
              (0.0, L, 0.0, P)]                 # the weir
    water = fill_rectangle(-R, 0.0, 0.0, level, l0)
    info = dict(weir_height=P, weir_thickness=L, weir_thickness_requested=weir_thickness,
                head=head, level=level, reservoir=R, wall_height=top, x_end=x_end,
                station_x=-station, crest_x=0.5 * L, sections=[0.5 * L],
                depth_profile=dict(x0=-R, x1=0.0, bin_width=BIN_L0 * l0, interval=SAMPLE_DT))
    domain = (-R - t, x_end, -t, top + 0.5)
    return assemble_scene("weir-rating", [(water, 1)], solids, p,
                          bbox=(-R, x_end, 0.0, top + 0.5), domain=domain, info=info,
                          group_names={0: "solid", 1: "reservoir water"})


#: the rating scene for the scene registry (`mps.scenes.registry`): the tested case of
#: tests/validation/test_validation_weir.py is the default (head 0.1 m, reservoir 1.2 m, l0 = 0.01 m)
SCENES = (
    SceneEntry("weir-rating", "a reservoir draining over the weir: rating curve q(H) against "
               "the weir formulas", weir_rating,
               options=(SceneOption("head", 0.1, "initial head above the crest [m] (the water "
                                    "must stay below the reservoir's walls)", lo=0.0,
                                    lo_open=True, hi=10.0),
                        SceneOption("weir_thickness", WEIR_THICKNESS, "crest length in the flow "
                                    "direction [m], at least 2 l0", lo=0.0, lo_open=True,
                                    hi=10.0),
                        SceneOption("reservoir", 1.2, "reservoir length [m]", lo=0.0,
                                    lo_open=True, hi=100.0)),
               t_end=lambda o: 2.0, t_end_text="2 s",
               param_defaults=dict(l0="0.01 m", dt="0.04 s/m x l0")),
)
