"""What a time-series axes of the figure set shows, computed without matplotlib: the curves
(runs and references), the marks (disturbance windows, the 2 % band, the torque limits drawn
or noted, the torque peaks), the time and value limits, and the inset of the whole run with
the corner it takes. Both renderers draw from it: matplotlib's (:mod:`.panels`, the figures
:func:`~arm3dof.viz.plots.plot_positions` & co. return) and arm3dof's own (:mod:`.raster`,
the files :func:`~arm3dof.viz.plots.write_figure_set` writes), so they agree on the content.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from arm3dof.simulate.result import SimResult

from ..raster.ticks import view_limits
from .runs import _cut
from .style import _colors, _styles
from .window import DisturbanceWindows, Zoom, _Band, _Window, _windows, resolve_zoom, step_bands

__all__ = ["Curve", "InsetContent", "PanelContent", "panel_content"]

#: Inset size as fractions of its axes (width, height) and its margin.
INSET_W, INSET_H, INSET_M = 0.42, 0.38, 0.03
#: A torque limit further out than this multiple of the largest torque shown is not drawn
#: inside the axes (it would squash the torques); its value goes into the axes title.
LIMIT_REACH = 1.5
#: Maximum number of subplot columns in a per-joint grid.
MAX_COLS = 3
#: The smallest width and height of an axes [px]: a figure whose texts leave its axes no
#: room (many joints, long names, a legend of many runs) still draws, its axes this small.
MIN_AXES = 1.0


#: The per-joint figures of a set, by file name: the quantity, its reference (or None), the
#: y label and the title.
PER_JOINT: dict[str, tuple[str, str | None, str, str]] = {
    "positions": ("q", "q_ref", "position [rad]", "Joint positions"),
    "torques": ("u", None, "torque [N·m]", "Control torques"),
    "velocities": ("v", "v_ref", "velocity [rad/s]", "Joint velocities"),
    "errors": ("e", None, "error [rad]", "Tracking errors"),
    "sliding": ("s", None, "sliding variable [rad/s]", "Sliding variables"),
}
#: The overview's rows: the quantity, its reference (or None), the y label.
OVERVIEW_ROWS: tuple[tuple[str, str | None, str], ...] = (
    ("q", "q_ref", "position [rad]"), ("u", None, "torque [N·m]"), ("e", None, "error [rad]"))


def per_joint_size(n: int) -> tuple[float, float]:
    """Width and height [in] of a per-joint figure of ``n`` axes."""
    nrows, ncols = grid_shape(n)
    return min(4.2 * ncols, 14.0), 2.8 * nrows + 0.9


def overview_size(n: int) -> tuple[float, float, bool]:
    """Width and height [in] of the overview of ``n`` joints, and whether its columns are
    narrow (under 3 in: fewer time ticks, no span in the insets)."""
    width = min(3.6 * n, 17.0)
    return width, 7.6, width / n < 3.0


def legend_columns(width: float) -> int:
    """The most legend entries in a row of a figure ``width`` [in] wide."""
    return max(2, int(width / 1.7))


def grid_shape(n: int) -> tuple[int, int]:
    """Rows and columns of a per-joint grid of ``n`` axes (at most :data:`MAX_COLS` wide)."""
    ncols = min(n, MAX_COLS)
    return math.ceil(n / ncols), ncols


#: The figure legend's groups, in its order: the runs, the references, the marks.
RUN, REFERENCE, MARK = 0, 1, 2


def fit_columns(width: float, margin: float, left: Sequence[float],
                overhang: Sequence[float], title_w: Sequence[float]
                ) -> tuple[list[float], float]:
    """The columns of a grid of axes across a figure ``width`` px wide: ``(xs, aw)``, the
    left edge of each column's axes and their common width [px].

    ``left[k]``: what sits left of column k's axes (tick labels, y label) [px];
    ``overhang[k]``: how far its last time label reaches past the right edge [px];
    ``title_w[k]``: its widest axes title [px] — a title wider than its axes reaches out by
    half the difference on either side, which depends on the width it leaves, so the width
    is found from above by a few fixed-point steps. Shared by both renderers' layouts.
    """
    ncols = len(left)

    def columns(aw: float) -> tuple[list[float], float, float]:
        spill = [max(0.0, 0.5 * (title_w[k] - aw)) for k in range(ncols)]
        lead = max(left[0], spill[0])
        between = [max(overhang[k - 1], spill[k - 1]) + margin + max(left[k], spill[k])
                   for k in range(1, ncols)]
        right = max(overhang[-1], spill[-1]) + margin
        return between, lead, max(MIN_AXES, (width - margin - lead - sum(between) - right)
                                  / ncols)

    aw = width / ncols
    for _ in range(8):
        between, lead, new_aw = columns(aw)
        converged = new_aw >= aw - 0.05
        aw = new_aw
        if converged:
            break
    return [margin + lead + k * aw + sum(between[:k]) for k in range(ncols)], aw


def legend_order(items: Sequence[tuple[str, int]]) -> list[int]:
    """Which of the labelled items ``(label, group)`` (in the order the axes draw them)
    the figure legend shows, in its order: the first item of each label, none whose label
    is empty or starts with ``_`` (matplotlib's hidden artists), the :data:`RUN` group
    first, then :data:`REFERENCE`, then :data:`MARK` (each in the order drawn)."""
    first: dict[str, int] = {}
    for i, (label, _group) in enumerate(items):
        if label and not label.startswith("_"):
            first.setdefault(label, i)
    return sorted(first.values(), key=lambda i: items[i][1])


def figure_title(runs: Mapping[str, SimResult], what: str) -> str:
    """``what``, with the scenario's name when all runs share one."""
    scenarios = {res.scenario for res in runs.values() if res.scenario}
    return f"{what} — {scenarios.pop()}" if len(scenarios) == 1 else what


def unique_refs(runs: Mapping[str, SimResult], attr: str) -> list[tuple[str, SimResult]]:
    """The runs whose reference ``attr`` differs from the ones before (each drawn once)."""
    refs: list[tuple[str, SimResult]] = []
    for label, res in runs.items():
        r = getattr(res, attr)
        same = any(
            getattr(o, attr).shape == r.shape and o.t.shape == res.t.shape
            and np.allclose(getattr(o, attr), r, equal_nan=True) and np.allclose(o.t, res.t)
            for _, o in refs
        )
        if not same:
            refs.append((label, res))
    return refs


@dataclass(frozen=True)
class Curve:
    """One line of an axes: time [s] ``x`` (N,), values ``y`` (N,) (non-finite as NaN)."""

    x: np.ndarray
    y: np.ndarray
    color: str
    style: tuple[Any, float]  # matplotlib line style ("-", "--", ":" or (0, dashes)), width
    label: str
    diverged: bool = False
    ref: bool = False


def run_curve(t: np.ndarray, y: np.ndarray, n: int, color: str, label: str, diverged: bool,
              style: tuple[Any, float]) -> Curve:
    """A run's curve: its first ``n`` samples, non-finite values as NaN."""
    y = np.asarray(y[:n], dtype=float)
    return Curve(t[:n], np.where(np.isfinite(y), y, np.nan), color, style, label, diverged)


def visible_y(curves: Sequence[tuple[np.ndarray, np.ndarray, bool]], t0: float, t1: float,
              *, diverged: bool | None) -> np.ndarray:
    """The finite values of the curves ``(x, y, diverged)`` between ``t0`` and ``t1`` [s]
    (only the diverged runs', only the others', or all for ``diverged=None``)."""
    out = []
    for x, y, div in curves:
        if diverged is not None and div != diverged:
            continue
        x = np.asarray(x, dtype=float)
        y = np.asarray(y, dtype=float)
        out.append(y[(x >= t0) & (x <= t1) & np.isfinite(y)])
    return np.concatenate(out) if out else np.empty(0)


#: The largest limit [the values' unit]: the span between two limits stays finite.
_LIMIT_MAX = float(np.finfo(float).max) / 4


def limits_of(ok: np.ndarray, div: np.ndarray, levels: Sequence[float] = ()
              ) -> tuple[float, float] | None:
    """Padded y-limits for the values ``ok`` (runs that did not diverge, references) and
    ``div`` (diverged runs, shown up to one extra span) and the ``levels``; None if empty.
    Limits an axis can view (:func:`~arm3dof.viz.raster.ticks.view_limits`: a span too
    small for its magnitude, or about 0, widened as matplotlib widens it) and finite."""
    base = ok if ok.size else div
    if base.size == 0:
        return None
    lo, hi = float(base.min()), float(base.max())
    if ok.size and div.size:
        span = hi - lo if hi > lo else max(abs(hi), 1.0)
        lo = max(min(lo, float(div.min())), lo - span)
        hi = min(max(hi, float(div.max())), hi + span)
    for v in levels:
        lo, hi = min(lo, float(v)), max(hi, float(v))
    lo, hi = max(lo, -_LIMIT_MAX), min(hi, _LIMIT_MAX)
    if hi - lo <= 1e-12 * max(1.0, abs(lo), abs(hi)):  # a flat line: some room around it
        d = 0.05 * abs(hi) if hi != 0 else 0.05
        lo, hi = lo - d, hi + d
    pad = 0.06 * (hi - lo)
    return view_limits(max(lo - pad, -_LIMIT_MAX), min(hi + pad, _LIMIT_MAX))


def fit_limits(curves: Sequence[tuple[np.ndarray, np.ndarray, bool]], t0: float, t1: float,
               levels: Sequence[float] = ()) -> tuple[float, float] | None:
    """Y-limits for what an axes shows between ``t0`` and ``t1`` [s] (see
    :func:`.marks.fit_y`); None without values."""
    return limits_of(visible_y(curves, t0, t1, diverged=False),
                     visible_y(curves, t0, t1, diverged=True), levels)


#: The y-limits of an axes that shows no value (matplotlib's autoscale of no data).
EMPTY_LIMITS = (-0.055, 0.055)


def y_limits(curves: Sequence[tuple[np.ndarray, np.ndarray, bool]],
             shown: tuple[float, float], run: tuple[float, float],
             levels: Sequence[float] = ()) -> tuple[float, float]:
    """The y-limits of an axes showing ``shown`` [s] of a run over ``run`` [s]: fitted to
    the values shown (:func:`fit_limits`); to the whole run's when the span shows none (a
    zoom outside the run); :data:`EMPTY_LIMITS` when the run has no finite value."""
    return (fit_limits(curves, *shown, levels) or fit_limits(curves, *run, levels)
            or EMPTY_LIMITS)


def time_limits(t0: float, t1: float) -> tuple[float, float]:
    """X-limits ``t0 .. t1`` [s] with a little room on the left, so values at ``t0`` (the
    torque peaks of a step) do not sit on the axis; a run of one sample (``t0 == t1``)
    gets the limits matplotlib gives it (:func:`~arm3dof.viz.raster.ticks.view_limits`)."""
    return view_limits(t0 - 0.015 * (t1 - t0), t1)


def limit_too_far(curves: Sequence[tuple[np.ndarray, np.ndarray, bool]], limit: float,
                  t0: float, t1: float) -> bool:
    """Whether the torque limit [N·m] is too far beyond the curves to be drawn."""
    y = visible_y(curves, t0, t1, diverged=False)
    top = float(np.max(np.abs(y))) if y.size else 0.0
    return top > 0 and limit > LIMIT_REACH * top


def peak_of(x: np.ndarray, y: np.ndarray) -> tuple[float, float] | None:
    """The sample ``(x, y)`` of the largest finite ``|y|``, or None."""
    y = np.asarray(y, dtype=float)
    ok = np.isfinite(y)
    if not ok.any():
        return None
    k = int(np.nanargmax(np.where(ok, np.abs(y), np.nan)))
    return float(np.asarray(x, dtype=float)[k]), float(y[k])


def inset_corners() -> list[tuple[float, float]]:
    """Lower-left corners of the candidate inset boxes (axes fractions), preferred first."""
    x_right, x_left = 1 - INSET_W - INSET_M, INSET_M + 0.02
    y_top, y_bottom = 1 - INSET_H - INSET_M, INSET_M
    return [(x_right, y_top), (x_right, y_bottom), (x_left, y_top), (x_left, y_bottom)]


def place_inset(curves: Sequence[tuple[np.ndarray, np.ndarray, bool]],
                xlim: tuple[float, float], ylim: tuple[float, float]
                ) -> tuple[tuple[float, float], tuple[float, float] | None]:
    """The inset's corner (axes fractions) that covers no data of ``curves`` inside the
    limits, and the y-limits widened to make room (None: unchanged) when no corner is
    free, on the side that needs the least room."""
    (x0, x1), (y0, y1) = xlim, ylim
    xs, ys = [], []
    for x, y, _ in curves:
        x = np.asarray(x, dtype=float)
        y = np.asarray(y, dtype=float)
        sel = np.isfinite(y) & (x >= x0) & (x <= x1)
        xs.append((x[sel] - x0) / (x1 - x0))
        ys.append((y[sel] - y0) / (y1 - y0))
    fx = np.concatenate(xs) if xs else np.empty(0)
    fy = np.concatenate(ys) if ys else np.empty(0)
    pad = 0.03
    best: tuple[float, int, tuple[float, float], tuple[float, float]] | None = None
    for rank, (cx, cy) in enumerate(inset_corners()):
        in_x = (fx >= cx - pad) & (fx <= cx + INSET_W + pad)
        col = fy[in_x & (fy <= 1.0) & (fy >= 0.0)]
        if cy > 0.5:  # the data under the box must stay below its bottom edge
            need = float(col.max()) if col.size else 0.0
            room = cy - pad
            grow = max(1.0, need / room) if room > 0 else np.inf
            lims = (y0, y0 + (y1 - y0) * grow)
        else:  # ... above its top edge
            need = 1.0 - float(col.min()) if col.size else 0.0
            room = 1.0 - (cy + INSET_H + pad)
            grow = max(1.0, need / room) if room > 0 else np.inf
            lims = (y1 - (y1 - y0) * grow, y1)
        if best is None or grow < best[0] - 1e-9:
            best = (grow, rank, (cx, cy), lims)
    assert best is not None
    return best[2], (best[3] if best[0] > 1.0 else None)


def inset_limits(curves: Sequence[tuple[np.ndarray, np.ndarray, bool]], t0: float,
                 t1: float) -> tuple[float, float]:
    """The inset's y-limits: every curve over the whole run ``t0 .. t1`` [s]."""
    return limits_of(visible_y(curves, t0, t1, diverged=None), np.empty(0)) or (-1.0, 1.0)


def inset_time_limits(t0: float, t1: float) -> tuple[float, float]:
    """The inset's x-limits: the whole run ``t0 .. t1`` [s] (widened if one sample)."""
    return view_limits(t0, t1)


def zoom_note(zoom: tuple[float, float] | None, t0: float, t1: float, title: str,
              width: float) -> str:
    """A figure's title, saying what is zoomed (on a second line if ``width`` < 8 in)."""
    if zoom is None:
        return title
    z0, z1 = zoom
    span = f"first {z1 - z0:g} s" if np.isclose(z0, t0) else f"{z0:g}–{z1:g} s"
    note = f"{span} of {t1 - t0:g} s; insets: the whole run"
    return title + (f"\n{note}" if width < 8.0 else f" ({note})")


def limit_note(name: str, off_scale: Sequence[float]) -> str:
    """An axes title with the torque limits not drawn, e.g. ``elbow · |u| ≤ 150 N·m``."""
    if not off_scale:
        return name
    return f"{name} · |u| ≤ " + " / ".join(f"{v:g}" for v in off_scale) + " N·m"


# ----------------------------------------------------------------------------- views


@dataclass(frozen=True)
class _View:
    """What every axes of a figure shows: the time span, the zoom, the disturbance windows."""

    t0: float  # the run's first and last sample time [s]
    t1: float
    zoom: tuple[float, float] | None
    windows: list[_Window]
    run_index: int

    @staticmethod
    def of(runs: Mapping[str, SimResult], run_index: int, zoom: Zoom,
           disturbance_window: DisturbanceWindows) -> _View:
        windows = _windows(disturbance_window)
        t0 = min(float(r.t[0]) for r in runs.values())
        t1 = max(float(r.t[-1]) for r in runs.values())
        z = resolve_zoom(zoom, runs, run_index, windows)
        return _View(t0, t1, z, windows, run_index)

    @property
    def shown(self) -> tuple[float, float]:
        """The time span [s] the axes show."""
        return self.zoom if self.zoom is not None else (self.t0, self.t1)

    def title_text(self, title: str, width: float) -> str:
        """The figure's title for a figure ``width`` [in] wide (:func:`zoom_note`)."""
        return zoom_note(self.zoom, self.t0, self.t1, title, width)


def _bands(runs: Mapping[str, SimResult], attr: str, run_index: int) -> dict[int, _Band]:
    if attr == "q":
        return step_bands(runs, run_index, error=False)
    if attr == "e":
        return step_bands(runs, run_index, error=True)
    return {}


def torque_limits(runs: Mapping[str, SimResult], j: int) -> list[float]:
    """The distinct torque limits [N·m] of joint ``j`` among the runs."""
    out: list[float] = []
    for res in runs.values():
        if res.torque_limit is None:
            continue
        lim = np.broadcast_to(np.asarray(res.torque_limit, dtype=float), (res.u.shape[-1],))
        v = float(lim[j])
        if np.isfinite(v) and v > 0 and not any(np.isclose(v, o) for o in out):
            out.append(v)
    return out


@dataclass(frozen=True)
class _Series:
    """One quantity of the runs: ``attr`` of the results, its reference, its runs' look."""

    runs: Mapping[str, SimResult]  # the runs drawn (those that have ``attr``)
    attr: str
    ref_attr: str | None
    refs: Sequence[tuple[str, SimResult]]
    colors: Mapping[str, str]
    styles: Mapping[str, tuple[Any, float]]
    bands: Mapping[int, _Band]

    @staticmethod
    def of(runs: Mapping[str, SimResult], attr: str, ref_attr: str | None,
           run_index: int) -> _Series:
        """``attr`` of the runs that have it; colours and styles from all ``runs``."""
        drawn = {lab: res for lab, res in runs.items() if getattr(res, attr) is not None}
        refs = unique_refs(runs, ref_attr) if ref_attr else []
        return _Series(drawn, attr, ref_attr, refs, _colors(runs), _styles(runs),
                       _bands(runs, attr, run_index))

    def curves(self, view: _View, j: int) -> tuple[list[Curve], list[Curve]]:
        """The references and the runs of joint ``j``, in the order they are drawn."""
        refs = []
        if self.ref_attr:
            for i, (rlabel, rres) in enumerate(self.refs):
                lab = "reference" if len(self.refs) == 1 else f"reference ({rlabel})"
                refs.append(Curve(rres.t, getattr(rres, self.ref_attr)[:, j], "black",
                                  ("--" if i == 0 else ":", 1.2), lab, ref=True))
        runs = []
        for label, res in self.runs.items():
            n, note = _cut(res, view.run_index)
            runs.append(run_curve(res.t, getattr(res, self.attr)[view.run_index, :, j], n,
                                  self.colors[label], label + note,
                                  bool(res.diverged[view.run_index]), self.styles[label]))
        return refs, runs


# ----------------------------------------------------------------------------- a panel


@dataclass
class InsetContent:
    """The inset of a zoomed axes: its box (x, y, w, h in axes fractions), the whole run's
    limits, the shaded spans (the zoom first, then the disturbance windows) [s]."""

    bounds: tuple[float, float, float, float]
    xlim: tuple[float, float]
    ylim: tuple[float, float]
    spans: list[tuple[float, float]]


@dataclass
class PanelContent:
    """Everything one time-series axes shows (see the module)."""

    refs: list[Curve]
    runs: list[Curve]
    windows: list[_Window]  # the disturbance windows acting on the joint
    band: _Band | None
    limits: list[float]  # torque limits drawn (±) [N·m]
    off_scale: list[float]  # torque limits too far out, noted in the title [N·m]
    peaks: list[tuple[float, float, str]]  # x [s], y, colour
    xlim: tuple[float, float]
    ylim: tuple[float, float]
    span: tuple[float, float]  # the whole run [s] (the torque limits' lines span it)
    inset: InsetContent | None = None

    @property
    def curves(self) -> list[Curve]:
        """The references, then the runs (the order of ``ax.lines``)."""
        return [*self.refs, *self.runs]


def _triples(curves: Sequence[Curve]) -> list[tuple[np.ndarray, np.ndarray, bool]]:
    return [(c.x, c.y, c.diverged) for c in curves]


def panel_content(view: _View, series: _Series, j: int) -> PanelContent:
    """What the axes of joint ``j`` of ``series`` shows (see the module)."""
    refs, runs = series.curves(view, j)
    curves = _triples([*refs, *runs])
    s0, s1 = view.shown
    peaks: list[tuple[float, float, str]] = []
    limits: list[float] = []
    off_scale: list[float] = []
    levels: list[float] = []
    if series.attr == "u":
        for c in runs:
            p = peak_of(c.x, c.y)
            if p is not None:
                peaks.append((p[0], p[1], c.color))
        for lim in torque_limits(series.runs, j):
            if limit_too_far(curves, lim, view.t0, view.t1):
                off_scale.append(lim)
            else:
                limits.append(lim)
                levels += [-lim, lim]
    band = series.bands.get(j)
    if band is not None:
        levels += [band.centre - band.half, band.centre + band.half]
    xlim = time_limits(s0, s1)
    ylim = y_limits(curves, (s0, s1), (view.t0, view.t1), levels)
    out = PanelContent(refs, runs, [w for w in view.windows if w.applies(j)], band, limits,
                       off_scale, peaks, xlim, ylim, (view.t0, view.t1), None)
    if view.zoom is not None:
        corner, wider = place_inset(curves, xlim, ylim)
        if wider is not None:
            out.ylim = wider
        spans = [view.zoom, *[(w.t0, w.t1) for w in out.windows]]
        out.inset = InsetContent((*corner, INSET_W, INSET_H),
                                 inset_time_limits(view.t0, view.t1),
                                 inset_limits(curves, view.t0, view.t1), spans)
    return out
