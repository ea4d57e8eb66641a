"""The paper's scene: a dam-break surge down a sloping channel into a pond behind a weir.

Channel-aligned coordinates: x along the bed from the upstream end, y normal to it;
gravity is (g sin theta, -g cos theta).  Defaults are the paper's (Section 3):

- bed from x = 0 to ``length`` = 10 m, slope ``slope_deg`` = 10 degrees;
- an end wall at x = 0, ``end_wall_height`` = 0.6 m;
- a weir ``weir_height`` = 0.2 m high, upstream face at ``weir_x`` = 6.0 m,
  ``weir_thickness`` = 0.1 m (not given in the paper; built at least 3 particles thick,
  see below), solid: wall particles on its
  faces and crest, dummy particles inside;
- the L-shaped block released at t = 0: 0.5 m x 0.4 m at the upstream end joined to
  1.5 m x 0.2 m downstream of it;
- with ``pond=True`` the pond behind the weir filled to the crest with a truly
  horizontal surface: depth weir_height - (weir_x - x) tan theta;
- water past ``x_end`` (default: the channel end) leaves the computation.

Every region, water and solid alike, is cut from one particle lattice by one rule
(`mps.scenes.base.in_cell_region`: a cell belongs to a region when its centre lies inside
it), so the weir, the pond's surface and the block are the asked-for ones to within half a
particle at every l0; ``scene.info`` records the effective dimensions (`geometry_report`).
An l0 that leaves a feature (the weir's height, a part of the block) fewer than
`MIN_CELLS` particles across is refused.  The weir is built at
least 3 l0 thick: at l0 = 0.04 m a 0.1 m weir would be 2 particles thick, its crest
particles see too few neighbours to hold a pressure, and fast water (16-20 degrees, no
pond) was pushed into it; 3 particles hold.
"""
from __future__ import annotations

import math

import numpy as np

from mps.params import Params, check_positive, check_range
from mps.scenes.base import (assemble_scene, estimate_count,
                     check_particle_budget, lattice_centres)
from mps.scenes.registry import SceneEntry, SceneOption

#: Gauged sections of the paper's Figure 3 [m]: inflow (upstream of the pond), weir crest
SECTIONS = (4.0, 6.02)
SLOPE_RANGE = (0.0, 45.0)
BLOCK, POND = 1, 2
#: groups of the 2nd, 3rd, ... surge of a train
SURGE_GROUPS = (3, 4)
#: gap between the surges of the default train [s].  Chosen from a single surge run to 8 s
#: (class scene, no pond): the water over the weir falls from its peak near 1.8 s to a
#: trickle by 5 s, when the fluid left upstream changes by under 1% per 0.5 s (after that
#: only the surface jitter of the full pond spills over the crest)
TRAIN_GAP = 5.0
PAPER_BLOCK = ((0.5, 0.4), (1.5, 0.2))


def gauged_pair(sections) -> list:
    """The (inflow, weir crest) pair the peak ratio is read at among ``sections``: the
    paper's `SECTIONS` where both are gauged (a sensitivity study gauges more), else the
    first and the last section."""
    secs = [float(v) for v in sections]
    if all(any(abs(v - X) < 1e-9 for v in secs) for X in SECTIONS):
        return [float(X) for X in SECTIONS]
    return [secs[0], secs[-1]] if secs else []

#: The class scene: the reduced resolution the lessons and the dashboard run: l0 = 0.04 m,
#: computed only to x = 7.0 m (water past it leaves), idle walls asleep, the adaptive time
#: step: Courant 0.2 under dt = 0.002 s, the paper's 0.001 s at l0 = 0.02 m scaled with l0
#: (the same distance in particle sizes per step); 1,600 steps for 3 s instead of 3,000.
#: Its 6.02 m hydrograph stays within the full scene's own chaotic spread at the same l0
#: (RMS <= 11% of the peak, peak <= 24%, volume over the weir <= 9%, 1.5 times the full
#: scene's spread under solver-tolerance perturbations), against the full scene with the
#: same step rule and against the full scene at the paper's fixed 0.001 s
#: (tests/scenes/test_weir.py).
PAPER_L0, PAPER_DT = 0.02, 0.001
#: the fewest particles across the weir's height or a part of the block: with one, the
#: feature is a single row whose height the lattice can miss by half of it (a 0.2 m weir at
#: l0 = 0.15 m would be 0.15 m high); two keep it within a quarter
MIN_CELLS = 2


