"""Marks on the time axes: the disturbance windows, the 2 % band of a step, the torque limits
and the torque peaks; the y-limits fitted to what the (zoomed) axes show; and the inset with
the whole run beside a zoomed axes.

Marks are patches and collections, never :class:`~matplotlib.lines.Line2D`: ``ax.lines``
holds the runs and references only.
"""

from __future__ import annotations

import weakref
from collections.abc import Sequence
from typing import Any, cast

import numpy as np
from matplotlib.artist import Artist
from matplotlib.axes import Axes
from matplotlib.lines import Line2D
from matplotlib.markers import TICKDOWN, MarkerStyle
from matplotlib.patches import Rectangle
from matplotlib.text import Text
from matplotlib.transforms import Bbox, BboxTransform, BboxTransformTo, TransformedBbox

from .drawing import _DIVERGED_GID
from .window import _Band, _Window

__all__ = ["Inset", "inset_of"]

_DISTURBANCE_STYLE: dict[str, Any] = {"color": "#f4a261", "alpha": 0.25, "linewidth": 0,
                                      "zorder": 0.5}
_BAND_STYLE: dict[str, Any] = {"color": "#2a9d8f", "alpha": 0.2, "linewidth": 0, "zorder": 0.6}
_LIMIT_STYLE: dict[str, Any] = {"colors": "#9b2226", "linestyles": (0, (1.2, 1.6)),
                                "linewidths": 1.3, "zorder": 2.5}
_INSET_EDGE = "#6c757d"
_ZOOM_SHADE: dict[str, Any] = {"color": "#adb5bd", "alpha": 0.35, "linewidth": 0, "zorder": 0.4}
#: Inset size as fractions of its axes (width, height) and its margin.
_INSET_W, _INSET_H, _INSET_M = 0.42, 0.38, 0.03
#: A torque limit further out than this multiple of the largest torque shown is not drawn
#: inside the axes (it would squash the torques); its value goes into the axes title.
_LIMIT_REACH = 1.5

#: Legend labels of the marks.
DISTURBANCE_LABEL = "disturbance"
BAND_LABEL = "2 % band"
LIMIT_LABEL = "torque limit"
PEAK_LABEL = "peak |u|"


def _label(ax: Axes, label: str) -> str:
    """``label`` for the first mark of its kind on ``ax``, hidden from the legend after."""
    seen = {h.get_label() for h in (*ax.patches, *ax.collections)}
    return label if label not in seen else f"_{label}"


def mark_disturbance(ax: Axes, windows: Sequence[_Window], j: int) -> None:
    """Shade the disturbance windows acting on joint ``j``."""
    for w in windows:
        if w.applies(j):
            ax.axvspan(w.t0, w.t1, label=_label(ax, DISTURBANCE_LABEL), **_DISTURBANCE_STYLE)


def mark_band(ax: Axes, band: _Band | None) -> None:
    """Shade the 2 % settling band of a step."""
    if band is None:
        return
    lo, hi = band.centre - band.half, band.centre + band.half
    ax.fill_between([band.t0, band.t1], [lo, lo], [hi, hi], label=_label(ax, BAND_LABEL),
                    **_BAND_STYLE)


def mark_limit(ax: Axes, limit: float | None, t0: float, t1: float) -> float | None:
    """Draw the torque limit ``±limit`` [N·m] when it is near the torques drawn.

    Returns:
        ``limit`` when it was left out (too far out), for the caller to note it; else None.
    """
    if limit is None or not np.isfinite(limit) or limit <= 0:
        return None
    y = _visible_y(ax.lines, t0, t1, diverged=False)
    top = float(np.max(np.abs(y))) if y.size else 0.0
    if top > 0 and limit > _LIMIT_REACH * top:
        return float(limit)
    ax.hlines([-limit, limit], t0, t1, label=_label(ax, LIMIT_LABEL), **_LIMIT_STYLE)
    return None


def mark_peaks(ax: Axes, lines: Sequence[Line2D]) -> None:
    """A triangle on the largest ``|y|`` of each line, in its colour."""
    for ln in lines:
        x = np.asarray(ln.get_xdata(), dtype=float)
        y = np.asarray(ln.get_ydata(), dtype=float)
        ok = np.isfinite(y)
        if not ok.any():
            continue
        k = int(np.nanargmax(np.where(ok, np.abs(y), np.nan)))
        ax.scatter([x[k]], [y[k]], marker="v" if y[k] >= 0 else "^", s=30,
                   color=ln.get_color(), edgecolors="black", linewidths=0.6, zorder=4,
                   label=_label(ax, PEAK_LABEL), clip_on=False)


