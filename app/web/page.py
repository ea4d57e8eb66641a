"""The web page's Python: standard library only, for Pyodide (Python 3.14) and CPython (3.11).

Everything the page computes lives here, and its drawing geometry in ``canvas.py``, so
that it can be unit-tested in CPython (tests/app/test_web.py); ``main.py`` only wires
them to the DOM.

The explore bundle
------------------
One file, ``explore.bin`` = zlib( MAGIC | u32 header length | header JSON | blobs ).
The header holds the grid, the static wall outline and, per run, its parameters, frame
times, hydrographs, peaks (computed by the engine, `mps.driver.hydrograph.peaks`), where its
blob lies and ``ensemble``: the statistics of the scene's ensemble of K runs (run 0 is the
one stored with frames; `app.web.explore.scene_ensemble`: K, each peak's and the ratio's
n/mean/sd/min/max/lo90/hi90, every run's peaks, ``band`` = the runs' mean, lowest and
highest hydrograph).  A live run has no ensemble; `live_comparison` places it against the
bundle's.  A run's blob is the group of each fluid particle (u8, 1 = block water,
2 = pond water) followed by its particle positions: per frame and particle, x and y as
unsigned 16-bit counts of ``res`` metres from the box corner (``box[0]``, ``box[2]``),
65535 = the particle has left the computation.  Frames after the first are stored as
differences from the previous frame (mod 2^16), low bytes then high bytes, which zlib
packs about twice as well as plain positions.  A live run (the web worker) sends the
same container with one run in it.
"""
from __future__ import annotations

import json
import math
import struct
import zlib

MAGIC = b"MPSW"
FORMAT_VERSION = 1
MISSING = 0xFFFF
#: largest stored coordinate count (65535 is MISSING)
QMAX = 0xFFFE

#: colours of the page (block water, pond water, walls) and the hydrograph lines
COLOURS = {1: "#1f6fd1", 2: "#19a974", "wall": "#6b6b6b", "in": "#d1481f", "weir": "#6a3fb5"}

#: live runs: allowed ranges (the class scene's slope range; t_end kept short on purpose,
#: the numpy path runs a few hundred steps per second in a browser at best)
LIVE_SLOPE = (0.0, 45.0)
LIVE_T_END = (0.01, 3.0)


# ---------------------------------------------------------------------------------------
# container
def pack(header: dict, blob: bytes, level: int = 9) -> bytes:
    """The container bytes for ``header`` (JSON-able) and ``blob``."""
    head = json.dumps(header, separators=(",", ":"), allow_nan=False).encode("utf-8")
    return zlib.compress(MAGIC + struct.pack("<I", len(head)) + head + bytes(blob), level)


def unpack(data) -> tuple:
    """(header dict, blob bytes) of a container; ValueError if it is not one."""
    try:
        raw = zlib.decompress(bytes(data))
    except zlib.error as e:
        raise ValueError(f"not an explore bundle (zlib: {e})") from None
    if raw[:4] != MAGIC or len(raw) < 8:
        raise ValueError("not an explore bundle (bad magic)")
    (n,) = struct.unpack("<I", raw[4:8])
    header = json.loads(raw[8:8 + n].decode("utf-8"))
    if header.get("version") != FORMAT_VERSION:
        raise ValueError(f"explore bundle version {header.get('version')!r}; this page reads "
                         f"version {FORMAT_VERSION}")
    return header, raw[8 + n:]


def encode_frames(frames, n: int) -> bytes:
    """Blob part of positions: ``frames`` is a list of F lists of 2n ints (x0, y0, x1, ...).

    Pure Python on purpose (the reference for the numpy encoder in bundle.py)."""
    prev = [0] * (2 * n)
    lo, hi = bytearray(), bytearray()
    for f in frames:
        if len(f) != 2 * n:
            raise ValueError(f"frame has {len(f)} values, expected {2 * n}")
        for k, v in enumerate(f):
            d = (v - prev[k]) & 0xFFFF
            lo.append(d & 0xFF)
            hi.append(d >> 8)
        prev = list(f)
    return bytes(lo) + bytes(hi)


def decode_frames(blob, n: int, n_frames: int) -> list:
    """Inverse of `encode_frames`: a list of ``n_frames`` lists of 2n ints."""
    m = 2 * n * n_frames
    if len(blob) != 2 * m:
        raise ValueError(f"position blob has {len(blob)} bytes, expected {2 * m}")
    lo, hi = blob[:m], blob[m:]
    frames, prev = [], [0] * (2 * n)
    for f in range(n_frames):
        a, b = f * 2 * n, (f + 1) * 2 * n
        cur = [(p + (l | (h << 8))) & 0xFFFF for p, l, h in zip(prev, lo[a:b], hi[a:b])]
        frames.append(cur)
        prev = cur
    return frames