def class_dt(l0: float) -> float:
    """The class scenes' largest step at ``l0``: the paper's step scaled with l0 [s]."""
    return round(PAPER_DT * float(l0) / PAPER_L0, 12)


CLASS_SCENE = dict(l0=0.04, x_end=7.0, idle_walls=True, adaptive_dt=True, dt=class_dt(0.04))


#: at this l0 and finer the 'mixed' source at a fixed step is refused on the weir scene
#: (`weir_surge`): measured to blow up at the impact (issue 18)
MIXED_FIXED_DT_L0 = 0.02


def weir_surge(l0: float = PAPER_L0, slope_deg: float = 10.0, pond: bool = True, *,
               length: float = 10.0, weir_x: float = 6.0, weir_height: float = 0.2,
               weir_thickness: float = 0.1, end_wall_height: float = 0.6,
               block=((0.5, 0.4), (1.5, 0.2)), x_end: float | None = None,
               sections=SECTIONS, dt: float = PAPER_DT, surges=(), slit_height: float = 0.0,
               pond_level: float | None = None, min_cells: int = MIN_CELLS, **params):
    """Build the weir scene (see the module docstring).  Extra keywords go to `Params`.

    ``block`` is a list of (length, height) parts laid one after another from x = 0
    (empty: no surge, e.g. a still pond).  ``surges`` is a list of (t_release, block):
    more blocks released at the upstream end during the run, each once its space is free
    of water (a surge train, see `surge_train`).  ``pond_level`` is the pond's horizontal
    surface above the bed at the weir's face [m] (default: the crest, the paper's full pond;
    lower values, e.g. one l0 below, for the sensitivity study).  ``slit_height`` > 0 opens the weir at
    bed level up to that height (a slit check dam, so a pond drains between surges).
    ``dt`` defaults to the paper's 0.001 s.  Raises ``ValueError`` naming the parameter
    for impossible inputs (slope outside [0, 45] degrees, a weir past the channel end, a
    pond with weir_height <= 0, sections outside the channel, ...).
    """
    l0 = check_positive("l0", l0, 0.5)
    slope = check_range("slope_deg", slope_deg, *SLOPE_RANGE)
    length = check_positive("length", length, 1000.0)
    weir_x = check_positive("weir_x", weir_x, 1000.0)
    weir_height = check_range("weir_height", weir_height, 0.0, 100.0)
    weir_thickness = check_positive("weir_thickness", weir_thickness, 100.0)
    end_wall_height = check_positive("end_wall_height", end_wall_height, 100.0)
    if not isinstance(pond, (bool, np.bool_)):
        raise ValueError(f"pond={pond!r} must be True or False")
    x_end = length if x_end is None else check_positive("x_end", x_end, 1000.0)
    if x_end > length:
        raise ValueError(f"x_end={x_end:g} m is past the channel end; x_end must be in "
                         f"(0, length={length:g}]")
    weir_thickness_built = max(weir_thickness, 3 * l0)
    if weir_height > 0 and weir_x + weir_thickness_built > length:
        raise ValueError(f"the weir (weir_x={weir_x:g} m, weir_thickness={weir_thickness:g} m)"
                         f" lies past the channel end; weir_x must be in (0, "
                         f"{length - weir_thickness:g}] for length={length:g} m")
    weir_end = weir_x + weir_thickness_built
    if weir_height > 0 and weir_x < x_end < weir_end - 1e-9 * l0:
        raise ValueError(f"x_end={x_end:g} m ends inside the weir ({weir_x:g} to "
                         f"{weir_end:g} m at l0={l0:g} m): x_end must be at most "
                         f"weir_x={weir_x:g} m (no weir) or at least {weir_end:g} m")
    if pond and weir_height <= 0:
        raise ValueError(f"pond=True needs a weir to hold it: weir_height={weir_height:g} m "
                         f"must be > 0 (or use pond=False)")
    if weir_height > 0 and weir_height < l0:
        raise ValueError(f"weir_height={weir_height:g} m is smaller than one particle "
                         f"(l0={l0:g} m); weir_height must be 0 or at least l0")
    slit_height = check_range("slit_height", slit_height, 0.0, max(weir_height - l0, 0.0))
    if 0 < slit_height < l0:
        raise ValueError(f"slit_height={slit_height:g} m is smaller than one particle (l0="
                         f"{l0:g} m); slit_height must be 0 or in [l0, weir_height - l0]")
    sections = tuple(float(s) for s in sections)
    for s in sections:
        if not (0.0 < s < x_end):
            raise ValueError(f"section x={s:g} m lies outside the computed channel; sections "
                             f"must be in (0, x_end={x_end:g})")
    block = [(check_positive("block length", a, 100.0), check_positive("block height", b, 100.0))
             for a, b in (block or ())]
    block_len = sum(a for a, _ in block)
    if block_len > (weir_x if weir_height > 0 else x_end):
        raise ValueError(f"the block ({block_len:g} m long) reaches past the weir at "
                         f"weir_x={weir_x:g} m")
    if block and max(b for _, b in block) > end_wall_height:
        raise ValueError(f"the block is higher than the end wall (end_wall_height="
                         f"{end_wall_height:g} m)")
    for a, b in block:
        if a < l0 or b < l0:
            raise ValueError(f"l0={l0:g} m is larger than a part of the block ({a:g} m x "
                             f"{b:g} m); l0 must be at most {min(a, b):g} m")
    if pond_level is None:
        pond_level = weir_height
    pond_level = check_range("pond_level", pond_level, 0.0, weir_height)
    _check_resolved(l0, weir_height - slit_height if weir_height > 0 else None, block,
                    min_cells)

    p = Params(l0=l0, dt=dt, **params)
    if p.source == "mixed" and not p.adaptive_dt and block and l0 <= MIXED_FIXED_DT_L0:
        raise ValueError(
            f"source='mixed' with adaptive_dt=False (dt={p.dt:g} s) is refused on the weir "
            f"scene at l0={l0:g} m <= {MIXED_FIXED_DT_L0:g} m: the surge's impact on the weir "
            f"blows it up (measured at l0 = 0.02 m, dt = 1 ms: Courant number 3.3 at 1.43 s "
            f"with mixed_weight 0.01 and 0.2, at 2.0 s with mixed_weight=0.02, "
            f"compressibility=1e-7; issue 18); use adaptive_dt=True (or source='textbook')")
    t = 4 * l0
    theta = math.radians(slope)
    top = max(end_wall_height, weir_height) + 1.0
    est = estimate_count(x_end * 4 * l0 + sum(a * b for a, b in block) +
                         (weir_height ** 2 / max(math.tan(theta), 1e-3) if pond else 0.0) +
                         end_wall_height * t, l0) + int(x_end / l0) * 4
    check_particle_budget(est, l0, p.max_particles, "weir scene")

    solids = [(-t, 0.0, -t, end_wall_height),          # end wall at the upstream end
              (-t, x_end, -t, 0.0)]                     # the bed
    has_weir = weir_height > 0 and weir_x < x_end
    if has_weir:
        solids.append((weir_x, min(weir_x + weir_thickness_built, x_end), slit_height,
                       weir_height))

    block_pos = _block_particles(block, l0)
    fluid = [(block_pos, BLOCK)]
    pond_info = {}
    if pond and has_weir:
        pond_pos, reach = _pond_particles(l0, theta, weir_x, pond_level, block_pos)
        fluid.append((pond_pos, POND))
        pond_info = dict(pond_start_x=float(weir_x - reach), pond_particles=len(pond_pos),
                         pond_level=float(pond_level))

    later = []
    for k, item in enumerate(surges or ()):
        try:
            t_rel, blk = item
        except (TypeError, ValueError):
            raise ValueError(f"surges[{k}]={item!r} must be a pair (t_release, block)") from None
        t_rel = check_range(f"surges[{k}] t_release", t_rel, 0.0, 1.0e4)
        blk = [(check_positive("surge block length", a, 100.0),
                check_positive("surge block height", b, 100.0)) for a, b in blk]
        if sum(a for a, _ in blk) > (weir_x if has_weir else x_end) or \
                max(b for _, b in blk) > end_wall_height:
            raise ValueError(f"surges[{k}]: the block does not fit between the end wall "
                             f"and the weir")
        later.append((_block_particles(blk, l0), SURGE_GROUPS[min(k, len(SURGE_GROUPS) - 1)],
                      t_rel))

    gravity_dir = (math.sin(theta), -math.cos(theta))
    domain = (-t, x_end, -t, top + 1.0)
    crest = lattice_centres(slit_height, weir_height, l0) if has_weir else ()
    eff_h = float(crest[-1]) + 0.5 * l0 if len(crest) else 0.0   # the crest as built
    info = dict(slope_deg=slope, length=length, x_end=x_end, weir_x=weir_x,
                weir_height=weir_height, weir_thickness=weir_thickness_built,
                weir_thickness_requested=weir_thickness,
                weir_height_effective=eff_h, end_wall_height=end_wall_height,
                block=[list(b) for b in block], block_particles=len(block_pos), pond=bool(pond),
                sections=list(sections), gauged=gauged_pair(sections),
                wall_face_x=0.0, slit_height=slit_height, **pond_info)
    info["geometry"] = geometry_report(l0, theta, weir_x if has_weir else None, weir_height,
                                       eff_h, block, block_pos,
                                       pond_pos if (pond and has_weir) else None,
                                       pond_level)
    if pond_info == {} and has_weir:
        reach = weir_height / math.tan(theta) if theta > 0 else weir_x
        info["pond_region"] = [max(weir_x - reach, 0.0), weir_x]
    return assemble_scene("weir", fluid, solids, p, bbox=(0.0, x_end, 0.0, top),
                          gravity_dir=gravity_dir, domain=domain, info=info,
                          group_names={0: "solid", BLOCK: "block water", POND: "pond water",
                                       **{g: f"surge {k + 2}" for k, g in
                                          enumerate(SURGE_GROUPS)}},
                          later_blocks=later)


