"""The dashboard's figures and readouts: hydrographs (PNG, CSV), the particle frames,
the readout and overlay tables, download links.  Plain functions of results; no widgets
(`app.dashboard_widgets`) and no runs (`app.dashboard_run`).
"""
from __future__ import annotations

import base64
import html
import io

import numpy as np

from mps.driver.hydrograph import peaks
from mps.output.result import Result
from mps.physics.kinds import FLUID, WALL
from mps.scenes.weir import SECTIONS as WEIR_SECTIONS

from . import ensemble as ens
from .dashboard_run import SCHEME_DEFAULT, T_END


def readout(result) -> dict:
    """The smoothed peaks (m^2/s, s) and their ratio of run 0 (the animated one), as
    `mps.driver.hydrograph.peaks` gives them; `app.ensemble.stats_of` has the ensemble's."""
    return peaks(result.extra)["smooth"]


#: the gauged sections the hydrographs show [m] and how they are drawn
SECTIONS = tuple(zip(WEIR_SECTIONS, ("--", "-"), ("in", "weir")))


def hydrograph_csv(result) -> str:
    """The hydrograph of ``result`` as CSV text: window centre and discharges (of run 0;
    for an ensemble also the runs' mean, min and max of the smoothed form)."""
    ex = result.extra
    secs = [float(x) for x in np.asarray(ex["q_sections"])]
    cols = [("t [s]", np.asarray(ex["q_t"]))]
    for key, what in (("q_count_smooth", "smoothed 0.1 s"), ("q_count", "raw 0.02 s"),
                      ("q_velocity_smooth", "velocity form, smoothed")):
        for s, x in enumerate(secs):
            cols.append((f"q at x={x:g} m, {what} [m^2/s]", np.asarray(ex[key])[s]))
    n = ens.stats_of(result)["finished"]
    for x, _, _ in SECTIONS:
        band = ens.band_of(result, x)
        if band is not None and len(band[0]) == len(cols[0][1]):
            for name, col in zip(("mean", "min", "max"), band[1:]):
                cols.append((f"q at x={x:g} m, smoothed 0.1 s, {name} of {n} runs [m^2/s]",
                             col))
    lines = [",".join(f'"{name}"' for name, _ in cols)]
    for row in zip(*(c for _, c in cols)):
        lines.append(",".join(f"{v:.6g}" for v in row))
    return "\n".join(lines) + "\n"


def light(result):
    """What the overlay keeps of a run: meta and hydrograph, not the snapshots."""
    return Result(meta=dict(result.meta), extra=dict(result.extra))


def plot_ensemble(ax, result, colour, label):
    """An ensemble's hydrographs at 4.0 m (dashed) and 6.02 m (solid): the band from the
    lowest to the highest of its runs (`app.ensemble.band_of`), their mean, and a dot at
    the mean peak (mean time, mean height); the ratio as mean ± sd in the legend."""
    stats = ens.stats_of(result)
    for x, ls, tag in SECTIONS:
        t, mean, lo, hi = ens.band_of(result, x)
        ax.fill_between(t, lo, hi, color=colour, alpha=0.18, lw=0)
        ax.plot(t, mean, ls, color=colour, lw=1.8,
                label=f"x = {x:g} m ({label}): mean")
        q, tp = stats[f"peak_q_{tag}"]["mean"], stats[f"t_peak_{tag}"]["mean"]
        if q is not None and tp is not None:
            ax.plot(tp, q, "o", color=colour)
    ax.plot([], [], " ", label=ens.ratio_text(stats))


