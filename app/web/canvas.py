"""The web page's drawing geometry (pixels): standard library only, for Pyodide and
CPython.  ``main.py`` draws on the page's canvases what these return; the runs they draw
are `page.Run` objects (the explore bundle's or a live run's)."""
from __future__ import annotations

import math


class View:
    """Maps scene metres to canvas pixels: x along the bed to the right, y up.

    ``xlim``/``ylim`` are the metres shown; the scale is the same on both axes."""

    def __init__(self, width: int, height: int, xlim, ylim, margin: int = 4):
        self.width, self.height, self.margin = width, height, margin
        self.x0, self.x1 = xlim
        self.y0, self.y1 = ylim
        sx = (width - 2 * margin) / (self.x1 - self.x0)
        sy = (height - 2 * margin) / (self.y1 - self.y0)
        self.scale = min(sx, sy)

    def px(self, x: float, y: float) -> tuple:
        return (self.margin + (x - self.x0) * self.scale,
                self.height - self.margin - (y - self.y0) * self.scale)

    def rect(self, x0, x1, y0, y1) -> tuple:
        """(left, top, width, height) in pixels of the metre rectangle."""
        a = self.px(x0, y1)
        return (a[0], a[1], (x1 - x0) * self.scale, (y1 - y0) * self.scale)


def particle_rects(run, frame: int, view: View, l0: float) -> dict:
    """Per group, the (left, top, size) squares of the particles of ``frame``."""
    size = max(1.0, l0 * view.scale * 0.9)
    out = {}
    for x, y, g in run.particles(frame):
        px, py = view.px(x, y)
        out.setdefault(g, []).append((px - size / 2, py - size / 2, size))
    return out


def hydro_lines(run, width: int, height: int, qmax=None, margin=(34, 8, 8, 22),
                band=None):
    """Polylines of the smoothed hydrographs in a (width x height) plot.

    ``margin`` = (left, right, top, bottom) pixels.  Returns dict with 'in' and 'weir'
    (lists of (px, py)), 'qmax' and 'tmax' (the axes' ranges) and ``to_px(t, q)``; with
    an ensemble ``band`` (`band_of`) also 'band_in' and 'band_weir': closed polygons from
    the lowest to the highest run, and 'mean_in', 'mean_weir': the runs' mean."""
    h = run.hydro
    t = h["t"]
    tmax = t[-1] + 0.5 * (t[1] - t[0]) if len(t) > 1 else 1.0
    if qmax is None:
        qmax = max([0.0] + list(h["q_in"]) + list(h["q_weir"])
                   + (list(band["in"]["hi"]) + list(band["weir"]["hi"]) if band else []))
        qmax = nice_ceiling(qmax)
    left, right, top, bottom = margin
    w, hh = width - left - right, height - top - bottom

    def to_px(tt, q):
        return (left + tt / tmax * w, top + hh - max(0.0, min(q, qmax)) / qmax * hh)

    out = {"in": [to_px(a, b) for a, b in zip(t, h["q_in"])],
           "weir": [to_px(a, b) for a, b in zip(t, h["q_weir"])],
           "qmax": qmax, "tmax": tmax, "to_px": to_px}
    if band:
        bt = band["t"]
        for tag in ("in", "weir"):
            b = band[tag]
            out[f"band_{tag}"] = ([to_px(a, q) for a, q in zip(bt, b["hi"])]
                                  + [to_px(a, q) for a, q in reversed(list(zip(bt, b["lo"])))])
            out[f"mean_{tag}"] = [to_px(a, q) for a, q in zip(bt, b["mean"])]
    return out


def tick_divisions(qmax: float) -> int:
    """Intervals of the q axis so that ticks fall on round numbers (4 for 2 x 10^k)."""
    m = qmax / 10.0 ** math.floor(math.log10(qmax)) if qmax > 0 else 1.0
    return 4 if abs(m - 2.0) < 1e-9 else 5


def nice_ceiling(v: float) -> float:
    """Smallest of 1, 2, 2.5, 5 times a power of ten that is >= v (0.1 for v <= 0)."""
    if v <= 0:
        return 0.1
    e = math.floor(math.log10(v))
    for m in (1.0, 2.0, 2.5, 5.0, 10.0):
        c = m * 10.0 ** e
        if c >= v * (1 - 1e-12):
            return c
    return 10.0 ** (e + 1)  # pragma: no cover
