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

from .content import (
    INSET_H,
    INSET_W,
    inset_limits,
    inset_time_limits,
    limit_too_far,
    peak_of,
    place_inset,
    time_limits,
    visible_y,
    y_limits,
)
from .drawing import _DIVERGED_GID
from .style import (
    BAND,
    BAND_LABEL,
    DISTURBANCE,
    DISTURBANCE_LABEL,
    INSET_EDGE,
    INSET_TEXT,
    LIMIT,
    LIMIT_LABEL,
    PEAK_LABEL,
    ZOOM_SHADE,
)
from .window import _Band, _Window

__all__ = ["Inset", "inset_of"]

_DISTURBANCE_STYLE: dict[str, Any] = {"color": DISTURBANCE[0], "alpha": DISTURBANCE[1],
                                      "linewidth": 0, "zorder": 0.5}
_BAND_STYLE: dict[str, Any] = {"color": BAND[0], "alpha": BAND[1], "linewidth": 0,
                               "zorder": 0.6}
_LIMIT_STYLE: dict[str, Any] = {"colors": LIMIT[0], "linestyles": LIMIT[1],
                                "linewidths": LIMIT[2], "zorder": 2.5}
_ZOOM_SHADE: dict[str, Any] = {"color": ZOOM_SHADE[0], "alpha": ZOOM_SHADE[1],
                               "linewidth": 0, "zorder": 0.4}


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
    if limit_too_far(_triples(ax.lines), float(limit), t0, t1):
        return float(limit)
    ax.hlines([-limit, limit], t0, t1, label=_label(ax, LIMIT_LABEL), **_LIMIT_STYLE)
    return None


def mark_peaks(ax: Axes, lines: Sequence[Line2D]) -> None:
    """A triangle on the largest ``|y|`` of each line, in its colour."""
    for ln in lines:
        p = peak_of(np.asarray(ln.get_xdata(), dtype=float),
                    np.asarray(ln.get_ydata(), dtype=float))
        if p is None:
            continue
        x, y = p
        ax.scatter([x], [y], marker="v" if y >= 0 else "^", s=30,
                   color=ln.get_color(), edgecolors="black", linewidths=0.6, zorder=4,
                   label=_label(ax, PEAK_LABEL), clip_on=False)


def _triples(lines: Sequence[Line2D]) -> list[tuple[np.ndarray, np.ndarray, bool]]:
    """The data of ``lines`` as :mod:`.content` takes it: ``(x, y, diverged)``."""
    return [(np.asarray(ln.get_xdata(), dtype=float), np.asarray(ln.get_ydata(), dtype=float),
             ln.get_gid() == _DIVERGED_GID) for ln in lines]


def _visible_y(lines: Sequence[Line2D], t0: float, t1: float, *, diverged: bool | None
               ) -> np.ndarray:
    """The finite y values of ``lines`` between ``t0`` and ``t1`` (only the diverged runs'
    lines, only the others', or all for ``diverged=None``)."""
    return visible_y(_triples(lines), t0, t1, diverged=diverged)


def fit_y(ax: Axes, t0: float, t1: float, levels: Sequence[float] = (),
          run: tuple[float, float] | None = None) -> None:
    """Y-limits for what the axes show between ``t0`` and ``t1`` [s]: the runs that did not
    diverge and the references, widened to show a diverged run up to one extra span on
    either side (beyond that its line runs off the axes), and the ``levels`` (e.g. the
    torque limits, the band edges); the whole ``run``'s (its first and last time [s])
    when the span shows no value (:func:`.content.y_limits`)."""
    ax.set_ylim(*y_limits(_triples(ax.lines), (t0, t1), run or (t0, t1), levels))


def set_time_range(ax: Axes, t0: float, t1: float) -> None:
    """X-limits ``t0 .. t1`` [s] with a little room on the left, so values at ``t0`` (the
    torque peaks of a step) do not sit on the axis."""
    ax.set_xlim(*time_limits(t0, t1))


# ----------------------------------------------------------------------------- inset


def _place_inset(ax: Axes) -> tuple[float, float]:
    """The inset's corner that covers no data, the y-limits widened if no corner is free
    (on the side that needs the least room; :func:`.content.place_inset`)."""
    corner, wider = place_inset(_triples(ax.lines), ax.get_xlim(), ax.get_ylim())
    if wider is not None:
        ax.set_ylim(*wider)
    return corner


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
    """Remove the inset of ``ax`` (when it is drawn again, or no longer zoomed)."""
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
    bounds = (cx, cy, INSET_W, INSET_H)
    ylim = inset_limits(_triples(ax.lines), t0, t1)
    ins = Inset(ax, bounds, inset_time_limits(t0, t1), ylim)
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
                      edgecolor=INSET_EDGE, linewidth=0.6), clip=False)
    ins.add(Line2D([t0, zoom[1], t1], [ylim[0]] * 3, linestyle="none",
                   marker=MarkerStyle(TICKDOWN), markersize=2.0, color="black", markeredgewidth=0.8,
                   transform=data), clip=False)
    if label:
        ins.add(Text(0.03, 0.95, f"{t0:g}–{t1:g} s", transform=frac, fontsize=6,
                     ha="left", va="top", color=INSET_TEXT,
                     bbox={"boxstyle": "square,pad=0.15", "facecolor": "white",
                           "edgecolor": "none", "alpha": 0.8}), clip=False)
    ax.add_artist(ins)
    ins.set_clip_on(False)
    _INSETS[ax] = ins
    return ins
