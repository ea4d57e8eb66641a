"""Reference data and error measures for validation (Martin & Moyce 1952, hydrostatics,
Stoker's wet-bed dam break, weir rating formulas).

The data files ship inside the package, in ``mps/data/`` (its README gives their sources
and how they were digitised); `data_dir` finds them, or the environment variable
``MPS_DATA_DIR`` names another folder of files in the same format.
"""
from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np

from mps.scenes import MM_A

#: Martin & Moyce aligned each run's clock so that Z = 1.44 at T = 1.19
MM_ALIGN_Z, MM_ALIGN_T = 1.44, 1.19
#: bound on the still tank's time-mean bed pressure error (tests/validation/test_validation.py says why)
TANK_MEAN_BOUND = 0.03
#: bound on Martin & Moyce's aligned RMS front error (the data's own scatter is 2.6-4.5%)
MM_RMS_BOUND = 0.06
#: bounds on the wet-bed bore against Stoker (tests/validation/test_validation_bore.py says why)
BORE_SPEED_BOUND, BORE_HEIGHT_BOUND = 0.05, 0.10
#: bounds on the weir rating against the weir formulas (tests/validation/test_validation_weir.py)
RATING_MEAN_BOUND, RATING_RMS_BOUND = 0.10, 0.20


def data_dir() -> Path:
    """Folder of the reference data: $MPS_DATA_DIR, else ``mps/data`` in the package."""
    env = os.environ.get("MPS_DATA_DIR")
    if env:
        return Path(env)
    return Path(__file__).resolve().parent / "data"


def read_csv_table(path) -> dict:
    """A small CSV with '#' comment lines and a header row: {column: float array}."""
    lines = [ln.strip() for ln in Path(path).read_text(encoding="utf-8").splitlines()]
    lines = [ln for ln in lines if ln and not ln.startswith("#")]
    header = [h.strip() for h in lines[0].split(",")]
    rows = np.array([[float(v) for v in ln.split(",")] for ln in lines[1:]])
    return {h: rows[:, k] for k, h in enumerate(header)}


def martin_moyce_front():
    """Table 2 of Martin & Moyce (1952), n^2 = 2: (T, Z) with T = t sqrt(2g/a), Z = x/a."""
    d = read_csv_table(data_dir() / "martin_moyce_1952_table2_front.csv")
    return d["T"], d["Z"]


def martin_moyce_height():
    """Table 6: residual column height, tau = t sqrt(g/a), H = eta/(2a)."""
    d = read_csv_table(data_dir() / "martin_moyce_1952_table6_height.csv")
    return d["tau"], d["H"]


def front_errors(t, front, a=MM_A, g=9.81):
    """Compare a simulated front with Table 2.

    ``t`` [s] and ``front`` [m, from the back wall's face] are the simulated series.
    Returns dict with the clock shift (the experimenters' alignment: the simulated time is
    shifted so that Z = 1.44 falls at T = 1.19; ``time_shift_T`` is what is added to the
    simulated T, so a positive shift means the simulated front reached Z = 1.44 before
    T = 1.19: the simulation was early, ahead of the experiment, and its clock is moved
    later; negative means it was late),
    the RMS relative error of Z at the table's T after alignment and without it, and the
    compared points.  Only table points inside the simulated time range count.
    """
    T_exp, Z_exp = martin_moyce_front()
    T = np.asarray(t) * np.sqrt(2 * g / a)
    Z = np.asarray(front) / a
    # the front only advances: use its running maximum so the crossing is unique
    Zm = np.maximum.accumulate(Z)
    if Zm[-1] < MM_ALIGN_Z:
        raise ValueError(f"the simulated front never reaches Z = {MM_ALIGN_Z} "
                         f"(max Z = {Zm[-1]:.3f}): run longer")
    k = int(np.argmax(Zm >= MM_ALIGN_Z))
    T_cross = np.interp(MM_ALIGN_Z, Zm[k - 1:k + 1], T[k - 1:k + 1]) if k > 0 else T[0]
    shift = MM_ALIGN_T - T_cross            # add to simulated T
    T_al = T + shift
    use_al = (T_exp >= T_al[0]) & (T_exp <= T_al[-1])
    use_raw = (T_exp >= T[0]) & (T_exp <= T[-1])
    Z_al = np.interp(T_exp[use_al], T_al, Zm)
    Z_raw = np.interp(T_exp[use_raw], T, Zm)
    rms = lambda zs, ze: float(np.sqrt(np.mean(((zs - ze) / ze) ** 2)))
    return dict(time_shift_T=float(shift), time_shift_s=float(shift / np.sqrt(2 * g / a)),
                rms_aligned=rms(Z_al, Z_exp[use_al]), rms_raw=rms(Z_raw, Z_exp[use_raw]),
                T_exp=T_exp[use_al], Z_exp=Z_exp[use_al], Z_sim_aligned=Z_al,
                n_points=int(use_al.sum()))