def _visible_y(lines: Sequence[Line2D], t0: float, t1: float, *, diverged: bool | None
               ) -> np.ndarray:
    """The finite y values of ``lines`` between ``t0`` and ``t1`` (only the diverged runs'
    lines, only the others', or all for ``diverged=None``)."""
    out = []
    for ln in lines:
        if diverged is not None and (ln.get_gid() == _DIVERGED_GID) != diverged:
            continue
        x = np.asarray(ln.get_xdata(), dtype=float)
        y = np.asarray(ln.get_ydata(), dtype=float)
        sel = (x >= t0) & (x <= t1) & np.isfinite(y)
        out.append(y[sel])
    return np.concatenate(out) if out else np.empty(0)


def _limits_of(ok: np.ndarray, div: np.ndarray, levels: Sequence[float] = ()
               ) -> tuple[float, float] | None:
    """Padded y-limits for the values ``ok`` (runs that did not diverge, references) and
    ``div`` (diverged runs, shown up to one extra span) and the ``levels``; None if empty."""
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
    if hi - lo <= 1e-12 * max(1.0, abs(lo), abs(hi)):  # a flat line: some room around it
        d = 0.05 * abs(hi) if hi != 0 else 0.05
        lo, hi = lo - d, hi + d
    pad = 0.06 * (hi - lo)
    return lo - pad, hi + pad


def fit_y(ax: Axes, t0: float, t1: float, levels: Sequence[float] = ()) -> None:
    """Y-limits for what the axes show between ``t0`` and ``t1`` [s]: the runs that did not
    diverge and the references, widened to show a diverged run up to one extra span on
    either side (beyond that its line runs off the axes), and the ``levels`` (e.g. the
    torque limits, the band edges)."""
    lims = _limits_of(_visible_y(ax.lines, t0, t1, diverged=False),
                      _visible_y(ax.lines, t0, t1, diverged=True), levels)
    if lims is not None:
        ax.set_ylim(*lims)


def set_time_range(ax: Axes, t0: float, t1: float) -> None:
    """X-limits ``t0 .. t1`` [s] with a little room on the left, so values at ``t0`` (the
    torque peaks of a step) do not sit on the axis."""
    ax.set_xlim(t0 - 0.015 * (t1 - t0), t1)


# ----------------------------------------------------------------------------- inset


def _corners() -> list[tuple[float, float]]:
    """Lower-left corners of the candidate inset boxes (axes fractions), preferred first."""
    x_right, x_left = 1 - _INSET_W - _INSET_M, _INSET_M + 0.02
    y_top, y_bottom = 1 - _INSET_H - _INSET_M, _INSET_M
    return [(x_right, y_top), (x_right, y_bottom), (x_left, y_top), (x_left, y_bottom)]


def _place_inset(ax: Axes) -> tuple[float, float]:
    """The inset's corner that covers no data, the y-limits widened if no corner is free
    (on the side that needs the least room)."""
    (x0, x1), (y0, y1) = ax.get_xlim(), ax.get_ylim()
    xs, ys = [], []
    for ln in ax.lines:
        x = np.asarray(ln.get_xdata(), dtype=float)
        y = np.asarray(ln.get_ydata(), dtype=float)
        sel = np.isfinite(y) & (x >= x0) & (x <= x1)
        xs.append((x[sel] - x0) / (x1 - x0))
        ys.append((y[sel] - y0) / (y1 - y0))
    fx = np.concatenate(xs) if xs else np.empty(0)
    fy = np.concatenate(ys) if ys else np.empty(0)
    pad = 0.03
    best: tuple[float, int, tuple[float, float], tuple[float, float]] | None = None
    for rank, (cx, cy) in enumerate(_corners()):
        in_x = (fx >= cx - pad) & (fx <= cx + _INSET_W + pad)
        col = fy[in_x & (fy <= 1.0) & (fy >= 0.0)]
        top = cy > 0.5
        if top:  # the data under the box must stay below its bottom edge
            need = float(col.max()) if col.size else 0.0
            room = cy - pad
            grow = max(1.0, need / room) if room > 0 else np.inf
            lims = (y0, y0 + (y1 - y0) * grow)
        else:  # ... above its top edge
            need = 1.0 - float(col.min()) if col.size else 0.0
            room = 1.0 - (cy + _INSET_H + pad)
            grow = max(1.0, need / room) if room > 0 else np.inf
            lims = (y1 - (y1 - y0) * grow, y1)
        if best is None or grow < best[0] - 1e-9:
            best = (grow, rank, (cx, cy), lims)
    assert best is not None
    if best[0] > 1.0:
        ax.set_ylim(*best[3])
    return best[2]


