"""The sweep's box plots (``boxplots.png``) drawn with Pillow, without matplotlib.

A sweep's figure is four panels of a few boxes: importing matplotlib and drawing them
through its artists took a third of a 1000-sample sweep's time, drawing them here takes a
few hundredths of a second. The content is matplotlib's ``boxplot``: boxes from the first
to the third quartile (NumPy's linear percentiles), the median, whiskers to the furthest
values within 1.5 IQR of the box, the values beyond them as points (:func:`box_stats`, the
numbers of ``matplotlib.cbook.boxplot_stats``). :func:`panels` computes what each panel
shows, :func:`draw_png` draws it.
"""

from __future__ import annotations

import importlib.util
import io
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["Box", "Panel", "box_stats", "draw_png", "panels"]

#: Resolution [px per inch] and size of the figure: 3.2 in per panel, 3.9 in high.
DPI = 100
_PT = DPI / 72.0  # px per point
_SCALE = 2  # drawn at twice the size, then reduced: smooth edges
_GREY = "#999999"
_MEDIAN = "#ff7f0e"
_NOTE = "#6c757d"


@dataclass(frozen=True)
class Box:
    """One box [the metric's unit]: quartiles, median, whisker ends and the values beyond."""

    position: float
    q1: float
    median: float
    q3: float
    whislo: float
    whishi: float
    fliers: np.ndarray
    color: str


@dataclass
class Panel:
    """What one panel shows: its title, boxes, single points (fewer than 5 values) with
    their labels, "no value" notes, the x tick labels and whether the y axis is a log one."""

    title: str
    log: bool
    count: int  # the controllers, at x = 1 .. count
    boxes: list[Box] = field(default_factory=list)
    points: list[tuple[float, float, str]] = field(default_factory=list)  # x, y, colour
    labels: list[tuple[float, float, str]] = field(default_factory=list)  # x, y, text
    empty: list[float] = field(default_factory=list)  # x of the "no value" notes
    xticklabels: list[str] = field(default_factory=list)


def box_stats(x: np.ndarray, color: str = _GREY, position: float = 1.0,
              whis: float = 1.5) -> Box:
    """The box of the finite values ``x`` (non-empty), as ``matplotlib.cbook.boxplot_stats``
    computes it: linear percentiles, whiskers at the furthest values within ``whis`` IQR."""
    x = np.asarray(x, dtype=float)
    q1, med, q3 = np.percentile(x, [25, 50, 75])
    iqr = q3 - q1
    hi, lo = q3 + whis * iqr, q1 - whis * iqr
    upper, lower = x[x <= hi], x[x >= lo]
    whishi = q3 if upper.size == 0 or np.max(upper) < q3 else np.max(upper)
    whislo = q1 if lower.size == 0 or np.min(lower) > q1 else np.min(lower)
    fliers = x[(x < whislo) | (x > whishi)]
    return Box(position, float(q1), float(med), float(q3), float(whislo), float(whishi),
               fliers, color)


def panels(columns: Mapping[str, Mapping[str, np.ndarray]], metrics: Mapping[str, bool],
           titles: Mapping[str, str], xticklabels: Sequence[str],
           colors: Sequence[str]) -> list[Panel]:
    """One panel per metric (``metrics``: key -> log axis): a box per controller with 5
    values or more (its fliers dropped above 20000 values), fewer values as labelled
    points, none as a "no value" note. Non-finite values are left out."""
    names = list(columns)
    out = []
    for key, log_axis in metrics.items():
        data = []
        for name in names:
            x = np.asarray(columns[name][key], dtype=float)
            data.append(x[np.isfinite(x)])
        many = max((d.size for d in data), default=0) > 20000
        p = Panel(titles[key], bool(log_axis and any(d.size and d.min() > 0 for d in data)),
                  len(names), xticklabels=list(xticklabels))
        for i, d in enumerate(data):
            if d.size >= 5:
                box = box_stats(d, colors[i], i + 1.0)
                if many:
                    box = Box(box.position, box.q1, box.median, box.q3, box.whislo,
                              box.whishi, np.empty(0), box.color)
                p.boxes.append(box)
            elif d.size:
                for v in d:
                    p.points.append((i + 1.0, float(v), colors[i]))
                    p.labels.append((i + 1.0, float(v), f"{v:.3g}"))
            else:
                p.empty.append(i + 1.0)
        out.append(p)
    return out


def _font_path() -> str | None:
    """DejaVu Sans, the font matplotlib draws with (from its package data, not imported)."""
    spec = importlib.util.find_spec("matplotlib")
    if spec is None or not spec.submodule_search_locations:
        return None
    path = Path(list(spec.submodule_search_locations)[0]) / "mpl-data/fonts/ttf/DejaVuSans.ttf"
    return str(path) if path.is_file() else None