def hydrostatic_errors(result, t_from=None):
    """Time-mean and temporal spread of the probe pressure against rho g (H - y).

    Uses the probe's samples after ``t_from`` (default: the second half of the run).  At
    each sample the reference is the hydrostatic pressure at the mean height y of the
    particles the probe averaged (pressure is linear in y, so that is the exact mean of the
    hydrostatic field over them); errors are relative to the time-mean reference.
    """
    info = result.meta["info"]
    p = result.meta["params"]
    t = result.series["t"]
    t_from = t[-1] / 2 if t_from is None else t_from
    m = (t > t_from) & (result.series["probe_n"] > 0)
    if not m.any():
        raise ValueError("the probe saw no water after t_from; nothing to compare")
    ref_t = p["rho"] * p["g"] * (info["water_height"] - result.series["probe_y"][m])
    probe = result.series["probe_p"][m]
    ref = float(ref_t.mean())
    return dict(reference_pa=ref, mean_pa=float(probe.mean()),
                error_mean=float(probe.mean() / ref - 1.0),
                error_std=float(np.std(probe - ref_t) / ref), t_from=float(t_from),
                probe_y=float(result.series["probe_y"][m].mean()))


# ----------------------------------------------------------------------------------------
# Stoker (1957): the dam break over a wet bed, shallow-water Riemann problem
# ----------------------------------------------------------------------------------------
def _bisect(f, a, b, tol=1e-15, maxiter=200):
    """A root of ``f`` in [a, b], where f(a) and f(b) differ in sign, by bisection."""
    fa, fb = f(a), f(b)
    if fa == 0:
        return a
    if fb == 0:
        return b
    if (fa > 0) == (fb > 0):
        raise ValueError(f"no sign change of the function on [{a:g}, {b:g}]")
    for _ in range(maxiter):
        m = 0.5 * (a + b)
        fm = f(m)
        if fm == 0 or (b - a) <= tol * max(abs(a), abs(b)):
            return m
        if (fm > 0) == (fa > 0):
            a, fa = m, fm
        else:
            b = m
    return 0.5 * (a + b)