def _check_resolved(l0, weir_h, block, min_cells=MIN_CELLS):
    """Refuse an l0 that leaves the weir's height or a part of the block fewer than
    ``min_cells`` particles across (ValueError naming l0 and the smallest such feature).
    ``min_cells=1`` is for a scene that means a one-particle layer (a hard case)."""
    if isinstance(min_cells, bool) or not isinstance(min_cells, int) or min_cells < 1:
        raise ValueError(f"min_cells={min_cells!r} must be a whole number >= 1")
    feats = [] if weir_h is None else [("the weir's height", weir_h)]
    for k, (a, b) in enumerate(block or ()):
        feats += [(f"block part {k + 1}'s length", a), (f"block part {k + 1}'s height", b)]
    worst = None
    for name, size in feats:
        n = len(lattice_centres(0.0, size, l0))
        if n < min_cells and (worst is None or size < worst[1]):
            worst = (name, size, n)
    if worst:
        name, size, n = worst
        raise ValueError(f"l0={l0:g} m does not resolve {name} ({size:g} m: {n} particle"
                         f"{'s' if n != 1 else ''} across, at least {min_cells} needed); "
                         f"l0 must be below {size / (min_cells - 0.5):g} m")


def _pond_particles(l0, theta, weir_x, level, block_pos):
    """The pond: the lattice cells (the same centre test as every region) below the
    horizontal surface ``level`` m above the bed at the weir's face, upstream of the weir
    and downstream of the block.  Returns (positions, reach [m] of the pond from the
    weir)."""
    tan = math.tan(theta)
    reach = level / tan if tan > 0 else weir_x
    x_from = max(weir_x - reach, float(block_pos[:, 0].max()) + 0.5 * l0
                 if len(block_pos) else 0.0, 0.0)
    xs = lattice_centres(x_from, weir_x, l0)
    pts = []
    for x in xs:
        depth = min(level - (weir_x - x) * tan, level)
        ys = lattice_centres(0.0, depth, l0) if depth > 0 else ()
        pts.extend((x, y) for y in ys)
    return np.array(pts, dtype=float).reshape(-1, 2), reach


