"""The paper's hydrograph: discharge per unit width through a section x = X.

Two measures, both per window of 0.02 s (the paper's):

- **count form** (exact volume flux): the net number of fluid particles whose centre
  crossed X downstream during the window, times l0^2 (a particle's volume per unit
  width), over the window length;
- **velocity form** (slab form): sum of u_x l0 over the fluid particles within a slab of
  width l0 centred on X, averaged over the window (time-weighted by dt).

The raw count is quantised (one particle = l0^2/0.02 s), so peaks are read from a centred
moving average over 0.1 s; raw and smoothed series are both kept.  `FORMS` names the three
readings of a peak every ensemble block reports (`form_peaks`): "smoothed" (the default),
"raw 0.02 s" count and "raw 0.02 s" velocity.  None of them is called the paper's: the
paper's sentence (the discharge "for each interval of 0.02 s from the particles that
crossed the section in that interval, from their x-velocity and the particle size") names
the 0.02 s interval, the crossing particles, u_x and l0, but no formula; a sum of u_x l0
over the particles that crossed is not a discharge (it grows with u_x^2) unless each is
weighted by its transit time l0 / u_x, which gives back the count form; the slab form is
the velocity reading that is one.
"""
from __future__ import annotations

import numpy as np

from mps.driver import loop_kernels
from mps.physics.kinds import FLUID
WINDOW = 0.02      # s, the paper's discharge interval
SMOOTH = 0.1       # s, centred moving average for reading peaks


class HydrographGauge:
    """Discharge at each of ``sections`` (x positions [m]) in windows of ``window`` s."""

    def __init__(self, sections, l0: float, t_end: float, window: float = WINDOW,
                 name: str = "q", gauged=None):
        self.x = np.asarray(sections, dtype=float)
        # the (inflow, outflow) pair the ratio is read at (the scene's info["gauged"]);
        # None: the first and the last section
        self.gauged = None if gauged is None else [float(v) for v in gauged]
        self.l0, self.window, self.name = l0, window, name
        self.nwin = int(np.ceil(t_end / window - 1e-9))
        self.count = np.zeros((len(self.x), self.nwin), dtype=np.int64)
        self.vel_int = np.zeros((len(self.x), self.nwin))
        self.time_in = np.zeros(self.nwin)
        self._prev_x = None
        self._prev_fluid = None
        self._t = 0.0
        self._cnt = np.zeros(len(self.x), dtype=np.int64)     # one record's sums
        self._usum = np.zeros(len(self.x))

    def record(self, t, state):
        x = state.pos[:, 0]
        if self._prev_x is not None and t > self._t:
            dt = t - self._t
            w = min(int((t - 1e-9 * dt) / self.window), self.nwin - 1)
            if loop_kernels.AVAILABLE:
                loop_kernels.crossings(x, self._prev_x, self._prev_fluid, state.kind,
                                       state.vel[:, 0], self.x, 0.5 * self.l0, self._cnt,
                                       self._usum)
                self.count[:, w] += self._cnt
                self.vel_int[:, w] += dt * self.l0 * self._usum
            else:
                was = self._prev_fluid
                x_was, x_prev = x[was], self._prev_x[was]
                fluid = state.kind == FLUID
                x_f, u_f = x[fluid], state.vel[fluid, 0]
                for s, X in enumerate(self.x):
                    before = x_prev < X
                    after = x_was >= X
                    self.count[s, w] += (int(np.sum(before & after)) -
                                         int(np.sum(~before & ~after)))
                    slab = np.abs(x_f - X) < 0.5 * self.l0
                    self.vel_int[s, w] += dt * float(np.sum(u_f[slab])) * self.l0
            self.time_in[w] += dt
        self._prev_x = x.copy()
        self._prev_fluid = state.kind == FLUID
        self._t = t

    def series(self):
        return {}

    def extra(self):
        """Window arrays: ``q_t`` (window centres), ``q_sections``, ``q_count`` and
        ``q_velocity`` (sections x windows, m^2/s), their smoothed versions, raw counts."""
        out = hydrograph_arrays(self.x, self.count, self.vel_int, self.time_in, self.l0,
                                self.window)
        if self.gauged is not None:
            out["q_gauged"] = np.asarray(self.gauged, dtype=float)
        return out


