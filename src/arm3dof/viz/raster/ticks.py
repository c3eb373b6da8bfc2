"""Ticks chosen and labelled as matplotlib's defaults do, without importing it: the
locations of ``MaxNLocator`` (the ``AutoLocator`` of a linear axis is one with
``nbins="auto"``, steps 1, 2, 2.5, 5, 10) and the labels and offset text of
``ScalarFormatter`` (no math text, a Unicode minus, scientific notation outside
10^-5 .. 10^6, an offset when it saves 4 digits or more).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

__all__ = ["Ticks", "auto_bins", "linear_ticks", "tick_locations", "view_limits"]

#: matplotlib's ``axes.formatter.limits``: scientific notation at 10^k, k ≤ -5 or k ≥ 6.
_POWER_LIMITS = (-5, 6)
#: matplotlib's ``axes.formatter.offset_threshold`` [digits].
_OFFSET_THRESHOLD = 4
_MINUS = "\u2212"


def auto_bins(length_pt: float, label_pt: float, vertical: bool) -> int:
    """``MaxNLocator(nbins="auto")``'s number of intervals on an axis ``length_pt`` [pt]
    long with tick labels of ``label_pt`` [pt]: one per 2 label heights (vertical) or 3
    (horizontal), between 1 and 9."""
    size = label_pt * (2.0 if vertical else 3.0)
    return int(np.clip(int(math.floor(length_pt / size)), 1, 9))


def _staircase(steps: Sequence[float]) -> np.ndarray:
    s = np.asarray(steps, dtype=float)
    return np.concatenate([0.1 * s[:-1], s, [10 * s[1]]])


def _nonsingular(vmin: float, vmax: float, expander: float = 1e-13,
                 tiny: float = 1e-14) -> tuple[float, float]:
    """matplotlib's ``transforms.nonsingular`` (``increasing=True``): ``vmin`` < ``vmax``,
    a range too small for its magnitude (or near 0, or not finite) widened."""
    if not (math.isfinite(vmin) and math.isfinite(vmax)):
        return -expander, expander
    if vmax < vmin:
        vmin, vmax = vmax, vmin
    vmin, vmax = float(vmin), float(vmax)
    maxabs = max(abs(vmin), abs(vmax))
    if maxabs < (1e6 / tiny) * float(np.finfo(float).tiny):
        vmin, vmax = -expander, expander
    elif vmax - vmin <= maxabs * tiny:
        if vmax == 0 and vmin == 0:
            vmin, vmax = -expander, expander
        else:
            vmin -= expander * abs(vmin)
            vmax += expander * abs(vmax)
    return vmin, vmax


def view_limits(vmin: float, vmax: float) -> tuple[float, float]:
    """The limits a matplotlib axis views when set to ``vmin .. vmax`` (``set_xlim`` /
    ``set_ylim`` pass them through its locator's ``nonsingular``): in increasing order,
    widened by 5 % of their magnitude when they (nearly) coincide, ``-0.05 .. 0.05``
    around 0 (below about 1e-287) or when not finite."""
    return _nonsingular(vmin, vmax, expander=0.05, tiny=1e-15)


def _scale_range(vmin: float, vmax: float, n: int, threshold: float = 100) -> tuple[float,
                                                                                   float]:
    dv = abs(vmax - vmin)
    meanv = (vmax + vmin) / 2
    offset = 0.0 if abs(meanv) / dv < threshold else math.copysign(
        10 ** (math.log10(abs(meanv)) // 1), meanv)
    return 10 ** (math.log10(dv / n) // 1), offset


class _Edge:
    def __init__(self, step: float, offset: float) -> None:
        self.step, self.offset = step, abs(offset)

    def _close(self, ms: float, edge: float) -> bool:
        if self.offset > 0:
            tol = min(0.4999, max(1e-10, 10 ** (np.log10(self.offset / self.step) - 12)))
        else:
            tol = 1e-10
        return abs(ms - edge) < tol

    def le(self, x: float) -> float:
        d, m = divmod(x, self.step)
        return d + 1 if self._close(m / self.step, 1) else d

    def ge(self, x: float) -> float:
        d, m = divmod(x, self.step)
        return d if self._close(m / self.step, 0) else d + 1


def tick_locations(vmin: float, vmax: float, nbins: int,
                   steps: Sequence[float] = (1, 2, 2.5, 5, 10), min_n_ticks: int = 2
                   ) -> np.ndarray:
    """``MaxNLocator(nbins, steps).tick_values(vmin, vmax)``: the ticks, including one
    beyond either end of the view when the step puts it there."""
    vmin, vmax = _nonsingular(vmin, vmax)
    scale, offset = _scale_range(vmin, vmax, nbins)
    _vmin, _vmax = vmin - offset, vmax - offset
    all_steps = _staircase(steps) * scale
    raw_step = (_vmax - _vmin) / nbins
    large = np.flatnonzero(all_steps >= raw_step)
    istep = int(large[0]) if large.size else all_steps.size - 1
    ticks = np.empty(0)
    for step in all_steps[:istep + 1][::-1]:
        best_vmin = (_vmin // step) * step
        edge = _Edge(float(step), offset)
        low, high = edge.le(_vmin - best_vmin), edge.ge(_vmax - best_vmin)
        ticks = np.arange(low, high + 1) * step + best_vmin
        if ((ticks <= _vmax) & (ticks >= _vmin)).sum() >= min_n_ticks:
            break
    return ticks + offset


def _fix_minus(s: str) -> str:
    return s.replace("-", _MINUS)


def _format_data(value: float) -> str:
    e = math.floor(math.log10(abs(value)))
    s = round(value / 10 ** e, 10)
    significand = _fix_minus(f"{int(s):d}" if s % 1 == 0 else f"{s:1.10g}")
    if e == 0:
        return significand
    return f"{significand}e{_fix_minus(str(int(e)))}"


@dataclass(frozen=True)
class Ticks:
    """The ticks of an axis inside its view: values, labels and the offset text ("" or,
    e.g., ``1e−5`` / ``+1e3``, written at the end of the axis)."""

    values: list[float]
    labels: list[str]
    offset: str


def format_ticks(locs: np.ndarray, view: tuple[float, float]) -> tuple[list[str], str]:
    """``ScalarFormatter().format_ticks(locs)`` on an axis viewing ``view``: the labels of
    all ``locs`` and the offset text."""
    if locs.size == 0:
        return [], ""
    vmin, vmax = sorted(view)
    vis = locs[(vmin <= locs) & (locs <= vmax)]
    offset = 0.0
    if vis.size:  # _compute_offset
        lmin, lmax = float(vis.min()), float(vis.max())
        if not (lmin == lmax or lmin <= 0 <= lmax):
            abs_min, abs_max = sorted([abs(lmin), abs(lmax)])
            sign = math.copysign(1, lmin)
            oom_max = np.ceil(math.log10(abs_max))
            oom = 1 + next(o for o in itertools.count(oom_max, -1)
                           if abs_min // 10 ** o != abs_max // 10 ** o)
            if (abs_max - abs_min) / 10 ** oom <= 1e-2:
                oom = 1 + next(o for o in itertools.count(oom_max, -1)
                               if abs_max // 10 ** o - abs_min // 10 ** o > 1)
            n = _OFFSET_THRESHOLD - 1
            offset = (sign * (abs_max // 10 ** oom) * 10 ** oom
                      if abs_max // 10 ** oom >= 10 ** n else 0.0)
    order = 0  # _set_order_of_magnitude
    if vis.size:
        if offset:
            oom = math.floor(math.log10(vmax - vmin))
        else:
            val = float(np.abs(vis).max())
            oom = 0 if val == 0 else math.floor(math.log10(val))
        if oom <= _POWER_LIMITS[0] or oom >= _POWER_LIMITS[1]:
            order = oom
    # _set_format
    use = np.asarray([*locs, vmin, vmax] if locs.size < 2 else locs, dtype=float)
    scaled = (use - offset) / 10.0 ** order
    loc_range = float(np.ptp(scaled)) or float(np.max(np.abs(scaled))) or 1.0
    if locs.size < 2:
        scaled = scaled[:-2]
    range_oom = int(math.floor(math.log10(loc_range)))
    sigfigs = max(0, 3 - range_oom)
    thresh = 1e-3 * 10 ** range_oom
    while sigfigs >= 0:
        if np.abs(scaled - np.round(scaled, decimals=sigfigs)).max() < thresh:
            sigfigs -= 1
        else:
            break
    digits = sigfigs + 1
    labels = []
    for x in locs:
        xp = (float(x) - offset) / 10.0 ** order
        labels.append(_fix_minus(f"{0.0 if abs(xp) < 1e-8 else xp:1.{digits}f}"))
    text = ""
    if order or offset:
        off = _format_data(offset) if offset else ""
        if offset > 0:
            off = "+" + off
        text = _fix_minus((f"1e{order:d}" if order else "") + off)
    return labels, text


def linear_ticks(vmin: float, vmax: float, nbins: int,
                 steps: Sequence[float] = (1, 2, 2.5, 5, 10)) -> Ticks:
    """The ticks a linear matplotlib axis set to ``vmin .. vmax`` (viewing
    :func:`view_limits` of them) draws with ``MaxNLocator(nbins, steps)`` and
    ``ScalarFormatter``: those inside the view, to 1e-10 of its span (matplotlib's
    ``Axis._update_ticks``)."""
    lo, hi = view_limits(vmin, vmax)
    locs = tick_locations(lo, hi, nbins, steps)
    labels, offset = format_ticks(locs, (lo, hi))
    tol = 1e-10 * (hi - lo)
    keep = [(float(v), s) for v, s in zip(locs, labels, strict=True)
            if lo - tol <= v <= hi + tol]
    return Ticks([v for v, _ in keep], [s for _, s in keep], offset)