def stoker_wet_bed(h0: float, h1: float, g: float = 9.81) -> dict:
    """Stoker's (1957) solution of the wet-bed dam break (shallow-water equations).

    Still water of depth ``h0`` [m] for x < 0 and ``h1`` (0 < h1 < h0) for x > 0 at t = 0,
    horizontal frictionless bed.  The solution is self-similar in x/t: a rarefaction runs
    upstream into the reservoir, a bore (shock) runs downstream, and a uniform state
    (h2, u2) lies between them.  Its two conditions:

    - across the rarefaction the Riemann invariant u + 2 sqrt(g h) is that of the still
      reservoir: u2 = 2 (sqrt(g h0) - sqrt(g h2));
    - across the bore, moving at S into still water h1, mass and momentum (Rankine-Hugoniot):
      S (h2 - h1) = h2 u2 and S h2 u2 = h2 u2^2 + g (h2^2 - h1^2) / 2, which give
      S = sqrt(g h2 (h2 + h1) / (2 h1)) and u2 = S (1 - h1 / h2).

    h2 is the root in (h1, h0) of 2 (sqrt(g h0) - sqrt(g h2)) - S(h2) (1 - h1/h2), found by
    bisection (the function falls monotonically from 2 (sqrt(g h0) - sqrt(g h1)) > 0 at
    h2 = h1 to a negative value at h2 = h0).

    Returns a dict [SI]: ``h2`` (bore height: depth behind the bore), ``u2`` (velocity
    there), ``bore_speed`` S, ``c0``, ``c2`` (wave speeds sqrt(g h)), ``head_speed`` = -c0
    and ``tail_speed`` = u2 - c2 (edges of the rarefaction), ``h_gate``, ``u_gate`` (the
    state at x = 0: the critical h = 4 h0 / 9, u = 2 c0 / 3 when the tail moves
    downstream, h1/h0 below about 0.138; else h2, u2).
    """
    h0 = float(h0)
    h1 = float(h1)
    if not (math.isfinite(h0) and h0 > 0):
        raise ValueError(f"h0={h0!r} must be a finite depth > 0 [m]")
    if not (math.isfinite(h1) and 0 < h1 < h0):
        raise ValueError(f"h1={h1!r} must be a depth in (0, h0={h0:g}) m: the downstream "
                         f"water must be shallower than the reservoir and not dry")
    if not (math.isfinite(g) and g > 0):
        raise ValueError(f"g={g!r} must be > 0")
    c0 = math.sqrt(g * h0)

    def shock_speed(h2):
        return math.sqrt(g * h2 * (h2 + h1) / (2.0 * h1))

    def mismatch(h2):
        return 2.0 * (c0 - math.sqrt(g * h2)) - shock_speed(h2) * (1.0 - h1 / h2)

    h2 = _bisect(mismatch, h1, h0)
    S = shock_speed(h2)
    u2 = S * (1.0 - h1 / h2)
    c2 = math.sqrt(g * h2)
    tail = u2 - c2
    if tail > 0:
        h_gate, u_gate = 4.0 * h0 / 9.0, 2.0 * c0 / 3.0
    else:
        h_gate, u_gate = h2, u2
    return dict(h0=h0, h1=h1, g=float(g), h2=h2, u2=u2, bore_speed=S, c0=c0, c2=c2,
                head_speed=-c0, tail_speed=tail, h_gate=h_gate, u_gate=u_gate)


def stoker_depth(x, t, h0: float, h1: float, g: float = 9.81):
    """Stoker's depth h(x, t) [m] at positions ``x`` [m] (gate at x = 0) and time t > 0."""
    s = stoker_wet_bed(h0, h1, g)
    x = np.asarray(x, dtype=float)
    if t <= 0:
        return np.where(x < 0, h0, h1)
    xi = x / t
    c = (2.0 * s["c0"] - xi) / 3.0                  # inside the fan: u - c = x/t
    h = np.where(xi <= s["head_speed"], h0,
                 np.where(xi <= s["tail_speed"], c * c / g,
                          np.where(xi <= s["bore_speed"], s["h2"], h1)))
    return h


# ----------------------------------------------------------------------------------------
# Weir rating formulas (discharge per unit width q [m^2/s] against the head H [m])
# ----------------------------------------------------------------------------------------
#: H/L at and above which the weir counts as sharp-crested (the nappe springs clear of the
#: crest), and at and below which it counts as broad-crested (critical flow on the crest):
#: the usual classification of weirs by relative crest length, e.g. Hager & Schwalt,
#: J. Irrig. Drain. Eng. 120 (1994), and Chanson, The Hydraulics of Open Channel Flow (2004)
SHARP_H_OVER_L, BROAD_H_OVER_L = 1.5, 0.4
#: discharge coefficient of a square-edged broad-crested weir in
#: q = C_d (2/3)^(3/2) sqrt(g) H^(3/2): 0.848, i.e. q = 0.326 sqrt(2 g) H^(3/2)
#: (Bos, Discharge Measurement Structures, ILRI 1989, rectangular-profile weir).  The ideal
#: critical-flow value C_d = 1 (q = 0.385 sqrt(2 g) H^(3/2), a rounded nose with no
#: separation) is the upper bound; the paper's weir is a rectangular block, square edged.
BROAD_CD = 0.848


