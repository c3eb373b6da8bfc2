"""A fixed layout for a grid of axes: each axes placed once, from the sizes of the texts
around it (the figure's title and legend, the axes' titles, axis labels and tick labels).

matplotlib's constrained layout finds the same kind of layout by drawing the figure once more
and asking every artist for its tight bounding box, which costs more than drawing the figure
itself. Here the texts that can take room are known: the figure's title at the top, its
legend at the bottom, a title above each axes, the tick labels and the axis labels on the
left and the bottom of each axes. They are measured once (with the figure's own renderer, so
the sizes are the ones drawn), the axes are placed, and the axis labels and titles are pinned
where they go, so that drawing does not look for them again.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import matplotlib as mpl
import numpy as np
from matplotlib.axes import Axes
from matplotlib.axis import Axis
from matplotlib.backend_bases import RendererBase
from matplotlib.figure import Figure
from matplotlib.font_manager import FontProperties
from matplotlib.text import Text

from .content import MIN_AXES, fit_columns

__all__ = ["fit_grid"]

#: Margin kept free at the figure's edges and between neighbouring texts [points].
_MARGIN_PT = 4.0

Grid = Sequence[Sequence[Axes | None]]


@dataclass(frozen=True)
class _Metrics:
    """Sizes [px] that do not depend on the data: ticks, pads, a tick label's height."""

    px: float  # pixels per point
    tick: float  # tick length plus pad, below / left of the axes
    labelpad: float
    titlepad: float
    margin: float
    xtick_h: float

    @staticmethod
    def of(fig: Figure, renderer: RendererBase) -> _Metrics:
        rc = mpl.rcParams
        px = fig.dpi / 72.0
        tick = px * (max(float(rc["xtick.major.size"]), float(rc["ytick.major.size"]))
                     + max(float(rc["xtick.major.pad"]), float(rc["ytick.major.pad"])))
        xtick_h = _size(fig, renderer, "0.5", rc["xtick.labelsize"])[1]
        return _Metrics(px, tick, px * float(rc["axes.labelpad"]),
                        px * float(rc["axes.titlepad"]), px * _MARGIN_PT, xtick_h)


def _size(fig: Figure, renderer: RendererBase, text: str, fontsize: float | str,
          rotation: float = 0.0) -> tuple[float, float]:
    """Width and height [px] of ``text`` drawn at ``fontsize`` (0, 0 when empty)."""
    if not text:
        return 0.0, 0.0
    t = Text(0.0, 0.0, text, fontproperties=FontProperties(size=fontsize), rotation=rotation)
    t.set_figure(fig)
    box = t.get_window_extent(renderer)
    return float(box.width), float(box.height)


def _extent(fig: Figure, renderer: RendererBase, t: Text) -> tuple[float, float]:
    """Width and height [px] of a text artist (0, 0 when empty or hidden)."""
    if not t.get_text() or not t.get_visible():
        return 0.0, 0.0
    box = t.get_window_extent(renderer)
    return float(box.width), float(box.height)


def _tick_labels(axis: Axis) -> tuple[list[str], str]:
    """The tick labels ``axis`` will draw (major and minor, inside its view) and its offset
    text."""
    if not axis.get_visible():
        return [], ""
    lo, hi = sorted(axis.get_view_interval())
    tol = 1e-10 * (hi - lo)  # the ticks matplotlib draws (Axis._update_ticks)
    labels: list[str] = []
    offset = ""
    for locator, fmt in ((axis.get_major_locator(), axis.get_major_formatter()),
                         (axis.get_minor_locator(), axis.get_minor_formatter())):
        locs = np.asarray(locator(), dtype=float)
        locs = locs[(locs >= lo - tol) & (locs <= hi + tol)]
        labels += [s for s in fmt.format_ticks(list(locs)) if s]
        if not offset and hasattr(fmt, "get_offset"):
            offset = fmt.get_offset()
    return labels, offset


def _widest(renderer: RendererBase, labels: Sequence[str], fontsize: float | str) -> float:
    """Width [px] of the widest of ``labels`` (no text artist made: the renderer measures)."""
    prop = FontProperties(size=fontsize)
    lines = [ln for s in labels for ln in s.split("\n") if ln]  # a label's widest line
    return max((float(renderer.get_text_width_height_descent(ln, prop, ln.count("$") >= 2)[0])
                for ln in lines), default=0.0)


def _overhang(ax: Axes, renderer: RendererBase) -> float:
    """How far [px] the last time tick label of ``ax`` reaches past its right edge (half
    its width when the tick sits on the edge; the axes placed provisionally)."""
    axis = ax.xaxis
    if not axis.get_visible():
        return 0.0
    lo, hi = sorted(axis.get_view_interval())
    locs = np.asarray(axis.get_major_locator()(), dtype=float)
    tol = 1e-10 * (hi - lo)  # the ticks matplotlib draws (Axis._update_ticks)
    locs = locs[(locs >= lo - tol) & (locs <= hi + tol)]
    if locs.size == 0:
        return 0.0
    labels = axis.get_major_formatter().format_ticks(list(locs))
    x_px = float(ax.transData.transform((locs[-1], 0.0))[0])
    half = 0.5 * _widest(renderer, labels[-1:], mpl.rcParams["xtick.labelsize"])
    return max(0.0, x_px + half - float(ax.get_window_extent(renderer).x1))