def draw_hydrographs(ax, runs):
    """The overlay's hydrographs of ``runs`` [(label, result)], oldest first, on ``ax``:
    an ensemble as `plot_ensemble`, a single run as `mps.output.plotting.plot_hydrograph`."""
    from mps.output.plotting import plot_hydrograph
    for i, (label, res) in enumerate(runs):
        colour = f"C{i % 10}"
        if ens.band_of(res, SECTIONS[0][0]) is not None:
            plot_ensemble(ax, res, colour, label)
        else:
            plot_hydrograph(res, ax=ax, colour=colour, label_suffix=f" ({label})")
    bands = any(ens.band_of(r, SECTIONS[0][0]) is not None for _, r in runs)
    ax.set_title("q at x = 4.0 m dashed, 6.02 m solid; dots: the peaks"
                 + ("; shaded: lowest to highest of the runs" if bands else ""), fontsize=9)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("q [m$^2$/s]")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, ncol=2 if len(runs) > 2 else 1, loc="upper right")
    ax.set_xlim(0, max(float(np.max(r.extra["q_t"])) for _, r in runs) + 0.02)


def hydrograph_png(runs, dpi=90) -> bytes:
    """PNG of the hydrographs of ``runs`` [(label, result)], oldest first."""
    from matplotlib.figure import Figure
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    fig = Figure(figsize=(8.4, 4.0))
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    draw_hydrographs(ax, runs)
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi)
    return buf.getvalue()


class FrameRenderer:
    """Draws snapshot k of a result as a PNG (walls once, water by group)."""

    def __init__(self, result, dpi=80):
        from matplotlib.figure import Figure
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from mps.output.plotting import GROUP_COLOURS, WALL_COLOUR
        self.snap = result.snapshots
        self.group = np.asarray(result.static["group"])
        self.colours = np.array([GROUP_COLOURS.get(int(g), "#1f77b4") for g in self.group])
        self.dpi = dpi
        self.n_frames = len(self.snap["t"])
        info = result.meta.get("info", {})
        x_end = float(info.get("x_end", 10.0))
        self.fig = Figure(figsize=(9.6, 2.3))
        FigureCanvasAgg(self.fig)
        ax = self.ax = self.fig.add_subplot()
        pos0, kind0 = self.snap["pos"][0], self.snap["kind"][0]
        self.fig.subplots_adjust(left=0.04, right=0.99, top=0.86, bottom=0.22)
        # marker diameter = 0.9 l0 on the drawing's scale (points^2 for scatter)
        l0 = float(result.meta.get("params", {}).get("l0", 0.04))
        width_pt = 9.6 * 72 * 0.95
        diam = 0.9 * l0 * width_pt / (x_end + 0.25)
        w = kind0 == WALL
        ax.scatter(pos0[w, 0], pos0[w, 1], s=0.5 * diam ** 2, c=WALL_COLOUR, marker="s",
                   linewidths=0)
        self.water = ax.scatter([], [], s=diam ** 2, linewidths=0)
        ax.set_xlim(-0.2, x_end + 0.05)
        ax.set_ylim(-0.2, 0.75)
        ax.set_aspect("equal")
        ax.set_xlabel("x along the bed [m]   (blue: block water, red: pond water)", fontsize=8)
        ax.tick_params(labelsize=7)
        self.title = ax.set_title("", fontsize=9)
        self._cache = {}

    def png(self, k: int) -> bytes:
        k = int(min(max(k, 0), self.n_frames - 1))
        if k in self._cache:
            return self._cache[k]
        pos, kind = self.snap["pos"][k], self.snap["kind"][k]
        f = kind == FLUID
        self.water.set_offsets(pos[f])
        self.water.set_facecolor(self.colours[f])
        self.title.set_text(f"t = {float(self.snap['t'][k]):.2f} s")
        buf = io.BytesIO()
        self.fig.savefig(buf, format="png", dpi=self.dpi)
        self._cache[k] = buf.getvalue()
        return self._cache[k]


def data_link(data: bytes, mime: str, filename: str, text: str, cls: str) -> str:
    """An <a download> whose href carries the file itself (works in Voila, offline)."""
    b64 = base64.b64encode(data).decode("ascii")
    return (f'<a class="{cls}" download="{html.escape(filename)}" '
            f'href="data:{mime};base64,{b64}" style="margin-right:1.5em">{text}</a>')



