"""Plots shared by the command line, the lessons and the dashboard (matplotlib).

Each function draws on a given Axes (or makes a Figure) and returns it; none shows or
saves by itself except `save`.  The engine never imports this module.
"""
from __future__ import annotations

import numpy as np

from mps.physics.kinds import FLUID, WALL, DUMMY
GROUP_COLOURS = {1: "#1f77b4", 2: "#d62728", 3: "#2ca02c", 4: "#9467bd"}
WALL_COLOUR, DUMMY_COLOUR = "#555555", "#bbbbbb"


def figure(*args, **kwargs):
    """``plt.subplots`` (imported here so that importing this module costs nothing)."""
    import matplotlib.pyplot as plt
    return plt.subplots(*args, **kwargs)


def save(fig, path, dpi=110):
    fig.savefig(path, dpi=dpi, bbox_inches="tight")
    import matplotlib.pyplot as plt
    plt.close(fig)
    return path


def draw_particles(ax, pos, kind, group=None, size=None, show_dummy=True, colour_by=None,
                   cmap="viridis", vmax=None):
    """Scatter one snapshot: walls grey, dummies light grey, water by group (or by a field
    given in ``colour_by``, e.g. pressure).  Returns the fluid scatter artist."""
    pos = np.asarray(pos)
    kind = np.asarray(kind)
    if size is None:
        span = max(float(np.ptp(pos[:, 0])), 1e-9)
        size = max(0.3, min(20.0, 2.5e3 / (span / max(_spacing(pos), 1e-9)) ** 1.3))
    w = kind == WALL
    ax.scatter(pos[w, 0], pos[w, 1], s=size, c=WALL_COLOUR, marker="s", linewidths=0)
    if show_dummy:
        d = kind == DUMMY
        ax.scatter(pos[d, 0], pos[d, 1], s=size, c=DUMMY_COLOUR, marker="s", linewidths=0)
    f = kind == FLUID
    if colour_by is not None:
        art = ax.scatter(pos[f, 0], pos[f, 1], s=size, c=np.asarray(colour_by)[f], cmap=cmap,
                         vmin=0, vmax=vmax, linewidths=0)
    else:
        g = np.ones(len(kind), int) if group is None else np.asarray(group)
        cols = [GROUP_COLOURS.get(int(k), "#1f77b4") for k in g[f]]
        art = ax.scatter(pos[f, 0], pos[f, 1], s=size, c=cols, linewidths=0)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    return art


def _spacing(pos):
    if len(pos) < 2:
        return 1.0
    p = pos[: min(len(pos), 400)]
    d = np.hypot(*(p[:, None, :] - p[None, :, :]).transpose(2, 0, 1))
    d[d == 0] = np.inf
    return float(np.median(d.min(axis=1)))


def plot_front(result, experiment=None, a=None, ax=None):
    """Surge front against time; with ``experiment`` = (T, Z) and ``a``, in the
    dimensionless Martin & Moyce axes (aligned simulated curve and raw curve)."""
    if ax is None:
        fig, ax = figure(figsize=(6, 4))
    t, x = result.series["t"], result.series["front"]
    if experiment is None:
        ax.plot(t, x, label=f"MPS ({result.meta['backend']})")
        ax.set_xlabel("t [s]")
        ax.set_ylabel("front position [m]")
    else:
        from mps.validation import front_errors
        e = front_errors(t, x, a=a)
        T = t * np.sqrt(2 * 9.81 / a)
        ax.plot(T + e["time_shift_T"], np.maximum.accumulate(x / a),
                label=f"MPS aligned (shift {e['time_shift_T']:+.2f}): RMS "
                      f"{100 * e['rms_aligned']:.1f}%")
        ax.plot(T, x / a, ":", label=f"MPS raw: RMS {100 * e['rms_raw']:.1f}%")
        ax.plot(*experiment, "ko", ms=4, label="Martin & Moyce (1952), Table 2")
        ax.set_xlabel(r"$T = t\sqrt{2g/a}$")
        ax.set_ylabel(r"$Z = x/a$")
    ax.grid(alpha=0.3)
    ax.legend()
    return ax


def plot_probe(result, reference=None, ax=None):
    """Probe pressure against time, with the hydrostatic reference line."""
    if ax is None:
        fig, ax = figure(figsize=(6, 4))
    t, p = result.series["t"], result.series["probe_p"]
    ax.plot(t, p, lw=0.6, label="probe (mean over particles within its radius)")
    if reference is not None:
        ax.axhline(reference, color="k", ls="--", label=r"$\rho g (H - y)$")
        m = t > t[-1] / 2
        ax.axhline(p[m].mean(), color="C3", ls=":",
                   label=f"time mean, second half: {p[m].mean():.0f} Pa")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("pressure [Pa]")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    return ax