def rehbock_q(H, P, g: float = 9.81):
    """Rehbock's sharp-crested weir: q = (0.611 + 0.08 H/P) (2/3) sqrt(2 g) H^(3/2)
    (H head above the crest, P crest height above the bed) [m^2/s]."""
    H = np.asarray(H, dtype=float)
    return (0.611 + 0.08 * H / P) * (2.0 / 3.0) * np.sqrt(2.0 * g) * H ** 1.5


def broad_crested_q(H, g: float = 9.81, cd: float = BROAD_CD):
    """Broad-crested weir: critical depth 2H/3 on the crest, q = C_d (2/3)^(3/2) sqrt(g)
    H^(3/2) [m^2/s] (``cd`` = 1 the ideal, 0.848 square-edged: see `BROAD_CD`)."""
    H = np.asarray(H, dtype=float)
    return cd * (2.0 / 3.0) ** 1.5 * math.sqrt(g) * H ** 1.5


def weir_regime(H, L):
    """'sharp' where H/L >= 1.5, 'broad' where H/L <= 0.4, else 'transition'."""
    r = np.asarray(H, dtype=float) / L
    eps = 1e-9                          # 0.15 / 0.1 is 1.4999999999999998 in floating point
    return np.where(r >= SHARP_H_OVER_L - eps, "sharp",
                    np.where(r <= BROAD_H_OVER_L + eps, "broad", "transition"))


def weir_formula_q(H, L, P, g: float = 9.81, cd: float = BROAD_CD):
    """The rating formula valid at each head: q [m^2/s] and the regime name.

    ``H`` head above the crest [m], ``L`` crest length in the flow direction (the weir's
    thickness) [m], ``P`` crest height above the upstream bed [m].  Sharp-crested
    (H/L >= 1.5): `rehbock_q`.  Broad-crested (H/L <= 0.4): `broad_crested_q`.  In the
    transition the coefficient K of q = K sqrt(g) H^(3/2) is interpolated linearly in H/L
    between the broad-crested K at H/L = 0.4 and Rehbock's K (at this H/P) at H/L = 1.5:
    an assumption of this project (measured short-crested coefficients rise through this
    range from the broad to the sharp value, Hager & Schwalt 1994), documented as such.
    """
    H = np.asarray(H, dtype=float)
    if not (L > 0 and P > 0):
        raise ValueError(f"L={L!r} and P={P!r} must be > 0 [m]")
    r = H / L
    k_sharp = (0.611 + 0.08 * H / P) * (2.0 / 3.0) * math.sqrt(2.0)
    k_broad = cd * (2.0 / 3.0) ** 1.5
    w = np.clip((r - BROAD_H_OVER_L) / (SHARP_H_OVER_L - BROAD_H_OVER_L), 0.0, 1.0)
    k = (1.0 - w) * k_broad + w * k_sharp
    q = k * math.sqrt(g) * np.where(H > 0, H, 0.0) ** 1.5
    return q, weir_regime(H, L)


#: the bore is measured once established: t sqrt(g/h0) in [3, 8]
BORE_TAU = (3.0, 8.0)
#: the bore height is the mean depth from 2.5 h0 to 1 h0 behind the front: past the
#: front's roller, and inside the uniform state of Stoker's solution at t sqrt(g/h0) >= 3
#: for every h1/h0 >= 0.05 (the fan's tail lags the bore by >= 2.6 h0 there)
BORE_WINDOW_H0 = (2.5, 1.0)


#: which depth the measures read from `mps.driver.gauges.DepthProfile`
DEPTH_KEYS = {"surface": "depth_surface", "count": "depth"}


def _depth_series(result, measure):
    if measure not in DEPTH_KEYS:
        raise ValueError(f"measure={measure!r} is not known; measure must be one of "
                         f"{', '.join(DEPTH_KEYS)}")
    return np.asarray(result.extra[DEPTH_KEYS[measure]])