def hydrograph_arrays(sections, count, vel_int, time_in, l0, window=WINDOW):
    """Discharge series from per-window crossing counts and velocity integrals."""
    nwin = count.shape[1]
    filled = time_in > 0
    q_count = count * (l0 * l0) / window
    with np.errstate(invalid="ignore", divide="ignore"):
        q_vel = np.where(filled, vel_int / np.where(filled, time_in, 1.0), 0.0)
    t = (np.arange(nwin) + 0.5) * window
    k = max(1, int(round(SMOOTH / window)))
    return {"q_t": t, "q_sections": np.asarray(sections, dtype=float),
            "q_count": q_count, "q_velocity": q_vel,
            "q_count_smooth": moving_average(q_count, k),
            "q_velocity_smooth": moving_average(q_vel, k),
            "q_crossings": count, "q_window": np.array(window)}


def arrays_from_raw(raw: dict, l0: float, gauged=None) -> dict:
    """`hydrograph_arrays`' series again from what a member record keeps of them
    (`mps.ensemble.member.form_record`'s ``raw``: the window, the sections, the net
    crossings and the raw velocity form per window), so every form at every gauged section
    is read from a stored member without a rerun.  ``gauged``: the (inflow, outflow) pair
    of the ratio (the scene's ``info["gauged"]``), kept as ``q_gauged``."""
    window = float(raw["window"])
    count = np.asarray(raw["crossings"], dtype=float)
    q_count = count * (l0 * l0) / window
    q_vel = np.asarray(raw["velocity"], dtype=float)
    if count.ndim != 2 or q_vel.shape != count.shape or len(raw["sections"]) != len(count):
        raise ValueError("raw: crossings and velocity must be (sections x windows) arrays of "
                         f"the same shape, one row per section; got {count.shape}, "
                         f"{q_vel.shape}, {len(raw['sections'])} sections")
    k = max(1, int(round(SMOOTH / window)))
    out = {"q_t": (np.arange(count.shape[1]) + 0.5) * window,
           "q_sections": np.asarray(raw["sections"], dtype=float),
           "q_count": q_count, "q_velocity": q_vel,
           "q_count_smooth": moving_average(q_count, k),
           "q_velocity_smooth": moving_average(q_vel, k),
           "q_crossings": count.astype(np.int64), "q_window": np.array(window)}
    if gauged is not None:
        out["q_gauged"] = np.asarray(gauged, dtype=float)
    return out


def moving_average(a, k: int):
    """Centred moving average over ``k`` samples along the last axis (edges: the mean of
    the samples that exist, so a constant stays constant)."""
    a = np.atleast_2d(np.asarray(a, dtype=float))
    if k <= 1:
        return a.copy()
    lo = k // 2
    hi = k - lo - 1
    c = np.cumsum(np.pad(a, ((0, 0), (1, 0))), axis=1)
    n = a.shape[1]
    idx = np.arange(n)
    left = np.clip(idx - lo, 0, n)
    right = np.clip(idx + hi + 1, 0, n)
    return (c[:, right] - c[:, left]) / (right - left)


def gauged_sections(extra, inflow=None, outflow=None) -> tuple[float, float]:
    """(inflow, outflow) sections [m]: as given, else the pair the scene declared
    (``extra["q_gauged"]``, from its ``info["gauged"]``: the weir's inflow and crest
    sections, `mps.scenes.weir.SECTIONS`, among however many sections it gauges), else the
    first and the last of its sections (``extra["q_sections"]``)."""
    if "q_gauged" in extra:
        first, last = (float(v) for v in np.asarray(extra["q_gauged"], dtype=float))
    else:
        secs = np.asarray(extra["q_sections"], dtype=float)
        first, last = float(secs[0]), float(secs[-1])
    return (first if inflow is None else inflow, last if outflow is None else outflow)


#: the hydrograph forms a peak is read from: key -> (series key of `hydrograph_arrays`,
#: label, why).  "smoothed" is the default.
FORMS = {
    "smoothed": ("q_count_smooth", "smoothed (0.1 s moving average of the 0.02 s count)",
                 "the default: the raw 0.02 s count is quantised (one particle = l0^2 / "
                 "0.02 s) and its weir series is about twice as noisy as the inflow's, so a "
                 "raw peak is one lucky bin; the 0.1 s average reads the hydrograph's peak"),
    "raw_count": ("q_count", "raw 0.02 s count",
                  "net crossings of the section per 0.02 s interval x l0^2 / 0.02 s"),
    "raw_velocity": ("q_velocity", "raw 0.02 s velocity (slab form)",
                     "sum of u_x l0 over the particles within l0/2 of the section, "
                     "time-averaged over each 0.02 s interval"),
}
DEFAULT_FORM = "smoothed"


