"""A framed axes on a :class:`~.canvas.Canvas`, drawn as matplotlib draws its defaults: the
data transform, the grid, the spines, the outward ticks with their labels and offset text;
and a legend of line, patch and marker entries laid out in columns as matplotlib's.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from .canvas import Canvas, Color, dash_pattern
from .ticks import Ticks

__all__ = ["Entry", "Frame", "LegendBox", "draw_frame", "draw_grid", "draw_legend",
           "legend_box"]

#: matplotlib's defaults [pt]: tick length and pad, spine and grid widths, label sizes.
TICK, TICK_PAD, SPINE, GRID_W = 3.5, 3.5, 0.8, 0.8
LABEL_PT = 10.0
GRID = ("#b0b0b0", 0.3)


@dataclass(frozen=True)
class Frame:
    """An axes box ``x0, y0 .. x1, y1`` [px, y down] showing ``xlim`` × ``ylim``."""

    x0: float
    y0: float
    x1: float
    y1: float
    xlim: tuple[float, float]
    ylim: tuple[float, float]

    @property
    def width(self) -> float:
        return self.x1 - self.x0

    @property
    def height(self) -> float:
        return self.y1 - self.y0

    def tx(self, x: Any) -> Any:
        """Data x → pixels."""
        a, b = self.xlim
        return self.x0 + (np.asarray(x, dtype=float) - a) / _span(a, b) * self.width

    def ty(self, y: Any) -> Any:
        """Data y → pixels (y down)."""
        a, b = self.ylim
        return self.y1 - (np.asarray(y, dtype=float) - a) / _span(a, b) * self.height

    def sub(self, bounds: tuple[float, float, float, float], xlim: tuple[float, float],
            ylim: tuple[float, float]) -> Frame:
        """The frame of the box ``bounds`` (x, y, w, h in fractions of this one, y up)."""
        bx, by, bw, bh = bounds
        return Frame(self.x0 + bx * self.width, self.y1 - (by + bh) * self.height,
                     self.x0 + (bx + bw) * self.width, self.y1 - by * self.height, xlim, ylim)


def _span(a: float, b: float) -> float:
    """``b - a``, or 1 when that is 0 or not finite (a degenerate view: no division by 0)."""
    d = b - a
    return d if d != 0 and np.isfinite(d) else 1.0


def draw_grid(c: Canvas, f: Frame, xticks: Ticks, yticks: Ticks) -> None:
    """The grid lines at the ticks (matplotlib's ``grid(True, alpha=0.3)``)."""
    color = (*_rgb(GRID[0]), round(255 * GRID[1]))
    for x in f.tx(xticks.values):
        c.segments([np.array([[x, f.y0], [x, f.y1]])], color, GRID_W, round_joints=False)
    for y in f.ty(yticks.values):
        c.segments([np.array([[f.x0, y], [f.x1, y]])], color, GRID_W, round_joints=False)


def draw_frame(c: Canvas, f: Frame, xticks: Ticks, yticks: Ticks, *,
               xlabels: bool = True, size: float = LABEL_PT) -> None:
    """The spines, the ticks (outward) and their labels (``xlabels``: under the x axis
    too), the y axis's offset text above its top."""
    c.rect(f.x0, f.y0, f.x1, f.y1, edge="black", width=SPINE)
    t, pad = c.pt(TICK), c.pt(TICK_PAD)
    for x, lab in zip(f.tx(xticks.values), xticks.labels, strict=True):
        c.segments([np.array([[x, f.y1], [x, f.y1 + t]])], "black", SPINE, round_joints=False)
        if xlabels:
            c.text(float(x), f.y1 + t + pad, lab, size, anchor="ma")
    for y, lab in zip(f.ty(yticks.values), yticks.labels, strict=True):
        c.segments([np.array([[f.x0 - t, y], [f.x0, y]])], "black", SPINE, round_joints=False)
        c.text(f.x0 - t - pad, float(y), lab, size, anchor="rm")
    if yticks.offset:
        c.text(f.x0, f.y0 - c.pt(2.0), yticks.offset, size, anchor="ls")
    if xticks.offset and xlabels:
        c.text(f.x1, f.y1 + t + pad + c.line_height(size) + c.pt(2.0), xticks.offset, size,
               anchor="ra")


def _rgb(color: str) -> tuple[int, int, int]:
    return int(color[1:3], 16), int(color[3:5], 16), int(color[5:7], 16)


# ----------------------------------------------------------------------------- legend


@dataclass(frozen=True)
class Entry:
    """A legend entry: ``kind`` ``"line"`` (``style``: a matplotlib line style, ``width``
    [pt], ``marker`` drawn in its middle or ""), ``"patch"`` (a box in ``color`` with
    ``alpha``) or ``"marker"`` (``marker`` filled with ``color``, edged black)."""

    label: str
    kind: str
    color: Color
    style: Any = "-"
    width: float = 1.5
    alpha: float = 1.0
    marker: str = ""
    size: float = 6.0


@dataclass(frozen=True)
class LegendBox:
    """A legend's columns of entries, its size and its rows' heights [px] (a row as high
    as its highest entry: a label of several lines takes their height)."""

    columns: list[list[Entry]]
    col_widths: list[float]
    width: float
    height: float
    row_hs: list[float]


#: matplotlib's legend geometry [font sizes]: handle length and height, pads and spacing.
_HANDLE_L, _HANDLE_H, _TEXT_PAD, _COL_SP, _BORDER, _LABEL_SP = 2.0, 0.7, 0.8, 2.0, 0.4, 0.5


def legend_box(c: Canvas, entries: Sequence[Entry], ncols: int,
               size: float = LABEL_PT) -> LegendBox:
    """The layout of ``entries`` in ``ncols`` columns, filled column by column."""
    n = len(entries)
    ncols = max(1, min(ncols, n))
    nrows, extra = divmod(n, ncols)
    cols: list[list[Entry]] = []
    k = 0
    for i in range(ncols):
        m = nrows + (1 if i < extra else 0)
        cols.append(list(entries[k:k + m]))
        k += m
    em = c.pt(size)
    one = max(c.line_height(size), _HANDLE_H * em)
    widths = [_HANDLE_L * em + _TEXT_PAD * em + max(c.text_width(e.label, size) for e in col)
              for col in cols if col]
    rows = max(len(col) for col in cols)
    row_hs = [max([one] + [c.text_height(col[r].label, size) for col in cols
                           if r < len(col) and "\n" in col[r].label]) for r in range(rows)]
    width = sum(widths) + _COL_SP * em * (len(widths) - 1) + 2 * _BORDER * em
    height = sum(row_hs) + (rows - 1) * _LABEL_SP * em + 2 * _BORDER * em
    return LegendBox([col for col in cols if col], widths, width, height, row_hs)


def draw_legend(c: Canvas, box: LegendBox, cx: float, bottom: float,
                size: float = LABEL_PT) -> None:
    """Draw the legend ``box`` centred on ``cx`` with its bottom at ``bottom`` [px]."""
    em = c.pt(size)
    x = cx - box.width / 2 + _BORDER * em
    top = bottom - box.height + _BORDER * em
    for col, w in zip(box.columns, box.col_widths, strict=True):
        for r, e in enumerate(col):
            ym = top + sum(box.row_hs[:r]) + r * _LABEL_SP * em + box.row_hs[r] / 2
            _handle(c, e, x, ym, _HANDLE_L * em, _HANDLE_H * em)
            c.text(x + (_HANDLE_L + _TEXT_PAD) * em, ym, e.label, size, anchor="lm")
        x += w + _COL_SP * em


def _handle(c: Canvas, e: Entry, x: float, ym: float, length: float, height: float) -> None:
    if e.kind == "patch":
        c.rect(x, ym - height / 2, x + length, ym + height / 2, fill=_alpha(e.color, e.alpha))
    elif e.kind == "marker":
        c.marker(e.marker, x + length / 2, ym, e.size, face=e.color, edge="black", width=0.6)
    else:
        c.segments([np.array([[x, ym], [x + length, ym]])], _alpha(e.color, e.alpha), e.width,
                   dash_pattern(e.style, e.width), round_joints=False)
        if e.marker:
            c.marker(e.marker, x + length / 2, ym, e.size, face=e.color, width=1.0)


def _alpha(color: Color, alpha: float) -> Color:
    from .canvas import rgba

    return rgba(color, alpha)