def bore_measurement(result, tau_range=BORE_TAU, window_h0=BORE_WINDOW_H0, smooth_h0=0.5,
                     measure="surface"):
    """Bore speed and height of a wet-bed dam break run, against Stoker's.

    Method (from the run's depth profile, `mps.driver.gauges.DepthProfile`, in bins 2 l0
    wide sampled every 0.05 sqrt(h0/g); ``measure`` 'surface' (default) reads the height
    of the free surface, the depth Stoker's incompressible water has, 'count' the
    particle count x l0^2 / bin width, the depth the water would have at its initial
    particle spacing; the two differ by the scheme's volume drift):

    - at each sample with t sqrt(g/h0) in ``tau_range`` (default 3 to 8, once the bore
      has formed and before the reflected rarefaction can reach it), the depth profile is
      smoothed by a centred moving average over ``smooth_h0`` h0 (default h0/2: a bin of
      2 l0 holds only tens of particles, and the still water ahead of the bore jitters by
      a particle or two per bin, enough to cross the threshold at h1/h0 = 0.45 without
      smoothing); the front is the furthest downstream x where that depth exceeds
      (h1 + h2)/2, h2 Stoker's bore height, interpolated linearly between that bin's
      centre and the next one's;
    - the bore speed is the slope of a least-squares line through front(t);
    - the bore height is the mean, over those samples, of the mean depth in the window
      from ``window_h0[0]`` h0 to ``window_h0[1]`` h0 behind the front.

    Returns a dict: bore_speed, bore_height (measured, m/s and m), bore_speed_stoker,
    bore_height_stoker, bore_speed_error, bore_height_error (relative, measured/Stoker - 1),
    the fit's residual RMS ``front_fit_rms`` [m], the samples ``t``, ``front``,
    ``height`` and the number of samples ``n_samples``.
    """
    info = result.meta["info"]
    g = result.meta["params"]["g"]
    h0, h1 = info["h0"], info["h1"]
    ref = stoker_wet_bed(h0, h1, g)
    t = np.asarray(result.extra["depth_t"])
    x = np.asarray(result.extra["depth_x"])
    depth = _depth_series(result, measure)
    tau = t * math.sqrt(g / h0)
    use = (tau >= tau_range[0] - 1e-9) & (tau <= tau_range[1] + 1e-9)
    if use.sum() < 3:
        raise ValueError(f"the run covers t sqrt(g/h0) up to {tau.max() if len(tau) else 0:.2f}"
                         f"; the bore is measured from {tau_range[0]:g} to {tau_range[1]:g}: "
                         f"run to t_end >= {tau_range[1] * math.sqrt(h0 / g):.3f} s")
    thr = 0.5 * (h1 + ref["h2"])
    from mps.driver.hydrograph import moving_average
    dx = float(x[1] - x[0]) if len(x) > 1 else 1.0
    n_smooth = max(1, int(round(smooth_h0 * h0 / dx)))
    fronts, heights, ts = [], [], []
    for k in np.flatnonzero(use):
        d = moving_average(depth[k], n_smooth)[0]
        above = np.flatnonzero(d > thr)
        if len(above) == 0:
            continue
        i = int(above[-1])
        if i + 1 < len(x):
            xf = x[i] + (x[i + 1] - x[i]) * (d[i] - thr) / (d[i] - d[i + 1])
        else:
            xf = x[i]
        win = (x >= xf - window_h0[0] * h0) & (x <= xf - window_h0[1] * h0)
        fronts.append(xf)
        heights.append(float(d[win].mean()) if win.any() else float("nan"))
        ts.append(t[k])
    if len(ts) < 3:
        raise ValueError(f"no bore deeper than (h1 + h2)/2 = {thr:.4g} m was found in the "
                         f"run's depth profile between t sqrt(g/h0) = {tau_range[0]:g} and "
                         f"{tau_range[1]:g}")
    ts, fronts, heights = np.asarray(ts), np.asarray(fronts), np.asarray(heights)
    A = np.column_stack([ts, np.ones_like(ts)])
    (speed, x_at_0), *_ = np.linalg.lstsq(A, fronts, rcond=None)
    fit_rms = float(np.sqrt(np.mean((A @ np.array([speed, x_at_0]) - fronts) ** 2)))
    height = float(np.nanmean(heights))
    return dict(bore_speed=float(speed), bore_height=height,
                bore_speed_stoker=ref["bore_speed"], bore_height_stoker=ref["h2"],
                bore_speed_error=float(speed / ref["bore_speed"] - 1.0),
                bore_height_error=float(height / ref["h2"] - 1.0),
                front_fit_rms=fit_rms, front_x_at_t0=float(x_at_0), n_samples=len(ts),
                t=ts, front=fronts, height=heights, h0=h0, h1=h1, threshold=thr,
                measure=measure)


