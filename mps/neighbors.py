"""Neighbour search: a cell-linked list, written with whole-array numpy operations.

Space is cut into square cells of side ``radius``; a particle's neighbours within
``radius`` can only be in its own cell or the eight around it, so the search is O(N).
The result is a set of *ordered* pairs (i, j), i != j, both directions present, which is
what the sums over j != i of the paper's equations reduce over.
"""
from __future__ import annotations

from typing import NamedTuple

import numpy as np


class Pairs(NamedTuple):
    """Ordered neighbour pairs: for each pair, j is a neighbour of i.

    ``dx``, ``dy`` are the components of r_j - r_i [m] and ``r`` = |r_j - r_i| [m].
    Pairs are sorted by i, then j, so results do not depend on the search order.
    """
    i: np.ndarray
    j: np.ndarray
    dx: np.ndarray
    dy: np.ndarray
    r: np.ndarray

    def within(self, radius: float) -> "Pairs":
        """The subset of pairs closer than ``radius`` (strictly)."""
        keep = self.r < radius
        return Pairs(*(a[keep] for a in self))

    def where(self, mask: np.ndarray) -> "Pairs":
        return Pairs(*(a[mask] for a in self))


def _empty_pairs():
    z = np.zeros(0, dtype=np.int64)
    f = np.zeros(0, dtype=float)
    return Pairs(z, z.copy(), f, f.copy(), f.copy())


def neighbor_pairs(pos: np.ndarray, radius: float, active: np.ndarray | None = None) -> Pairs:
    """All ordered pairs (i, j), i != j, with |r_j - r_i| < radius, by a cell-linked list.

    ``pos`` is an (N, 2) array [m]; ``active`` an optional boolean mask of the particles that
    take part (ghosts, idle walls are left out).  Indices refer to rows of ``pos``.
    """
    pos = np.asarray(pos, dtype=float)
    n = len(pos)
    idx = np.arange(n) if active is None else np.flatnonzero(active)
    if len(idx) < 2:
        return _empty_pairs()
    p = pos[idx]
    origin = p.min(axis=0)
    cell = np.floor((p - origin) / radius).astype(np.int64)
    ncx = int(cell[:, 0].max()) + 1
    ncy = int(cell[:, 1].max()) + 1
    cid = cell[:, 0] * ncy + cell[:, 1]
    order = np.argsort(cid, kind="stable")
    sorted_cid = cid[order]
    ncell = ncx * ncy
    start = np.searchsorted(sorted_cid, np.arange(ncell), side="left")
    end = np.searchsorted(sorted_cid, np.arange(ncell), side="right")

    ii_parts, jj_parts = [], []
    local = np.arange(len(idx))
    for ox in (-1, 0, 1):
        for oy in (-1, 0, 1):
            cx = cell[:, 0] + ox
            cy = cell[:, 1] + oy
            ok = (cx >= 0) & (cx < ncx) & (cy >= 0) & (cy < ncy)
            nb = np.where(ok, cx * ncy + cy, 0)
            s = np.where(ok, start[nb], 0)
            cnt = np.where(ok, end[nb] - start[nb], 0)
            total = int(cnt.sum())
            if total == 0:
                continue
            ii = np.repeat(local, cnt)
            first = np.repeat(np.cumsum(cnt) - cnt, cnt)
            jj = order[np.repeat(s, cnt) + (np.arange(total) - first)]
            ii_parts.append(ii)
            jj_parts.append(jj)
    ii = np.concatenate(ii_parts)
    jj = np.concatenate(jj_parts)
    d = p[jj] - p[ii]
    r = np.hypot(d[:, 0], d[:, 1])
    keep = (r < radius) & (ii != jj)
    gi, gj = idx[ii[keep]], idx[jj[keep]]
    srt = np.lexsort((gj, gi))
    d = d[keep][srt]
    return Pairs(gi[srt], gj[srt], d[:, 0].copy(), d[:, 1].copy(), r[keep][srt])


def brute_force_pairs(pos: np.ndarray, radius: float, active: np.ndarray | None = None) -> Pairs:
    """All ordered pairs within ``radius`` by checking every pair: the O(N^2) oracle."""
    pos = np.asarray(pos, dtype=float)
    n = len(pos)
    idx = np.arange(n) if active is None else np.flatnonzero(active)
    p = pos[idx]
    d = p[None, :, :] - p[:, None, :]
    r = np.hypot(d[..., 0], d[..., 1])
    a, b = np.nonzero((r < radius) & ~np.eye(len(idx), dtype=bool))
    return Pairs(idx[a], idx[b], d[a, b, 0], d[a, b, 1], r[a, b])