def geometry_report(l0, theta, weir_x, weir_height, eff_h, block, block_pos, pond_pos,
                    level) -> dict:
    """The scene as built beside the scene asked for: the weir's effective height, the
    block's and the pond's water areas per unit width (particles x l0^2) against the exact
    ones, and the pond's surface: its level at the weir and the largest gap between a
    column's top (highest particle + l0/2) and the exact surface over that column's centre.
    Every length is in metres, areas in m^2 (per metre of width)."""
    out = dict(l0=l0, weir_height=weir_height, weir_height_effective=eff_h,
               block_area=float(sum(a * b for a, b in block)),
               block_area_built=float(len(block_pos) * l0 * l0))
    if len(block_pos):
        # the block as built: runs of columns of equal height, in order along x
        ix = np.round(block_pos[:, 0] / l0 - 0.5).astype(int)
        tops = {}
        for i, y in zip(ix, block_pos[:, 1]):
            tops[i] = max(tops.get(i, 0.0), y + 0.5 * l0)
        cols = np.array(sorted(tops))
        heights = np.array([tops[i] for i in cols])
        runs, start = [], 0
        for k in range(1, len(cols) + 1):
            if k == len(cols) or not np.isclose(heights[k], heights[start]):
                runs.append(dict(x_from=float(cols[start] * l0),
                                 x_to=float((cols[k - 1] + 1) * l0),
                                 height=float(heights[start])))
                start = k
        out["block_parts_built"] = runs
    if pond_pos is not None and weir_x is not None:
        tan = math.tan(theta)
        exact = 0.5 * level * level / tan if tan > 0 else level * weir_x
        out.update(pond_level=level, pond_area=float(exact),
                   pond_area_built=float(len(pond_pos) * l0 * l0))
        if len(pond_pos):
            ix = np.round(pond_pos[:, 0] / l0 - 0.5).astype(int)
            top = {}
            for i, y in zip(ix, pond_pos[:, 1]):
                top[i] = max(top.get(i, 0.0), y + 0.5 * l0)
            cx = (np.array(sorted(top)) + 0.5) * l0
            tops = np.array([top[i] for i in sorted(top)])
            surf = np.minimum(level - (weir_x - cx) * tan, level)
            out.update(pond_level_effective=float(tops[-1]),
                       pond_surface_max_gap=float(np.max(np.abs(tops - surf))),
                       pond_x_from=float(cx[0] - 0.5 * l0))
    return out