def rating_measurement(result, t_from=None, min_head_l0=2.0, measure="surface"):
    """A weir-rating run's q(H) against the weir formulas (`weir_formula_q`).

    - H(t): the head above the crest at the scene's station (``info["station_x"]``, at
      least 4 H upstream of the weir): the mean over the depth-profile bins within 2 l0 of
      it (`mps.driver.gauges.DepthProfile`; ``measure`` 'surface', the default, the height
      of the free surface; 'count' the particle count x l0^2 per bin width, which reads
      low where the scheme lets the water expand) minus the crest height P, on the
      hydrograph's window centres and smoothed like q;
    - q(t): the count form at the crest's middle (`mps.driver.hydrograph`: net volume of
      fluid crossing per 0.02 s window), its 0.1 s centred moving average;
    - q_formula: the formula valid at each point's H/L, and its regime name;
    - ``rating_rms_error``: the RMS of q/q_formula - 1 over the quasi-steady part: from
      ``t_from`` (default: once the first drawdown wave, at sqrt(g (P + H0)), has passed
      the station and gone twice the station's distance on, t >= 3 x_station /
      sqrt(g (P + H0)), and at least 5 sqrt(H0/g) for the overflow to form) while
      H > ``min_head_l0`` l0.

    Returns a dict: ``rating`` rows [t, H, q, q_formula, regime] (every window),
    ``rating_rms_error``, ``rating_mean_error`` (mean of q/q_formula - 1) on the same
    points, ``quasi_steady_from`` [s], ``n_quasi_steady``, ``regimes`` (the regimes among
    the quasi-steady points, with counts), L, P.
    """
    info = result.meta["info"]
    pr = result.meta["params"]
    g, l0 = pr["g"], pr["l0"]
    L, P, H0 = info["weir_thickness"], info["weir_height"], info["head"]
    xs = info["station_x"]
    ex = result.extra
    tq = np.asarray(ex["q_t"])
    q = np.asarray(ex["q_count_smooth"])[0]
    dx = np.asarray(ex["depth_x"])
    near = np.abs(dx - xs) <= 2 * l0 + 1e-12
    td = np.asarray(ex["depth_t"])
    depth = _depth_series(result, measure)[:, near].mean(axis=1)
    from mps.driver.hydrograph import moving_average, SMOOTH
    dt_d = float(np.median(np.diff(td))) if len(td) > 1 else 1.0
    depth = moving_average(depth, max(1, int(round(SMOOTH / dt_d))))[0]
    filled = tq <= result.meta["t_reached"] + 1e-9
    tq, q = tq[filled], q[filled]
    H = np.interp(tq, td, depth) - P
    qf, regime = weir_formula_q(np.maximum(H, 0.0), L, P, g)
    if t_from is None:
        t_from = max(3.0 * abs(xs) / math.sqrt(g * (P + H0)), 5.0 * math.sqrt(H0 / g))
    qs = (tq >= t_from) & (H > min_head_l0 * l0) & (qf > 0)
    if qs.sum() < 3:
        raise ValueError(f"fewer than 3 quasi-steady points (t >= {t_from:.3f} s with H > "
                         f"{min_head_l0:g} l0): run longer or start with a larger head")
    rel = q[qs] / qf[qs] - 1.0
    names, counts = np.unique(regime[qs], return_counts=True)
    rows = [[float(a), float(b), float(c), float(d), str(e)]
            for a, b, c, d, e in zip(tq, H, q, qf, regime)]
    return dict(rating=rows, rating_rms_error=float(np.sqrt(np.mean(rel ** 2))),
                rating_mean_error=float(np.mean(rel)), quasi_steady_from=float(t_from),
                n_quasi_steady=int(qs.sum()),
                regimes={str(n): int(c) for n, c in zip(names, counts)},
                weir_thickness=float(L), weir_height=float(P),
                head_range=[float(H[qs].min()), float(H[qs].max())], measure=measure)