def form_peaks(extra, inflow=None, outflow=None) -> dict:
    """The peaks (`peaks`' keys) under every form of `FORMS`: {form: {peak_q_in,
    t_peak_in, peak_q_weir, t_peak_weir, peak_ratio}}."""
    inflow, outflow = gauged_sections(extra, inflow, outflow)
    out = {}
    for form, (key, _, _) in FORMS.items():
        out[form] = _peaks_of(extra, np.asarray(extra[key]), inflow, outflow)
    return out


def forms_block(extra, inflow=None, outflow=None) -> dict:
    """The summary's fields of every form: {"form": the default, "forms": {form: {label,
    why, peak_q_in, t_peak_in, peak_q_weir, t_peak_weir, peak_ratio}}} ({} for a run
    without the two sections)."""
    inflow, outflow = gauged_sections(extra, inflow, outflow)
    if inflow == outflow:                         # one section: no ratio to read
        return {}
    try:
        pk = form_peaks(extra, inflow, outflow)
    except ValueError:
        return {}
    return dict(form=DEFAULT_FORM,
                forms={f: dict(label=FORMS[f][1], why=FORMS[f][2], **row)
                       for f, row in pk.items()})


def _peaks_of(extra, q, inflow, outflow):
    """The peaks of the series ``q`` (sections x windows) at ``inflow`` and ``outflow``."""
    secs = np.asarray(extra["q_sections"])
    row = {}
    for tag, X in (("in", inflow), ("weir", outflow)):
        s = int(np.argmin(np.abs(secs - X)))
        if abs(secs[s] - X) > 1e-9:
            raise ValueError(f"no hydrograph section at x = {X} m; sections are "
                             f"{secs.tolist()}")
        k = int(np.argmax(q[s]))
        row[f"peak_q_{tag}"] = float(q[s, k])
        row[f"t_peak_{tag}"] = float(extra["q_t"][k])
    row["peak_ratio"] = (row["peak_q_weir"] / row["peak_q_in"]
                         if row["peak_q_in"] > 0 else None)
    return row


def peaks(extra, inflow=None, outflow=None, form="count"):
    """Peak discharge and its time at the inflow and outflow sections, and their ratio.

    ``inflow``/``outflow`` [m] default to the scene's first and last section
    (`gauged_sections`).

    Returns {'smooth': {...}, 'raw': {...}} with keys peak_q_in, t_peak_in, peak_q_weir,
    t_peak_weir, peak_ratio.  ``form`` chooses the count (default) or velocity measure.
    """
    inflow, outflow = gauged_sections(extra, inflow, outflow)
    return {label: _peaks_of(extra, np.asarray(extra[key]), inflow, outflow)
            for label, key in (("smooth", f"q_{form}_smooth"), ("raw", f"q_{form}"))}


def surge_peaks(extra, release_times, inflow=None, outflow=None, form="count"):
    """Per-surge peaks of a surge train.

    Surge k owns the windows from its release time to the next surge's release (the last
    one to the end).  Returns one dict per surge: t_from, t_to, and from the smoothed
    series peak_q_in, t_peak_in, peak_q_weir, t_peak_weir, peak_ratio.
    """
    inflow, outflow = gauged_sections(extra, inflow, outflow)
    t = np.asarray(extra["q_t"])
    secs = np.asarray(extra["q_sections"])
    q = np.asarray(extra[f"q_{form}_smooth"])
    starts = sorted(float(v) for v in release_times)
    out = []
    for k, t0 in enumerate(starts):
        t1 = starts[k + 1] if k + 1 < len(starts) else float("inf")
        w = (t >= t0) & (t < t1)
        row = dict(surge=k + 1, t_from=t0, t_to=t1 if np.isfinite(t1) else float(t[-1]))
        for tag, X in (("in", inflow), ("weir", outflow)):
            s = int(np.argmin(np.abs(secs - X)))
            if abs(secs[s] - X) > 1e-9:
                raise ValueError(f"no hydrograph section at x = {X} m")
            if not w.any():
                row[f"peak_q_{tag}"], row[f"t_peak_{tag}"] = 0.0, t0
                continue
            i = int(np.argmax(np.where(w, q[s], -np.inf)))
            row[f"peak_q_{tag}"], row[f"t_peak_{tag}"] = float(q[s, i]), float(t[i])
        row["peak_ratio"] = (row["peak_q_weir"] / row["peak_q_in"]
                             if row["peak_q_in"] > 0 else None)
        out.append(row)
    return out