# ---------------------------------------------------------------------------------------
# runs
def run_key(slope_deg: float, pond: bool) -> str:
    """The bundle's name of a run: slope to 0.1 degree and pond on/off, e.g. 's10.0-pond'."""
    return f"s{float(slope_deg):.1f}-{'pond' if pond else 'dry'}"


class Run:
    """One run of the bundle (or a live run): frames decoded on first use."""

    def __init__(self, info: dict, blob):
        self.info = info
        self.slope_deg = float(info["slope_deg"])
        self.pond = bool(info["pond"])
        self.key = info.get("key", run_key(self.slope_deg, self.pond))
        self.t = list(info["t"])
        self.n = int(info["n"])
        self.res = float(info["res"])
        self.box = list(info["box"])
        self.hydro = info["hydro"]
        self.peaks = info["peaks"]
        self.meta = info.get("meta", {})
        #: the scene's ensemble statistics (bundle runs), or None (a live run: one run)
        self.ensemble = info.get("ensemble")
        self._blob = blob
        self.groups = list(blob[:self.n])
        self._frames = None

    @property
    def n_frames(self) -> int:
        return len(self.t)

    @property
    def frames(self) -> list:
        if self._frames is None:
            self._frames = decode_frames(self._blob[self.n:], self.n, self.n_frames)
        return self._frames

    def particles(self, frame: int) -> list:
        """[(x [m], y [m], group), ...] of the particles still computed in ``frame``."""
        f = self.frames[clamp_frame(frame, self.n_frames)]
        x0, y0, res = self.box[0], self.box[2], self.res
        out = []
        for k in range(self.n):
            qx, qy = f[2 * k], f[2 * k + 1]
            if qx == MISSING:
                continue
            out.append((x0 + qx * res, y0 + qy * res, self.groups[k]))
        return out

    def count(self, frame: int) -> dict:
        """Particles of each group still in the computation at ``frame``."""
        f = self.frames[clamp_frame(frame, self.n_frames)]
        c = {1: 0, 2: 0}
        for k in range(self.n):
            if f[2 * k] != MISSING:
                c[self.groups[k]] = c.get(self.groups[k], 0) + 1
        return c


def clamp_frame(frame, n_frames: int) -> int:
    return max(0, min(int(frame), n_frames - 1))


class Bundle:
    """The explore bundle: ``runs`` by key, the slope grid, the static outline."""

    def __init__(self, data):
        header, blob = unpack(data)
        self.header = header
        self.scene = header["scene"]
        self.runs = {}
        for info in header["runs"]:
            a, b = info["offset"], info["offset"] + info["length"]
            run = Run(info, blob[a:b])
            self.runs[run.key] = run
        self.slopes = sorted({r.slope_deg for r in self.runs.values()})

    def get(self, slope_deg: float, pond: bool) -> Run:
        key = run_key(slope_deg, pond)
        if key not in self.runs:
            raise KeyError(f"no run for slope {slope_deg:g} deg, pond={'on' if pond else 'off'}"
                           f" in the bundle (slopes: {', '.join(f'{s:g}' for s in self.slopes)})")
        return self.runs[key]

    def nearest_slope(self, slope_deg: float) -> float:
        return min(self.slopes, key=lambda s: (abs(s - slope_deg), s))

    def has(self, slope_deg: float, pond: bool) -> bool:
        return run_key(slope_deg, pond) in self.runs

    def bracket(self, slope_deg: float) -> list:
        """The grid slopes next to ``slope_deg``: the one below and the one above (one
        slope if it is on the grid or outside it)."""
        below = [s for s in self.slopes if s <= slope_deg]
        above = [s for s in self.slopes if s >= slope_deg]
        return sorted({*below[-1:], *above[:1]})


def single_run(data) -> Run:
    """The one run of a live-run container."""
    header, blob = unpack(data)
    (info,) = header["runs"]
    return Run(info, blob[info["offset"]:info["offset"] + info["length"]])


# ---------------------------------------------------------------------------------------
# readouts
def fmt(v, digits: int = 3) -> str:
    """Numbers as the page shows them: fixed ``digits`` decimals, '-' for None/NaN."""
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "-"
    return f"{v:.{digits}f}"


def fmt_pm(d, digits: int = 3) -> str:
    """'1.43 ± 0.05' (mean ± sd) of a statistics dict, '1.43' for one value, '-' for none."""
    if not d or d.get("mean") is None:
        return "-"
    sd = d.get("sd")
    return fmt(d["mean"], digits) + ("" if sd is None else f" \u00b1 {fmt(sd, digits)}")