def readout_html(stats) -> str:
    """The readout of a run's ensemble statistics (`app.ensemble.stats_of`; one run is an
    ensemble of one): each peak and the ratio as mean ± sd, and how many runs.  The spans
    carry the mean (``data-value``) and the sd (``data-sd``)."""
    def span(key, d, fmt):
        return (f"<span class='mps-{key}' data-value='{d.get('mean')!r}' "
                f"data-sd='{d.get('sd')!r}'>{ens.value_text(d, fmt)}</span>")
    return ("<div class='mps-readout' style='font-size:1.1em'>"
            f"peak at x = 4.0 m: {span('peak-in', stats['peak_q_in'], '.3f')} m²/s "
            f"(t = {ens.value_text(stats['t_peak_in'], '.2f')} s) · "
            f"peak at x = 6.02 m: {span('peak-weir', stats['peak_q_weir'], '.3f')} m²/s "
            f"(t = {ens.value_text(stats['t_peak_weir'], '.2f')} s) · weir / inflow peak "
            f"<b>ratio {span('peak-ratio', stats['peak_ratio'], '.2f')}</b> "
            f"(<span class='mps-runs' data-count='{stats['count']}' "
            f"data-finished='{stats['finished']}'>{ens.count_text(stats)}</span>)</div>")


def pond_effect_html(effect, slope_deg) -> str:
    """The pond effect's line (`app.ensemble.pond_effect_of`) at ``slope_deg``; the div
    carries the difference and its 90% interval (``data-difference``, ``data-lo90``,
    ``data-hi90``)."""
    d = effect.get("difference") or {}
    return (f"<div class='mps-pond-effect' data-difference='{d.get('value')!r}' "
            f"data-lo90='{d.get('lo90')!r}' data-hi90='{d.get('hi90')!r}'>"
            f"{html.escape(ens.pond_effect_text(effect))} "
            f"(slope {slope_deg:g}°)</div>")


def answer_html(spec, result) -> str:
    """The one statement of the answer (`mps.answer.sentence`) beside every readout; the
    class scene's own ensemble (class resolution, 10°, pond, default scheme and step) is its
    class result, any other run is shown beside the answer file's class row."""
    from mps import answer
    norm = spec.normalized()
    is_class = (norm.resolution == "class" and norm.slope_deg == 10.0 and norm.pond
                and norm.scheme == SCHEME_DEFAULT and norm.dt is None
                and norm.adaptive is None and norm.t_end == T_END)
    a = answer.load()
    text = answer.sentence(a, ens.stats_of(result) if is_class else None)
    return (f"<div class='mps-answer' data-class-run='{int(is_class)}' "
            f"style='font-size:0.95em;margin-top:0.3em'>{html.escape(text)}</div>")


def overlay_html(runs) -> str:
    from matplotlib.colors import to_hex
    rows = []
    for i, (spec, res) in enumerate(runs):
        st = ens.stats_of(res)
        colour = to_hex(f"C{i % 10}")
        rows.append(f"<tr class='mps-overlay-row'><td style='color:{colour}'>&#9632; {i + 1}</td>"
                    f"<td>{html.escape(spec.label())}</td>"
                    f"<td>{ens.value_text(st['peak_q_in'], '.3f')}</td>"
                    f"<td>{ens.value_text(st['peak_q_weir'], '.3f')}</td>"
                    f"<td>{ens.value_text(st['peak_ratio'], '.2f')}</td>"
                    f"<td>{ens.count_text(st)}</td></tr>")
    return ("<table class='mps-overlay' style='border-collapse:collapse'>"
            "<tr><th>#</th><th>run</th><th>peak 4.0 m</th><th>peak 6.02 m</th>"
            "<th>ratio</th><th>runs</th></tr>" + "".join(rows) + "</table>")