class _Fonts:
    def __init__(self) -> None:
        self.path = _font_path()
        self.cache: dict[float, Any] = {}

    def __call__(self, pt: float) -> Any:
        from PIL import ImageFont

        if pt not in self.cache:
            px = max(1, round(pt * _PT * _SCALE))
            self.cache[pt] = (ImageFont.truetype(self.path, px) if self.path
                              else ImageFont.load_default(px))
        return self.cache[pt]


def _limits(p: Panel) -> tuple[float, float]:
    """The y range of a panel's marks with matplotlib's 5 % margins (in log10 on a log
    axis); 0..1 without marks."""
    vals = [v for b in p.boxes for v in (b.whislo, b.whishi)]
    vals += [float(v) for b in p.boxes for v in b.fliers] + [y for _, y, _ in p.points]
    if p.log:
        vals = [math.log10(v) for v in vals if v > 0]
    if not vals:
        return 0.0, 1.0
    lo, hi = min(vals), max(vals)
    if hi - lo < 1e-12 * max(1.0, abs(hi)):
        pad = 0.05 * abs(lo) if lo else 0.05
        lo, hi = lo - pad, hi + pad
    span = hi - lo
    return lo - 0.05 * span, hi + 0.05 * span


def _linear_ticks(lo: float, hi: float, nbins: int) -> tuple[list[float], float]:
    """Ticks in view and their step, as matplotlib's ``MaxNLocator`` picks them: the
    smallest step of 1, 2, 2.5, 5 or 10 × 10^k that makes at most ``nbins`` intervals."""
    raw = (hi - lo) / max(1, nbins)
    scale = 10.0 ** math.floor(math.log10(raw)) if raw > 0 else 1.0
    step = next(m * scale for m in (1.0, 2.0, 2.5, 5.0, 10.0) if m * scale >= raw * (1 - 1e-12))
    first, last = math.ceil(lo / step - 1e-9), math.floor(hi / step + 1e-9)
    return [i * step for i in range(first, last + 1)], step


def _tick_text(v: float, step: float) -> str:
    """A linear tick's label: the fewest decimals that show every multiple of ``step``."""
    digits = next((d for d in range(12) if abs(round(step, d) - step) <= 1e-9 * step), 12)
    text = f"{v:.{digits}f}"
    if float(text) == 0:
        text = text.lstrip("-")
    return text.replace("-", "\u2212")


def _log_ticks(lo: float, hi: float) -> list[tuple[float, str, str]]:
    """Major ticks of a log axis (``lo``, ``hi`` in log10): ``(log10 value, base,
    exponent)``; decades, or 1, 2, 5 × 10^k when fewer than 2 decades are in view."""
    decades = [(float(k), "10", f"{k}".replace("-", "\u2212"))
               for k in range(math.ceil(lo - 1e-9), math.floor(hi + 1e-9) + 1)]
    if len(decades) >= 2:
        return decades
    ticks = []
    for k in range(math.floor(lo) - 1, math.ceil(hi) + 1):
        for m in (1, 2, 5):
            v = math.log10(m) + k
            if lo - 1e-9 <= v <= hi + 1e-9:
                ticks.append((v, f"{m * 10.0 ** k:g}", ""))
    return ticks


def draw_png(items: Sequence[Panel], title: str) -> bytes:
    """The panels side by side under ``title`` (lines centred), as PNG bytes."""
    from PIL import Image, ImageDraw

    s = _SCALE
    width, height = round(3.2 * len(items) * DPI), round(3.9 * DPI)
    img = Image.new("RGB", (width * s, height * s), "white")
    draw = ImageDraw.Draw(img, "RGBA")
    font = _Fonts()

    def px(pt: float) -> float:
        return pt * _PT * s

    y = px(4.0)
    for line in title.split("\n"):  # the figure's title, 9 pt
        draw.text((width * s / 2, y), line, fill="black", font=font(9), anchor="ma")
        y += px(9 * 1.2)
    top = y + px(4.0 + 12 * 1.2 + 6.0)  # below the panel titles (12 pt, 6 pt pad)
    bottom = height * s - px(4.0 + 2 * 8 * 1.2 + 7.0)  # above two lines of tick labels
    panel_w = 3.2 * DPI * s
    for k, p in enumerate(items):
        _draw_panel(draw, font, p, k * panel_w, panel_w, top, bottom, px)
    img = img.reduce(s)
    buf = io.BytesIO()
    img.save(buf, format="PNG", compress_level=1)
    return buf.getvalue()