def count_text(ens: dict) -> str:
    """'4 runs', '1 run' or '3 of 4 runs' (finished of count)."""
    n, k = ens.get("finished", 0), ens.get("count", 0)
    return f"{n} of {k} runs" if n != k else f"{k} run{'s' if k != 1 else ''}"


def ratio_text(ens: dict) -> str:
    """'ratio 1.43 ± 0.05 (4 runs)': the ensemble's peak ratio, mean ± sd, K runs."""
    return f"ratio {fmt_pm(ens.get('peak_ratio'), 2)} ({count_text(ens)})"


def range_text(ens: dict) -> str:
    """'90% of the runs between 1.38 and 1.48 (lowest 1.37, highest 1.49)'."""
    d = ens.get("peak_ratio") or {}
    if d.get("lo90") is None:
        return "-"
    return (f"90% of the runs between {fmt(d['lo90'], 2)} and {fmt(d['hi90'], 2)} "
            f"(lowest {fmt(d['min'], 2)}, highest {fmt(d['max'], 2)})")


def ensemble_note(ens: dict) -> str:
    """What the reader must know about an ensemble: what its runs are, which did not
    finish."""
    k = ens.get("count", 0)
    text = (f"Run 0 of {k} is animated (the scene as built); the other runs start with the "
            f"fluid moved by {ens.get('jitter', 0):g} l0 (seed {ens.get('seed')}). The band "
            f"spans the lowest to the highest hydrograph of the finished runs.")
    for f in ens.get("failed") or []:
        first = (str(f.get("message") or "").splitlines() or [""])[0]
        text += f" Run {f.get('index')} did not finish ({f.get('status')}: {first})."
    return text


def live_comparison(run: Run, bundle) -> str:
    """Where a live run (one run, unperturbed) falls against the bundle's ensembles at the
    grid slopes next to it with the same pond."""
    grid_t = bundle.header.get("grid", {}).get("t_end")
    t_end = run.meta.get("t_end")
    if grid_t is not None and t_end is not None and t_end < grid_t - 1e-9:
        return (f"This live run is one run to t = {t_end:g} s; the bundle's runs go to "
                f"{grid_t:g} s, so its peaks cannot be set against their spread.")
    x = run.peaks.get("peak_ratio")
    parts, lows, highs = [], [], []
    for s in bundle.bracket(run.slope_deg):
        if not bundle.has(s, run.pond):
            continue
        e = bundle.get(s, run.pond).ensemble
        if not e or (e.get("peak_ratio") or {}).get("mean") is None:
            continue
        d = e["peak_ratio"]
        parts.append(f"{s:g}\u00b0: {ratio_text(e)}")
        lows.append(d["min"])
        highs.append(d["max"])
    head = f"This live run is one run (unperturbed): ratio {fmt(x, 2)}."
    if not parts:
        return head + " The bundle has no ensemble to compare it with."
    if x is None:
        where = "It has no ratio (no inflow peak)."
    elif x < min(lows):
        where = "It lies below the lowest of their runs."
    elif x > max(highs):
        where = "It lies above the highest of their runs."
    else:
        where = "It lies within the range of their runs."
    return (f"{head} The bundle's ensembles next to {run.slope_deg:g}\u00b0, pond "
            f"{'on' if run.pond else 'off'}: {'; '.join(parts)}. {where}")


def band_of(run: Run, bundle=None):
    """(band, label) the hydrograph plot shades: a bundle run's own ensemble band, for a
    live run the band at the nearest grid slope with the same pond (if its runs went as
    far); (None, '') when there is none."""
    if run.ensemble and run.ensemble.get("band"):
        return run.ensemble["band"], f"{run.ensemble['band']['runs']} runs"
    if bundle is None or not bundle.slopes:
        return None, ""
    s = bundle.nearest_slope(run.slope_deg)
    if not bundle.has(s, run.pond):
        return None, ""
    e = bundle.get(s, run.pond).ensemble
    if not e or not e.get("band") or \
            run.meta.get("t_end", 0) < bundle.header.get("grid", {}).get("t_end", 0) - 1e-9:
        return None, ""
    return e["band"], f"the bundle's {e['band']['runs']} runs at {s:g}\u00b0"