class Inset(Artist):
    """The thumbnail of the whole run in a corner of a zoomed axes: one artist of the axes
    (in ``ax.artists``, above its data: ``ax.lines`` keeps the runs and references only)
    drawing its face, the runs' lines, the shaded spans, its frame, its three ticks and its
    label, each placed from the inset's own data limits into its box. No axes of its own:
    an axes, with its two axes' ticks, costs more to make than the thumbnail to draw.

    Attributes:
        bounds: the box (x, y, width, height) in fractions of the axes.
        xlim, ylim: the data limits the box shows ([s], and the lines' unit).
        lines: the runs' and references' lines, thinner.
    """

    zorder = 5.0

    def __init__(self, ax: Axes, bounds: tuple[float, float, float, float],
                 xlim: tuple[float, float], ylim: tuple[float, float]) -> None:
        super().__init__()
        self.bounds, self.xlim, self.ylim = bounds, xlim, ylim
        box = Bbox.from_bounds(*bounds)
        self.box_transform = BboxTransformTo(box) + ax.transAxes  # the box's fractions
        self.data_transform = (BboxTransform(Bbox([[xlim[0], ylim[0]], [xlim[1], ylim[1]]]),
                                             box) + ax.transAxes)
        self.clip = TransformedBbox(box, ax.transAxes)
        self.lines: list[Line2D] = []
        self._parts: list[Artist] = []
        self.set_figure(ax.get_figure(root=False))  # type: ignore[arg-type]

    def add(self, art: Artist, clip: bool = True) -> Artist:
        """Add ``art`` to what the inset draws, in its order (clipped to the box)."""
        art.set_figure(self.get_figure(root=False))  # type: ignore[arg-type]
        if clip:
            art.set_clip_box(self.clip)
        else:
            art.set_clip_on(False)
        self._parts.append(art)
        return art

    def get_window_extent(self, renderer: Any = None) -> Bbox:
        return Bbox(self.clip.get_points())

    def get_children(self) -> list[Artist]:
        return list(self._parts)

    def draw(self, renderer: Any) -> None:
        if not self.get_visible():
            return
        for art in self._parts:
            art.draw(renderer)
        self.stale = False


_INSETS: weakref.WeakKeyDictionary[Axes, Inset] = weakref.WeakKeyDictionary()


def inset_of(ax: Axes) -> Inset | None:
    """The inset of ``ax`` (:func:`add_inset`), or None."""
    ins = _INSETS.get(ax)
    return ins if ins is not None and ins in ax.artists else None


def remove_inset(ax: Axes) -> None:
    """Remove the inset of ``ax`` (a recycled figure's, when the next one is not zoomed)."""
    ins = _INSETS.pop(ax, None)
    if ins is not None and ins in ax.artists:
        ins.remove()


def add_inset(ax: Axes, t0: float, t1: float, zoom: tuple[float, float],
              windows: Sequence[_Window], j: int, label: bool) -> Inset:
    """A thumbnail of the whole run ``t0 .. t1`` [s] in a free corner of the zoomed ``ax``:
    the same lines, the zoomed span shaded, the disturbance windows, ticks at the start, the
    end of the zoom and the end of the run, and (``label``) the run's span as text.

    Returns:
        The inset (one artist of ``ax``, see :class:`Inset`).
    """
    remove_inset(ax)
    cx, cy = _place_inset(ax)
    bounds = (cx, cy, _INSET_W, _INSET_H)
    ys = _visible_y(ax.lines, t0, t1, diverged=None)
    ylim = _limits_of(ys, np.empty(0)) or (-1.0, 1.0)
    ins = Inset(ax, bounds, (t0, t1), ylim)
    data, frac = ins.data_transform, ins.box_transform
    ins.add(Rectangle((0.0, 0.0), 1.0, 1.0, transform=frac, facecolor=(1.0, 1.0, 1.0, 0.92),
                      linewidth=0))
    spans = [zoom, *[(w.t0, w.t1) for w in windows if w.applies(j)]]
    for (a, b), style in zip(spans, [_ZOOM_SHADE] + [_DISTURBANCE_STYLE] * (len(spans) - 1),
                             strict=True):
        kw = {k: v for k, v in style.items() if k != "zorder"}
        ins.add(Rectangle((a, ylim[0]), b - a, ylim[1] - ylim[0], transform=data, **kw))
    for ln in ax.lines:
        ins.lines.append(cast(Line2D, ins.add(Line2D(
            ln.get_xdata(), ln.get_ydata(), color=ln.get_color(),
            linestyle=ln.get_linestyle(), linewidth=0.8 * float(ln.get_linewidth()),
            transform=data))))
    ins.add(Rectangle((0.0, 0.0), 1.0, 1.0, transform=frac, fill=False,
                      edgecolor=_INSET_EDGE, linewidth=0.6), clip=False)
    ins.add(Line2D([t0, zoom[1], t1], [ylim[0]] * 3, linestyle="none",
                   marker=MarkerStyle(TICKDOWN), markersize=2.0, color="black", markeredgewidth=0.8,
                   transform=data), clip=False)
    if label:
        ins.add(Text(0.03, 0.95, f"{t0:g}–{t1:g} s", transform=frac, fontsize=6,
                     ha="left", va="top", color="#495057",
                     bbox={"boxstyle": "square,pad=0.15", "facecolor": "white",
                           "edgecolor": "none", "alpha": 0.8}), clip=False)
    ax.add_artist(ins)
    ins.set_clip_on(False)
    _INSETS[ax] = ins
    return ins