def _block_particles(block, l0):
    """The L-shaped block: parts side by side from x = 0, on the scene's one lattice by the
    one cell test (`mps.scenes.base.in_cell_region`: a cell belongs to the part its centre
    falls in)."""
    parts, x0 = [], 0.0
    for a, b in block:
        xs = lattice_centres(x0, x0 + a, l0)
        ys = lattice_centres(0.0, b, l0)
        gx, gy = np.meshgrid(xs, ys, indexing="ij")
        parts.append(np.column_stack([gx.ravel(), gy.ravel()]))
        x0 += a
    return np.concatenate(parts) if parts else np.zeros((0, 2))


def surge_train(l0: float = 0.04, slope_deg: float = 10.0, n_surges: int = 2,
                gap: float = TRAIN_GAP, slit_height: float = 0.0, block=PAPER_BLOCK, **kw):
    """The paper's question made real: ``n_surges`` copies of the block, ``gap`` seconds
    apart, with NO pre-filled pond: the first surge makes the pond the next one runs into.

    With ``slit_height`` > 0 the weir is a slit dam and the pond drains between surges.
    Other keywords go to `weir_surge` (and through it to `Params`).
    """
    if isinstance(n_surges, bool) or not isinstance(n_surges, int) or not 1 <= n_surges <= 3:
        raise ValueError(f"n_surges={n_surges!r} must be a whole number in [1, 3]")
    gap = check_positive("gap", gap, 100.0)
    surges = [(k * gap, block) for k in range(1, n_surges)]
    return weir_surge(l0=l0, slope_deg=slope_deg, pond=False, block=block, surges=surges,
                      slit_height=slit_height, **kw)


def pond_fill(result, frame):
    """Fraction of the pond (filled to the crest) that holds water in snapshot ``frame``.

    Counts fluid particles below the horizontal crest-level surface behind the weir,
    over the number a full pond would hold (its area / l0^2).
    """
    info = result.meta["info"]
    l0 = result.meta["params"]["l0"]
    theta = math.radians(info["slope_deg"])
    xw, hw = info["weir_x"], info.get("weir_height_effective") or info["weir_height"]
    pos = result.snapshots["pos"][frame]
    p = pos[result.snapshots["kind"][frame] == 0]
    x, y = p[:, 0], p[:, 1]
    surface = hw - (xw - x) * math.tan(theta)
    inside = (x < xw) & (y < surface) & (y > 0)
    full = 0.5 * hw * hw / max(math.tan(theta), 1e-9) if theta > 0 else hw * xw
    return float(np.sum(inside) * l0 * l0 / full)


def class_scene(slope_deg: float = 10.0, pond: bool = True, **changes):
    """The class scene: `weir_surge` at the reduced resolution of `CLASS_SCENE`.

    Another ``l0`` keeps the rest of the class switches; unless ``dt`` is given too, its
    largest step scales with it as the class scene's does (dt = 0.001 s x l0 / 0.02 m, the
    paper's step at the paper's l0)."""
    kw = dict(CLASS_SCENE)
    if "l0" in changes and "dt" not in changes:
        kw["dt"] = class_dt(changes["l0"])
    kw.update(changes)
    return weir_surge(slope_deg=slope_deg, pond=pond, **kw)


