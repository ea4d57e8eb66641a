"""Plots shared by the command line, the lessons and the dashboard (matplotlib).

Each function draws on a given Axes (or makes a Figure) and returns it; none shows or
saves by itself except `save`.  The engine never imports this module.
"""
from __future__ import annotations

import numpy as np

from .scene import FLUID, WALL, DUMMY, GHOST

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
        from .validation import front_errors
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