def _place(grid: Grid, fig: Figure, xs: Sequence[float], ys: Sequence[float], aw: float,
           ah: float) -> None:
    W, H = fig.bbox.width, fig.bbox.height
    for r, row in enumerate(grid):
        for c, ax in enumerate(row):
            if ax is not None:
                ax.set_position((xs[c] / W, 1.0 - (ys[r] + ah) / H, aw / W, ah / H))


def fit_grid(fig: Figure, grid: Grid) -> None:
    """Place the axes of ``grid`` (rows of axes, None where a row is short) in ``fig``.

    Call it when everything is drawn on the axes (the y-limits final), the figure's title
    and legend included. The axes get equal sizes; the room between them is what their
    tick labels, axis labels and titles take, measured. The axis labels are pinned beside
    the widest tick labels of their column (so the labels of a column line up), the titles
    at the top of their axes, the legend at the bottom of the figure.

    Args:
        fig: the figure, without a layout engine.
        grid: ``grid[r][c]`` the axes in row ``r``, column ``c``.
    """
    renderer = fig.canvas.get_renderer()  # type: ignore[attr-defined]
    m = _Metrics.of(fig, renderer)
    rc = mpl.rcParams
    W, H = fig.bbox.width, fig.bbox.height
    nrows = len(grid)
    ncols = max(len(row) for row in grid)
    cells = [(r, c, ax) for r, row in enumerate(grid) for c, ax in enumerate(row)
             if ax is not None]

    # ------------------------------------------------------------ vertical (row by row)
    sup: Text | None = getattr(fig, "_suptitle", None)
    sup_h = _extent(fig, renderer, sup)[1] if sup is not None else 0.0
    title_h = [0.0] * nrows
    below = [0.0] * nrows
    xtick_h: dict[int, float] = {}
    for r, _c, ax in cells:
        h = _extent(fig, renderer, ax.title)[1]
        if h:
            title_h[r] = max(title_h[r], h + m.titlepad)
        xlabels, _ = _tick_labels(ax.xaxis)
        multi = [s for s in xlabels if "\n" in s]  # a label of several lines: measured
        xtick_h[id(ax)] = max([m.xtick_h] + [_size(fig, renderer, s, rc["xtick.labelsize"])[1]
                                             for s in multi])
        if not ax.xaxis.get_tick_params(which="major").get("labelbottom", True):
            xtick_h[id(ax)] = 0.0  # tick labels hidden (shared with the row below)
        lh = _extent(fig, renderer, ax.xaxis.label)[1]
        below[r] = max(below[r], m.tick + xtick_h[id(ax)]
                       + (m.labelpad + lh if lh else 0.0))
    legend_h = sum(_extent_box(leg, renderer) for leg in fig.legends)
    top = m.margin
    if sup is not None and sup_h:
        top += (1.0 - float(sup.get_position()[1])) * H + sup_h
    top += title_h[0]
    gaps = [below[r] + m.margin + title_h[r + 1] for r in range(nrows - 1)]
    bottom = below[-1] + m.margin + legend_h + (m.margin if legend_h else 0.0)
    ah = max(MIN_AXES, (H - top - bottom - sum(gaps)) / nrows)
    ys = [top + r * ah + sum(gaps[:r]) for r in range(nrows)]
    _place(grid, fig, [0.1 * W + c * W / ncols for c in range(ncols)], ys, 0.8 * W / ncols,
           ah)  # provisional columns: the y tick labels depend on the axes' height only

    # ------------------------------------------------------------ offsets of the y labels
    # (an offset text such as "1e−5" sits above the axes: it takes room from the title row)
    tick_w = [0.0] * ncols
    label_h = [0.0] * ncols
    overhang = [0.0] * ncols
    for r, c, ax in cells:
        ylabels, offset = _tick_labels(ax.yaxis)
        tick_w[c] = max(tick_w[c], _widest(renderer, ylabels, rc["ytick.labelsize"]))
        if offset:
            extra = _size(fig, renderer, offset, rc["ytick.labelsize"])[1] + m.margin
            if r == 0:
                top += extra
            else:
                gaps[r - 1] += extra
        label_h[c] = max(label_h[c], _extent(fig, renderer, ax.yaxis.label)[0])
        overhang[c] = max(overhang[c], _overhang(ax, renderer))
    left = [m.tick + tick_w[c] + (m.labelpad + label_h[c] if label_h[c] else 0.0)
            for c in range(ncols)]
    title_w = [0.0] * ncols
    for _r, c, ax in cells:
        title_w[c] = max(title_w[c], _extent(fig, renderer, ax.title)[0])

    xs, aw = fit_columns(W, m.margin, left, overhang, title_w)
    ah = max(MIN_AXES, (H - top - bottom - sum(gaps)) / nrows)
    ys = [top + r * ah + sum(gaps[:r]) for r in range(nrows)]
    _place(grid, fig, xs, ys, aw, ah)

    # ------------------------------------------------------------ pinned labels and titles
    for _r, c, ax in cells:
        ax.yaxis.set_label_coords(-(m.tick + tick_w[c] + m.labelpad) / aw, 0.5)
        ax.xaxis.set_label_coords(0.5, -(m.tick + xtick_h[id(ax)] + m.labelpad) / ah)
    for leg in fig.legends:
        leg.set_bbox_to_anchor((0.0, m.margin / H, 1.0, 1.0), transform=fig.transFigure)


def _extent_box(artist: object, renderer: RendererBase) -> float:
    """Height [px] of a legend."""
    box = artist.get_window_extent(renderer)  # type: ignore[attr-defined]
    return float(box.height)