#: the weir scene's own parameters, as ``python -m mps weir`` offers them
SLOPE_OPT = SceneOption("slope_deg", 10.0, "bed slope [degrees]", lo=SLOPE_RANGE[0],
                        hi=SLOPE_RANGE[1], flag="slope")
POND_OPT = SceneOption("pond", None, "the pond behind the weir filled to the crest",
                       type=bool,
                       default_text="on for one surge; a surge train starts with no pond")
X_END_OPT = SceneOption("x_end", None, "compute only up to this x [m] (water past it "
                        "leaves)", lo=0.0, lo_open=True, hi=1000.0,
                        default_text="the channel end, 10 m")
SURGES_OPT = SceneOption("surges", 1, "number of surges (2-3: a train with no pre-filled "
                         "pond)", type=int, lo=1, hi=3)
GAP_OPT = SceneOption("gap", None, "seconds between surges (with --surges 2 or 3)", lo=0.0,
                      lo_open=True, hi=100.0, default_text=f"{TRAIN_GAP:g} s")
SLIT_OPT = SceneOption("slit_height", 0.0, "opening at the foot of the weir [m] (0: solid "
                       "weir)", lo=0.0, hi=100.0)
SECTIONS_OPT = SceneOption("sections", None, "x of the gauged sections [m] (the ratio is read "
                           "at 4.0 and 6.02 m when both are among them)", type=tuple,
                           lo=0.0, lo_open=True, hi=1000.0,
                           default_text="4.0 and 6.02 m, the paper's")
POND_LEVEL_OPT = SceneOption("pond_level", None, "the pond's surface above the bed at the weir "
                             "[m] (one surge only)", lo=0.0, lo_open=True, hi=100.0,
                             default_text="the crest")


def weir_scene(l0: float = PAPER_L0, slope_deg: float = 10.0, pond: bool | None = None,
               x_end: float | None = None, surges: int = 1, gap: float | None = None,
               slit_height: float = 0.0, sections=None, pond_level: float | None = None,
               **params):
    """The paper's scene with one surge (`weir_surge`, pond filled unless ``pond=False``)
    or, with ``surges`` 2 or 3, a surge train ``gap`` seconds apart (`surge_train`, no
    pre-filled pond).  Refuses what would be silently ignored: ``gap`` with one surge,
    ``pond=True`` with a train.  Other keywords go to `Params`."""
    surges = SURGES_OPT.check(surges)
    gap = GAP_OPT.check(gap)
    if pond is not None and not isinstance(pond, bool):
        raise ValueError(f"pond={pond!r} must be True or False")
    common = dict(l0=l0, slope_deg=slope_deg, x_end=x_end, slit_height=slit_height, **params)
    if sections is not None:
        common["sections"] = tuple(SECTIONS_OPT.check(sections))
    if pond_level is not None:
        if surges != 1:
            raise ValueError(f"pond_level={pond_level:g} m needs one surge (a train starts "
                             f"with no pond); drop pond_level or set surges=1")
        common["pond_level"] = POND_LEVEL_OPT.check(pond_level)
    if surges == 1:
        if gap is not None:
            raise ValueError(f"gap={gap:g} s is the time between surges and needs surges=2 "
                             f"or 3; with surges=1 there is no gap (drop gap or set surges)")
        return weir_surge(pond=True if pond is None else pond, **common)
    if pond:
        raise ValueError(f"pond=True conflicts with surges={surges}: a surge train starts "
                         f"with no pond (its first surge fills it); drop pond or use "
                         f"surges=1")
    return surge_train(n_surges=surges, gap=TRAIN_GAP if gap is None else gap, **common)


def weir_t_end(options: dict) -> float:
    """Default simulated time of `weir_scene` [s]: 3 s past the last surge's release."""
    surges = options.get("surges") or 1
    gap = options.get("gap") or TRAIN_GAP
    return 3.0 + gap * (surges - 1)


#: the weir for the scene registry (`mps.scenes.registry`)
SCENES = (
    SceneEntry("weir", "the paper's surge over a weir (hydrographs, snapshots)", weir_scene,
               options=(SLOPE_OPT, POND_OPT, X_END_OPT, SURGES_OPT, GAP_OPT, SLIT_OPT,
                        SECTIONS_OPT, POND_LEVEL_OPT),
               t_end=weir_t_end,
               t_end_text="3 s; with --surges, 3 s past the last",
               param_defaults=dict(l0=f"{PAPER_L0:g} m, the paper's",
                                   dt=f"{PAPER_DT:g} s, the paper's")),
)