def _draw_panel(draw: Any, font: _Fonts, p: Panel, x0: float, panel_w: float, top: float,
                bottom: float, px: Any) -> None:
    lo, hi = _limits(p)
    tick, pad = px(3.5), px(3.5)
    if p.log:
        labels = _log_ticks(lo, hi)
    else:
        nbins = max(1, min(9, int((bottom - top) / px(20.0))))
        values, step = _linear_ticks(lo, hi, nbins)
        labels = [(v, _tick_text(v, step), "") for v in values]
    f10, f7 = font(10), font(7)

    def label_w(base: str, exp: str) -> float:
        return float(f10.getlength(base) + (f7.getlength(exp) if exp else 0.0))

    widest = max((label_w(b, e) for _, b, e in labels), default=0.0)
    left = x0 + px(4.0) + widest + tick + pad
    right = x0 + panel_w - px(8.0)

    def ty(v: float) -> float:
        u = (math.log10(v) if v > 0 else lo) if p.log else v  # log: <= 0 clipped
        return bottom - (u - lo) / (hi - lo) * (bottom - top)

    def tx(v: float) -> float:
        return left + (v - 0.4) / (p.count + 0.2) * (right - left)

    line = max(1, round(px(1.0)))
    thin = max(1, round(px(0.8)))
    for v, base, exp in labels:  # grid, ticks and their labels
        yy = bottom - (v - lo) / (hi - lo) * (bottom - top)
        draw.line([(left, yy), (right, yy)], fill=(176, 176, 176, 77), width=thin)
        draw.line([(left - tick, yy), (left, yy)], fill="black", width=thin)
        xr = left - tick - pad
        if exp:
            draw.text((xr, yy), exp, fill="black", font=f7, anchor="rb")
            draw.text((xr - f7.getlength(exp), yy), base, fill="black", font=f10, anchor="rm")
        else:
            draw.text((xr, yy), base, fill="black", font=f10, anchor="rm")
    if p.log:  # minor ticks at 2..9 × 10^k
        for k in range(math.floor(lo), math.ceil(hi) + 1):
            for m in range(2, 10):
                u = k + math.log10(m)
                if lo <= u <= hi:
                    yy = bottom - (u - lo) / (hi - lo) * (bottom - top)
                    draw.line([(left - px(2.0), yy), (left, yy)], fill="black", width=thin)
    for b in p.boxes:
        c, half, cap = tx(b.position), 0.3, 0.15
        xl, xr_ = tx(b.position - half), tx(b.position + half)
        for v in b.fliers:
            r = px(1.0)
            yy = ty(float(v))
            draw.ellipse([c - r, yy - r, c + r, yy + r], outline=(0, 0, 0, 102),
                         width=max(1, round(px(1.0))))
        for a, z in ((b.q1, b.whislo), (b.q3, b.whishi)):
            draw.line([(c, ty(a)), (c, ty(z))], fill="black", width=line)
            draw.line([(tx(b.position - cap), ty(z)), (tx(b.position + cap), ty(z))],
                      fill="black", width=line)
        rgb = tuple(int(b.color[i:i + 2], 16) for i in (1, 3, 5))
        draw.rectangle([xl, ty(b.q3), xr_, ty(b.q1)], fill=(*rgb, 153), outline="black",
                       width=line)
        draw.line([(xl, ty(b.median)), (xr_, ty(b.median))], fill=_MEDIAN, width=line)
    for xv, yv, color in p.points:
        r = px(3.0)
        cx, cy = tx(xv), ty(yv)
        draw.ellipse([cx - r, cy - r, cx + r, cy + r], fill=color, outline="black",
                     width=max(1, round(px(0.7))))
    for xv, yv, text in p.labels:
        draw.text((tx(xv) + px(7.0), ty(yv)), text, fill="black", font=font(7), anchor="lm")
    for xv in p.empty:
        draw.text((tx(xv), (top + bottom) / 2), "no value", fill=_NOTE, font=font(8),
                  anchor="mm")
    draw.rectangle([left, top, right, bottom], outline="black", width=thin)
    draw.text(((left + right) / 2, top - px(6.0)), p.title, fill="black", font=font(12),
              anchor="md")
    for i, text in enumerate(p.xticklabels):
        xv = tx(i + 1.0)
        draw.line([(xv, bottom), (xv, bottom + tick)], fill="black", width=thin)
        yy = bottom + tick + pad
        for part in text.split("\n"):
            draw.text((xv, yy), part, fill="black", font=font(8), anchor="ma")
            yy += px(8 * 1.2)