def plot_hydrograph(result, ax=None, form="count", label_suffix="", colour=None,
                    inflow=None, outflow=None):
    """The paper's Figure 3: discharge at the inflow section (dashed) and the weir's
    (solid; by default the scene's first and last, 4.0 m and 6.02 m on the weir), smoothed
    (0.1 s), with the raw 0.02 s windows faint behind, peaks marked, ratio in the legend."""
    from mps.driver.hydrograph import gauged_sections, peaks
    if ax is None:
        fig, ax = figure(figsize=(7, 4))
    ex = result.extra
    inflow, outflow = gauged_sections(ex, inflow, outflow)
    t = ex["q_t"]
    secs = list(np.asarray(ex["q_sections"]))
    pk = peaks(ex, inflow, outflow, form=form)["smooth"]
    col = colour or "C0"
    for X, ls, tag in ((inflow, "--", "in"), (outflow, "-", "weir")):
        s = int(np.argmin(np.abs(np.asarray(secs) - X)))
        ax.plot(t, ex[f"q_{form}"][s], ls, color=col, alpha=0.2, lw=0.8)
        ax.plot(t, ex[f"q_{form}_smooth"][s], ls, color=col, lw=1.8,
                label=f"x = {X:g} m{label_suffix}")
        ax.plot(pk[f"t_peak_{tag}"], pk[f"peak_q_{tag}"], "o", color=col)
    ratio = pk["peak_ratio"]
    if "ensemble_q" in ex and len(ex["ensemble_q"]):
        # an ensemble's members (mps.cli.weir --ensemble): their band and mean at the weir
        band, tb = np.asarray(ex["ensemble_q"]), np.asarray(ex["ensemble_t"])
        s = int(np.argmin(np.abs(np.asarray(secs) - outflow)))
        ax.fill_between(tb, band[:, s].min(axis=0), band[:, s].max(axis=0), color=col,
                        alpha=0.15, lw=0, label=f"x = {outflow:g} m: {len(band)} members")
        ax.plot(tb, band[:, s].mean(axis=0), ":", color=col, lw=1.2, label="members' mean")
        s_in = int(np.argmin(np.abs(np.asarray(secs) - inflow)))
        r = band[:, s].max(axis=1) / np.maximum(band[:, s_in].max(axis=1), 1e-300)
        sd = f" ± {r.std(ddof=1):.2f}" if len(r) > 1 else ""
        ax.plot([], [], " ", label=f"ensemble ratio {r.mean():.2f}{sd} ({len(r)} runs)")
    releases = result.meta.get("releases") or []
    if releases:
        from mps.driver.hydrograph import surge_peaks
        starts = [0.0] + [r["t_released"] for r in releases]
        for row in surge_peaks(ex, starts, inflow, outflow, form=form):
            if row["t_from"] > 0:
                ax.axvline(row["t_from"], color="0.5", lw=0.8, ls=":")
            r = row["peak_ratio"]
            ax.plot([], [], " ", label=f"surge {row['surge']}: ratio "
                                       f"{r:.2f}" if r else f"surge {row['surge']}: no inflow")
    else:
        ax.plot([], [], " ", label=f"peak ratio {ratio:.2f}" if ratio else "no inflow peak")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("q [m$^2$/s]")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    info = result.meta.get("info", {})
    water = (f"{len(releases) + 1} surges" if releases else
             f"pond {'on' if info.get('pond') else 'off'}")
    if info.get("slit_height"):
        water += f", slit {info['slit_height']:g} m"
    ax.set_title(f"hydrographs (l0 = {result.meta['params']['l0']:g} m, slope "
                 f"{info.get('slope_deg', 0):g} deg, {water})")
    return ax


def nearest_frames(result, times):
    """Indices of the snapshots nearest to each of ``times``."""
    ts = np.asarray(result.snapshots["t"])
    return [int(np.argmin(np.abs(ts - t))) for t in times]


def plot_snapshots(result, times, xlim=(3.5, 7.5), ylim=(-0.1, 0.7)):
    """The paper's Figure 2: particle snapshots at ``times``, block and pond water in two
    colours (so the entrainment of the pond is visible)."""
    idx = nearest_frames(result, times)
    fig, axes = figure(len(idx), 1, figsize=(8, 1.35 * len(idx)), sharex=True)
    axes = np.atleast_1d(axes)
    snap, group = result.snapshots, result.static["group"]
    for ax, k in zip(axes, idx):
        pos = snap["pos"][k]
        m = (pos[:, 0] > xlim[0] - 0.2) & (pos[:, 0] < xlim[1] + 0.2)
        draw_particles(ax, pos[m], snap["kind"][k][m], group[m], size=2, show_dummy=False)
        ax.set_xlim(*xlim)
        ax.set_ylim(*ylim)
        ax.set_ylabel("")
        ax.set_xlabel("")
        ax.text(0.01, 0.8, f"t = {snap['t'][k]:.2f} s", transform=ax.transAxes, fontsize=8)
    axes[-1].set_xlabel("x along the bed [m]  (blue: block water, red: pond water)")
    return fig


def animate(result, path, xlim=None, fps=10):
    """An animated GIF of the snapshots (Pillow writer)."""
    from matplotlib.animation import FuncAnimation, PillowWriter
    snap, group = result.snapshots, result.static["group"]
    fig, ax = figure(figsize=(9, 2.2))

    def frame(k):
        ax.clear()
        draw_particles(ax, snap["pos"][k], snap["kind"][k], group, size=1.5,
                       show_dummy=False)
        if xlim:
            ax.set_xlim(*xlim)
        ax.set_title(f"t = {snap['t'][k]:.2f} s", fontsize=9)

    anim = FuncAnimation(fig, frame, frames=len(snap["t"]))
    anim.save(path, writer=PillowWriter(fps=fps))
    import matplotlib.pyplot as plt
    plt.close(fig)
    return path
