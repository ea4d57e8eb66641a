"""A horizontal flume for the wet-bed dam break (Stoker 1957).

Coordinates: the gate is at x = 0 (removed at t = 0), the bed is y = 0.  Still water of
depth ``h0`` fills the reservoir from the upstream end wall at x = -``upstream`` to the
gate; water of depth ``h1`` < h0 stands from the gate to the downstream end wall at
x = ``downstream``.  Walls are two layers of wall and two of dummy particles (the
builders of `mps.scenes.base`, as in `mps.scenes.tank`).

The reservoir and the flume are long enough for the measuring window of
`mps.validation.bore_measurement` (t sqrt(g/h0) from 3 to 8) by default: the rarefaction's
head (speed sqrt(g h0)) reaches the upstream wall at t sqrt(g/h0) = upstream/h0 = 5 and its
reflection, at least as fast, is back at the gate only near 10, still behind the measuring
window's far end (the window lies 1 to 2.5 h0 behind a bore that is 8 h0 out at 8); the
bore (at most 1.06 sqrt(g h0) for h1/h0 >= 0.05, `mps.validation.stoker_wet_bed`) is
below 8.6 h0 at 8.1, short of the end wall at 10 h0.
"""
from __future__ import annotations

import math

from mps.params import Params, check_positive
from mps.scenes.base import Scene  # the return annotations
from mps.scenes.base import assemble_scene, fill_rectangle, estimate_count, check_particle_budget

#: default reservoir and downstream lengths, in h0
UPSTREAM_H0, DOWNSTREAM_H0 = 5.0, 10.0
#: default resolution h0/l0 and sampling of the depth profile [s per sqrt(h0/g)]
H0_OVER_L0 = 20
SAMPLE_TAU = 0.05


def wet_bed_dam_break(h0: float = 0.1, h1: float = 0.01, l0: float | None = None,
                      dt: float | None = None, upstream: float | None = None,
                      downstream: float | None = None, **params) -> "Scene":
    """Still water ``h0`` behind a gate at x = 0 and ``h1`` in front of it [m].

    ``l0`` defaults to h0/20; ``dt`` to 0.04 s/m x l0 (the textbook's ratio);
    ``upstream`` / ``downstream`` to 5 h0 / 10 h0 (see the module docstring).  Lengths are
    rounded down to whole particles.  Extra keywords go to `Params`.  Raises ``ValueError``
    for h1 >= h0, h1 <= 0, or an h1 thinner than two particles (a layer one particle deep
    has no inner particle, hence no pressure).
    """
    h0 = check_positive("h0", h0, 10.0)
    if isinstance(h1, bool) or not isinstance(h1, (int, float)) or not math.isfinite(h1):
        raise ValueError(f"h1={h1!r} must be a number in (0, h0={h0:g}) m")
    if not 0 < h1 < h0:
        raise ValueError(f"h1={h1!r} is out of range; h1 must be in (0, h0={h0:g}) m (the "
                         f"downstream water is shallower than the reservoir and not dry)")
    l0 = check_positive("l0", h0 / H0_OVER_L0 if l0 is None else l0, 1.0)
    if h1 < 2 * l0 - 1e-12:
        raise ValueError(f"h1={h1:g} m is thinner than two particles (l0={l0:g} m); h1 must "
                         f"be at least 2 l0 = {2 * l0:g} m: use a smaller l0")
    up = check_positive("upstream", UPSTREAM_H0 * h0 if upstream is None else upstream, 1e3)
    down = check_positive("downstream", DOWNSTREAM_H0 * h0 if downstream is None
                          else downstream, 1e3)
    up = math.floor(up / l0 + 1e-9) * l0
    down = math.floor(down / l0 + 1e-9) * l0
    if up < 2 * l0 or down < 2 * l0:
        raise ValueError(f"upstream={up:g} m and downstream={down:g} m must be at least 2 l0")
    p = Params(l0=l0, dt=dt if dt is not None else 0.04 * l0, **params)
    wall = math.ceil(1.5 * h0 / l0) * l0
    t = 4 * l0
    check_particle_budget(estimate_count((up + down + 2 * t) * (wall + t), l0), l0,
                          p.max_particles, "wet-bed flume")
    solids = [(-up - t, -up, -t, wall), (down, down + t, -t, wall),
              (-up - t, down + t, -t, 0.0)]
    blocks = [(fill_rectangle(-up, 0.0, 0.0, h0, l0), 1),
              (fill_rectangle(0.0, down, 0.0, h1, l0), 2)]
    tau = math.sqrt(h0 / p.g)
    info = dict(geometry="wet-bed", h0=h0, h1=h1, upstream=up, downstream=down,
                wall_height=wall, gate_x=0.0, time_scale=tau,
                depth_profile=dict(x0=-up, x1=down, bin_width=2 * l0,
                                   interval=SAMPLE_TAU * tau))
    domain = (-up - t, down + t, -t, wall + max(0.5, wall))
    return assemble_scene("dam-break-wet-bed", blocks, solids, p,
                          bbox=(-up, down, 0.0, wall), domain=domain, info=info,
                          group_names={0: "solid", 1: "reservoir water",
                                       2: "downstream water"})
