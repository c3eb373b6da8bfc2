"""Polylines in pixels made ready to draw: split where they are not finite, clipped to a
box, thinned to what a pixel column shows, cut into dashes."""

from __future__ import annotations

import numpy as np

__all__ = ["clip", "dash", "finite_runs", "thin"]


def finite_runs(pts: np.ndarray) -> list[np.ndarray]:
    """The runs of consecutive finite points of ``pts`` (N, 2)."""
    ok = np.isfinite(pts).all(axis=1)
    if ok.all():
        return [pts]
    idx = np.flatnonzero(ok)
    if idx.size == 0:
        return []
    breaks = np.flatnonzero(np.diff(idx) > 1) + 1
    return [pts[g[0]:g[-1] + 1] for g in np.split(idx, breaks)]


def clip(p: np.ndarray, box: tuple[float, float, float, float]) -> list[np.ndarray]:
    """The parts of the polyline ``p`` (N, 2) inside ``box`` (Liang–Barsky per segment:
    a segment leaving the box ends on its edge)."""
    x0, y0, x1, y1 = box
    inside = (p[:, 0] >= x0) & (p[:, 0] <= x1) & (p[:, 1] >= y0) & (p[:, 1] <= y1)
    if inside.all():
        return [p]
    if len(p) < 2:
        return []
    a, b = p[:-1], p[1:]
    d = b - a
    t0, t1 = np.zeros(len(a)), np.ones(len(a))
    ok = np.ones(len(a), dtype=bool)
    with np.errstate(divide="ignore", invalid="ignore"):
        for k, lo, hi in ((0, x0, x1), (1, y0, y1)):
            dk = d[:, k]
            flat = dk == 0
            ok &= ~(flat & ((a[:, k] < lo) | (a[:, k] > hi)))
            ta, tb = (lo - a[:, k]) / dk, (hi - a[:, k]) / dk
            tmin, tmax = np.where(flat, -np.inf, np.minimum(ta, tb)), np.where(
                flat, np.inf, np.maximum(ta, tb))
            t0, t1 = np.maximum(t0, tmin), np.minimum(t1, tmax)
    ok &= t0 <= t1
    # a segment continues the previous one when both ends between them are inside
    joined = np.r_[False, ok[:-1] & (t1[:-1] == 1.0)] & (t0 == 0.0)
    idx = np.flatnonzero(ok)
    if idx.size == 0:
        return []
    starts = a[idx] + t0[idx, None] * d[idx]
    ends = a[idx] + t1[idx, None] * d[idx]
    new = ~joined[idx]
    # each piece: the start of its first segment, then every segment's end
    first = np.flatnonzero(new)
    pts = np.insert(ends, first, starts[first], axis=0)
    cuts = first[1:] + np.arange(1, first.size)
    return [q for q in np.split(pts, cuts) if len(q) >= 2]


def thin(p: np.ndarray, scale: int) -> np.ndarray:
    """At most four points (first, lowest, highest, last) per drawn pixel column of a
    curve whose x increases (a time series); other curves as they are."""
    n = len(p)
    width = (p[-1, 0] - p[0, 0]) * scale if n else 0.0
    if n < 8 or width <= 0 or n < 4 * width or np.any(np.diff(p[:, 0]) < 0):
        return p
    col = np.floor((p[:, 0] - p[0, 0]) * scale).astype(np.int64)
    starts = np.flatnonzero(np.r_[True, col[1:] != col[:-1]])
    ends = np.r_[starts[1:], n] - 1
    y = p[:, 1]
    lo = np.minimum.reduceat(y, starts)
    hi = np.maximum.reduceat(y, starts)
    x = p[starts, 0]
    out = np.empty((4 * starts.size, 2))
    out[0::4] = p[starts]
    out[1::4, 0], out[1::4, 1] = x, lo
    out[2::4, 0], out[2::4, 1] = x, hi
    out[3::4] = p[ends]
    return out


def dash(p: np.ndarray, pattern: np.ndarray) -> list[np.ndarray]:
    """The dashes of the polyline ``p`` (N, 2) [drawn px] by the on/off lengths
    ``pattern`` [drawn px], starting with a dash."""
    seg = np.hypot(*np.diff(p, axis=0).T)
    cum = np.r_[0.0, np.cumsum(seg)]
    total = float(cum[-1])
    period = float(pattern.sum())
    if total <= 0 or period <= 0:
        return [p]
    marks = np.r_[0.0, np.cumsum(pattern)]
    base = np.arange(int(total // period) + 1)[:, None] * period
    starts = (base + marks[0:-1:2][None, :]).ravel()
    stops = np.minimum((base + marks[1::2][None, :]).ravel(), total)
    keep = starts < total
    starts, stops = starts[keep], stops[keep]
    ts = np.concatenate([cum, starts, stops])
    ts.sort(kind="stable")
    xy = np.column_stack([np.interp(ts, cum, p[:, 0]), np.interp(ts, cum, p[:, 1])])
    lo = np.searchsorted(ts, starts, side="left")
    hi = np.searchsorted(ts, stops, side="right")
    return [xy[i:j] for i, j in zip(lo.tolist(), hi.tolist(), strict=True) if j - i >= 2]
