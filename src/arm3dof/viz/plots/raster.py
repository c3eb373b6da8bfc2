"""The figure set drawn by arm3dof's own renderer (:mod:`arm3dof.viz.raster`), without
matplotlib: a :class:`~.rasterspec.FigureSpec` laid out as :func:`.layout.fit_grid` lays out
the matplotlib figures (the texts measured, the axes placed once) and drawn as PNG bytes.

:func:`layout` gives the axes' boxes and ticks (what the tests compare with the matplotlib
figures), :func:`draw_png` the image.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..raster.axes import (
    LABEL_PT,
    TICK,
    TICK_PAD,
    Frame,
    LegendBox,
    draw_frame,
    draw_grid,
    draw_legend,
    legend_box,
)
from ..raster.canvas import Canvas, dash_pattern
from ..raster.ticks import Ticks, auto_bins, linear_ticks
from .content import MIN_AXES, Curve, fit_columns
from .rasterspec import CROSS_SIZE, PEAK_SIZE, FigureSpec, PanelSpec
from .style import BAND as BAND_STYLE
from .style import DISTURBANCE, INSET_EDGE, INSET_TEXT, LIMIT, ZOOM_SHADE

__all__ = ["Placed", "draw_png", "layout"]

#: Free margin at the figure's edges and between neighbouring texts [pt] (as fit_grid's).
_MARGIN = 4.0
_LABEL_PAD, _TITLE_PAD = 4.0, 6.0
#: The figure's title: 12 pt, its top at 98 % of the figure's height (matplotlib's).
_SUPTITLE_PT, _SUPTITLE_Y = 12.0, 0.98
_INSET_LABEL_PT = 6.0


@dataclass
class Placed:
    """An axes placed: its spec, box, ticks, and where its labels go [px]."""

    spec: PanelSpec
    frame: Frame
    xticks: Ticks
    yticks: Ticks
    ylabel_x: float  # the right edge of the turned y label
    xlabel_y: float  # the top of the x label


@dataclass
class Layout:
    """A figure laid out: its canvas, axes, legend and where its title and legend go."""

    canvas: Canvas
    axes: list[Placed]
    legend: LegendBox | None
    legend_bottom: float
    title_y: float


def _time_ticks(spec: PanelSpec, xlim: tuple[float, float]) -> Ticks:
    nbins, steps = spec.time_ticks
    return linear_ticks(xlim[0], xlim[1], nbins, steps)


def _value_ticks(spec: PanelSpec, height: float, dpi: int) -> Ticks:
    """The y ticks of an axes ``height`` [px] high (``nbins="auto"``)."""
    nb = auto_bins(height * 72.0 / dpi, LABEL_PT, vertical=True)
    return linear_ticks(*spec.content.ylim, nb)


def layout(spec: FigureSpec, dpi: int = 100) -> Layout:
    """Place the axes of ``spec`` (see :func:`.layout.fit_grid`: equal axes, the room
    between them what their texts take, measured)."""
    c = Canvas(spec.width, spec.height, dpi)
    W, H = float(c.width), float(c.height)
    margin, tick = c.pt(_MARGIN), c.pt(TICK + TICK_PAD)
    labelpad, titlepad = c.pt(_LABEL_PAD), c.pt(_TITLE_PAD)
    rows = spec.rows
    nrows, ncols = len(rows), max(len(r) for r in rows)
    cells = [(r, k, p) for r, row in enumerate(rows) for k, p in enumerate(row)]
    xtick_h = c.line_height(LABEL_PT)

    title_h = [0.0] * nrows
    below = [0.0] * nrows
    for r, _k, p in cells:
        if p.title:
            title_h[r] = max(title_h[r], c.text_height(p.title, p.title_size) + titlepad)
        lh = c.line_height(LABEL_PT) if p.xlabel else 0.0
        below[r] = max(below[r], tick + (xtick_h if p.xlabels else 0.0)
                       + (labelpad + lh if lh else 0.0))
    legend = legend_box(c, spec.legend, spec.legend_cols) if spec.legend else None
    legend_h = legend.height if legend is not None else 0.0
    sup_h = c.text_height(spec.title, _SUPTITLE_PT) if spec.title else 0.0
    top = margin + ((1.0 - _SUPTITLE_Y) * H + sup_h if sup_h else 0.0) + title_h[0]
    gaps = [below[r] + margin + title_h[r + 1] for r in range(nrows - 1)]
    bottom = below[-1] + margin + legend_h + (margin if legend_h else 0.0)
    ah = max(MIN_AXES, (H - top - bottom - sum(gaps)) / nrows)

    # the y ticks on the provisional axes (their height is all they depend on): the room
    # their labels and offset texts take, as fit_grid measures it
    yticks: dict[tuple[int, int], Ticks] = {}
    prov_h = ah
    for r, k, p in cells:
        yticks[r, k] = _value_ticks(p, ah, dpi)
        if yticks[r, k].offset:
            extra = c.line_height(LABEL_PT) + margin
            if r == 0:
                top += extra
            else:
                gaps[r - 1] += extra
    xticks: dict[tuple[int, int], Ticks] = {}
    tick_w = [0.0] * ncols
    label_h = [0.0] * ncols
    title_w = [0.0] * ncols
    overhang = [0.0] * ncols
    prov_w = 0.8 * W / ncols  # fit_grid's provisional columns: for the last time label
    for r, k, p in cells:
        tick_w[k] = max([tick_w[k]] + [c.text_width(s, LABEL_PT) for s in yticks[r, k].labels])
        if p.ylabel:
            label_h[k] = max(label_h[k], c.line_height(LABEL_PT))
        if p.title:
            title_w[k] = max(title_w[k], c.text_width(p.title, p.title_size))
        xt = xticks[r, k] = _time_ticks(p, p.content.xlim)
        if xt.values and p.xlabels:
            a, b = p.content.xlim
            x_px = (xt.values[-1] - a) / (b - a) * prov_w
            half = 0.5 * c.text_width(xt.labels[-1], LABEL_PT)
            overhang[k] = max(overhang[k], x_px + half - prov_w)
    left = [tick + tick_w[k] + (labelpad + label_h[k] if label_h[k] else 0.0)
            for k in range(ncols)]

    xs, aw = fit_columns(W, margin, left, overhang, title_w)
    ah = max(MIN_AXES, (H - top - bottom - sum(gaps)) / nrows)
    ys = [top + r * ah + sum(gaps[:r]) for r in range(nrows)]
    placed = []
    for r, k, p in cells:
        f = Frame(xs[k], ys[r], xs[k] + aw, ys[r] + ah, p.content.xlim, p.content.ylim)
        xt = xticks[r, k]
        # the ticks drawn: for the final height (matplotlib picks them when it draws)
        yt = yticks[r, k] if ah == prov_h else _value_ticks(p, ah, dpi)
        placed.append(Placed(p, f, xt, yt,
                             f.x0 - tick - tick_w[k] - labelpad,
                             f.y1 + tick + (xtick_h if p.xlabels else 0.0) + labelpad))
    return Layout(c, placed, legend, H - margin, (1.0 - _SUPTITLE_Y) * H)


# ----------------------------------------------------------------------------- drawing


def _curve(c: Canvas, f: Frame, cv: Curve, scale: float = 1.0, inset: bool = False) -> None:
    style, width = cv.style
    if inset and not isinstance(style, str):
        style = "--"  # an inset line takes matplotlib's name of the style: "--"
    width *= scale
    x, y = cv.x, cv.y
    if x.size > 2 and np.all(x[1:] >= x[:-1]):  # a time series: the samples in view
        i, j = np.searchsorted(x, f.xlim)
        x, y = x[max(i - 1, 0):j + 1], y[max(i - 1, 0):j + 1]
    c.polyline(f.tx(x), f.ty(y), cv.color, width, dash_pattern(style, width),
               clip=(f.x0, f.y0, f.x1, f.y1))


def _cross(cv: Curve) -> tuple[float, float] | None:
    if not cv.diverged:
        return None
    ok = np.flatnonzero(np.isfinite(cv.y))
    return (float(cv.x[ok[-1]]), float(cv.y[ok[-1]])) if ok.size else None


def _span(a: Canvas, f: Frame, x0: float, x1: float, y0: float, y1: float,
          fill: tuple[int, int, int, int]) -> None:
    """A box [px] filled inside the frame ``f`` only."""
    x0, x1 = max(min(x0, x1), f.x0), min(max(x0, x1), f.x1)
    y0, y1 = max(min(y0, y1), f.y0), min(max(y0, y1), f.y1)
    if x1 > x0 and y1 > y0:
        a.rect(x0, y0, x1, y1, fill=fill)


def _panel(c: Canvas, pl: Placed, scale: int) -> None:
    """The axes ``pl``: what it shows on a supersampled layer over its box (and a margin
    for the peak markers on its edges), then its frame, ticks and labels on ``c``."""
    f, p = pl.frame, pl.spec.content
    m = c.pt(PEAK_SIZE)
    with c.layer(f.x0 - m, f.y0 - m, f.x1 + m, f.y1 + m, scale) as a:
        for w in p.windows:
            _span(a, f, float(f.tx(w.t0)), float(f.tx(w.t1)), f.y0, f.y1, _rgba(DISTURBANCE))
        if p.band is not None:
            b = p.band
            _span(a, f, float(f.tx(b.t0)), float(f.tx(b.t1)), float(f.ty(b.centre + b.half)),
                  float(f.ty(b.centre - b.half)), _rgba(BAND_STYLE))
        draw_grid(a, f, pl.xticks, pl.yticks)
        box = (f.x0, f.y0, f.x1, f.y1)
        for cv in p.runs:
            _curve(a, f, cv)
            end = _cross(cv)
            if end is not None and f.x0 <= f.tx(end[0]) <= f.x1 and f.y0 <= f.ty(end[1]) <= f.y1:
                a.marker("x", float(f.tx(end[0])), float(f.ty(end[1])), CROSS_SIZE,
                         face=cv.color, width=1.0)
        for lim in p.limits:
            for y in (-lim, lim):
                yy = float(f.ty(y))
                a.polyline(np.array([f.tx(p.span[0]), f.tx(p.span[1])]), np.array([yy, yy]),
                           LIMIT[0], LIMIT[2], dash_pattern(LIMIT[1], LIMIT[2]), clip=box)
        for cv in p.refs:
            _curve(a, f, cv)
        for x, y, color in p.peaks:
            a.marker("v" if y >= 0 else "^", float(f.tx(x)), float(f.ty(y)), PEAK_SIZE,
                     face=color, edge="black", width=0.6)
        if p.inset is not None:
            _inset(a, pl)
    draw_frame(c, f, pl.xticks, pl.yticks, xlabels=pl.spec.xlabels)


def _rgba(style: tuple[str, float]) -> tuple[int, int, int, int]:
    from ..raster.canvas import rgba

    return rgba(style[0], style[1])


def _inset(c: Canvas, pl: Placed) -> None:
    ins = pl.spec.content.inset
    assert ins is not None
    g = pl.frame.sub(ins.bounds, ins.xlim, ins.ylim)
    with c.clipped(g.x0, g.y0, g.x1, g.y1) as a:
        a.rect(g.x0, g.y0, g.x1, g.y1, fill=(255, 255, 255, round(0.92 * 255)))
        for i, (t0, t1) in enumerate(ins.spans):
            a.rect(float(g.tx(t0)), g.y0, float(g.tx(t1)), g.y1,
                   fill=_rgba(ZOOM_SHADE if i == 0 else DISTURBANCE))
        for cv in pl.spec.content.curves:
            _curve(a, g, cv, 0.8, inset=True)
    c.rect(g.x0, g.y0, g.x1, g.y1, edge=INSET_EDGE, width=0.6)
    zoom_end = ins.spans[0][1]
    for t in (ins.xlim[0], zoom_end, ins.xlim[1]):
        c.marker("tickdown", float(g.tx(t)), g.y1, 2.0, face="black", width=0.8)
    if pl.spec.inset_label:
        text = f"{ins.xlim[0]:g}–{ins.xlim[1]:g} s"
        x, y = g.x0 + 0.03 * g.width, g.y0 + 0.05 * g.height
        pad = c.pt(0.15 * _INSET_LABEL_PT)
        w, h = c.text_width(text, _INSET_LABEL_PT), c.line_height(_INSET_LABEL_PT)
        c.rect(x, y, x + w + 2 * pad, y + h + 2 * pad, fill=(255, 255, 255, 204))
        c.text(x + pad, y + pad, text, _INSET_LABEL_PT, color=INSET_TEXT, anchor="la")


def draw_png(spec: FigureSpec, dpi: int = 100, scale: int = 3) -> bytes:
    """The figure ``spec`` as PNG bytes (``dpi`` [px per inch]; what the axes show drawn
    ``scale`` times larger and reduced, the texts at their size)."""
    lay = layout(spec, dpi)
    c = lay.canvas
    for pl in lay.axes:  # the layers first: each covers a margin around its axes
        _panel(c, pl, scale)
    for pl in lay.axes:
        s = pl.spec
        f = pl.frame
        if s.title:
            c.text((f.x0 + f.x1) / 2, f.y0 - c.pt(_TITLE_PAD), s.title, s.title_size,
                   anchor="ms")
        if s.ylabel:
            c.text(pl.ylabel_x, (f.y0 + f.y1) / 2, s.ylabel, LABEL_PT, anchor="rm",
                   rotate=True)
        if s.xlabel:
            c.text((f.x0 + f.x1) / 2, pl.xlabel_y, s.xlabel, LABEL_PT, anchor="ma")
    if spec.title:
        c.text(c.width / 2, lay.title_y, spec.title, _SUPTITLE_PT, anchor="ma")
    if lay.legend is not None:
        draw_legend(c, lay.legend, c.width / 2, lay.legend_bottom)
    return c.png()