def readouts(run: Run, frame: int, bundle=None) -> dict:
    """Texts of the readout cells (element id -> text) for ``run`` at ``frame``; the
    ``ro-ens-*`` cells hold the scene's ensemble (a live run: its place against the
    ``bundle``'s ensembles)."""
    pk = run.peaks
    c = run.count(frame)
    frame = clamp_frame(frame, run.n_frames)
    ens = run.ensemble
    if ens:
        more = {"ro-ens-head": f"all {count_text(ens)}: mean \u00b1 sd",
                "ro-ens-qin": fmt_pm(ens.get("peak_q_in")),
                "ro-ens-qweir": fmt_pm(ens.get("peak_q_weir")),
                "ro-ens-ratio": ratio_text(ens), "ro-ens-range": range_text(ens),
                "ro-ens-note": ensemble_note(ens)}
    else:
        more = {"ro-ens-head": "one run", "ro-ens-qin": "-", "ro-ens-qweir": "-",
                "ro-ens-ratio": f"ratio {fmt(pk.get('peak_ratio'), 2)} (1 run)",
                "ro-ens-range": "-",
                "ro-ens-note": live_comparison(run, bundle) if bundle is not None else ""}
    more["ro-answer"] = answer_text(run, bundle)
    return {
        "ro-run": (f"slope {run.slope_deg:g}\u00b0, pond {'on' if run.pond else 'off'}"
                   + (" (live run)" if run.meta.get("live") else "")),
        "ro-note": run_note(run),
        "ro-t": f"{run.t[frame]:.2f} s",
        "ro-count": f"{c.get(1, 0)} block + {c.get(2, 0)} pond",
        "ro-qin": fmt(pk["peak_q_in"]),
        "ro-tin": fmt(pk["t_peak_in"], 2),
        "ro-qweir": fmt(pk["peak_q_weir"]),
        "ro-tweir": fmt(pk["t_peak_weir"], 2),
        "ro-ratio": fmt(pk["peak_ratio"]),
        **more,
    }


def answer_text(run: Run, bundle=None) -> str:
    """The one statement of the answer the bundle carries (`app.web.answer`): this run's
    sentence, or (a live run) the one beside the answer file's class row; '' without one."""
    a = (bundle.header.get("answer") if bundle is not None else None) or {}
    if run.meta.get("live"):
        return a.get("text", "")
    return (a.get("by_run") or {}).get(run.key) or a.get("text", "")


def run_note(run: Run) -> str:
    """What the reader must know about a run: it stopped early (unstable), or the water
    became too thin for a pressure (the engine's warning), else ''."""
    m = run.meta
    if m.get("status", "ok") != "ok":
        return (f"The engine stopped this run at t = {m.get('t_reached', run.t[-1]):.2f} s: "
                f"{m.get('message', m.get('status'))}. Frames and hydrographs end there.")
    if m.get("warnings"):
        return "Engine warning: " + m["warnings"][0]
    return ""


# ---------------------------------------------------------------------------------------
# live mode input
def live_request(slope_deg, pond, t_end) -> dict:
    """Validate a live-run request from the page's inputs (strings or numbers).

    Raises ValueError naming the parameter and its allowed range."""
    slope = _number("slope_deg", slope_deg, *LIVE_SLOPE)
    t = _number("t_end", t_end, *LIVE_T_END)
    if isinstance(pond, str):
        if pond.lower() not in ("true", "false", "on", "off", "1", "0"):
            raise ValueError(f"pond={pond!r} must be on or off")
        pond = pond.lower() in ("true", "on", "1")
    if not isinstance(pond, bool):
        raise ValueError(f"pond={pond!r} must be True or False")
    return {"slope_deg": slope, "pond": pond, "t_end": t}


def _number(name, value, lo, hi):
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name}={value!r} must be a number in [{lo:g}, {hi:g}]") from None
    if isinstance(value, bool) or not math.isfinite(v) or v < lo or v > hi:
        raise ValueError(f"{name}={value!r} is out of range; {name} must be in "
                         f"[{lo:g}, {hi:g}]")
    return v


def live_fingerprint(run: Run) -> dict:
    """What a live run computed, to compare the browser's numpy path with CPython's (the
    tests, `python -m app.timings --web-live`): peaks, steps, status, the engine's wall
    time, and sha256 of the frames (groups + quantised positions), of each frame and of
    the hydrographs."""
    import hashlib
    return {"peaks": run.peaks, "steps": run.meta.get("steps"),
            "t_reached": run.meta.get("t_reached"), "status": run.meta.get("status"),
            "engine_seconds": run.meta.get("wall_seconds"),
            "frames_sha256": hashlib.sha256(bytes(run._blob)).hexdigest(),
            # per frame (quantised positions): how long two runs stay bitwise equal
            "frame_sha": [hashlib.sha256(str(f).encode("ascii")).hexdigest()[:12]
                          for f in run.frames],
            "hydro_sha256": hashlib.sha256(json.dumps(run.hydro, sort_keys=True)
                                           .encode("utf-8")).hexdigest()}
