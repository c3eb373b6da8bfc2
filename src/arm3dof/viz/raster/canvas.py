"""A supersampled Pillow image to draw figures on: text in DejaVu Sans (the font matplotlib
draws with, found in its package data without importing it), polylines with matplotlib's
dash patterns, clipped and thinned to what a pixel shows, filled boxes, markers, and PNG
bytes of the image reduced to its size (the reduction smooths every edge).

Coordinates are the figure's pixels at its resolution (``dpi``), x to the right, y down;
sizes (line widths, fonts, dash lengths) are points (1/72 in), as in matplotlib.
"""

from __future__ import annotations

import contextlib
import importlib.util
import math
import struct
import zlib
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from . import paths

__all__ = ["Canvas", "encode_png", "font_path", "rgba"]

Color = str | tuple[int, int, int] | tuple[int, int, int, int]

#: matplotlib's dash patterns [in line widths] (``lines.*_pattern``, scaled by the width).
_DASHES: dict[str, tuple[float, ...]] = {
    "--": (3.7, 1.6), "dashed": (3.7, 1.6), ":": (1.0, 1.65), "dotted": (1.0, 1.65),
    "-.": (6.4, 1.6, 1.0, 1.6), "dashdot": (6.4, 1.6, 1.0, 1.6),
}


#: Text measured and rendered, by font, size [drawn px], text (and anchor): the same text
#: gives the same pixels wherever it is drawn (at whole drawn pixels), so once per process.
_WIDTHS: dict[tuple[Any, ...], float] = {}
_METRICS: dict[tuple[Any, ...], tuple[float, float]] = {}
_MASKS: dict[tuple[Any, ...], tuple[Any, int, int]] = {}
_CACHE_MAX = 4096


def _remember(cache: dict[Any, Any], key: Any, value: Any) -> Any:
    if len(cache) >= _CACHE_MAX:
        cache.clear()
    cache[key] = value
    return value


#: Polylines of more points are drawn without rounded joints (dense points need none).
_ROUND_MAX = 24


def font_path(bold: bool = False) -> str | None:
    """DejaVu Sans, the font matplotlib draws with (from its package data, not imported)."""
    spec = importlib.util.find_spec("matplotlib")
    if spec is None or not spec.submodule_search_locations:
        return None
    name = "DejaVuSans-Bold.ttf" if bold else "DejaVuSans.ttf"
    path = Path(list(spec.submodule_search_locations)[0]) / "mpl-data/fonts/ttf" / name
    return str(path) if path.is_file() else None


def rgba(color: Color, alpha: float = 1.0) -> tuple[int, int, int, int]:
    """``color`` (``#rrggbb``, a name Pillow knows, or a tuple) with ``alpha`` in 0..1."""
    if isinstance(color, tuple):
        rgb = color[:3]
        a = color[3] if len(color) == 4 else 255
    else:
        from PIL import ImageColor

        c = ImageColor.getrgb(color)
        rgb, a = c[:3], (c[3] if len(c) == 4 else 255)
    return (int(rgb[0]), int(rgb[1]), int(rgb[2]), int(round(a * alpha)))


def dash_pattern(style: Any, width: float) -> tuple[float, ...] | None:
    """The on/off lengths [pt] of a matplotlib line style drawn ``width`` [pt] wide (None:
    solid): ``"-"``, ``"--"``, ``":"``, ``"-."`` or ``(offset, (on, off, ...))``, in line
    widths, scaled by the width as matplotlib does (``lines.scale_dashes``)."""
    if style in (None, "-", "solid", ""):
        return None
    base = _DASHES[style] if isinstance(style, str) else tuple(float(v) for v in style[1])
    return tuple(v * width for v in base)


def _drawn_dashes(dashes: tuple[float, ...], px: float) -> np.ndarray:
    """The on/off lengths [drawn px] to give Pillow for ``dashes`` [pt] (``px`` drawn px
    per pt): Pillow's line covers both its end pixels, one more than its length, so each
    dash is given 1 px shorter (at most half of it) and the gap after it 1 px longer."""
    p = np.asarray(dashes, dtype=float) * px
    n = len(p) // 2 * 2
    trim = np.minimum(1.0, 0.5 * p[0:n:2])
    p[0:n:2] -= trim
    p[1:n:2] += trim
    return p


class Canvas:
    """An image ``width`` × ``height`` [in] at ``dpi``, drawn ``scale`` times larger.

    Args:
        width, height: the figure's size [in].
        dpi: its resolution [px per inch].
        scale: the supersampling factor (each output pixel is the mean of scale² drawn);
            :meth:`layer` draws parts of the image at a higher one.
    """

    def __init__(self, width: float, height: float, dpi: int = 100, scale: int = 1) -> None:
        from PIL import Image, ImageDraw

        self.dpi, self.s = dpi, scale
        self.width, self.height = max(1, round(width * dpi)), max(1, round(height * dpi))
        self.img = Image.new("RGB", (self.width * scale, self.height * scale), "white")
        self.draw = ImageDraw.Draw(self.img, "RGBA")
        self.ox, self.oy = 0.0, 0.0  # where this image's origin is in the figure [px]
        self._fonts: dict[tuple[float, int], Any] = {}
        self._path = font_path()

    # ------------------------------------------------------------------ units and fonts

    def pt(self, v: float) -> float:
        """``v`` points in figure pixels."""
        return v * self.dpi / 72.0

    def _xy(self, x: float, y: float) -> tuple[float, float]:
        return (x - self.ox) * self.s, (y - self.oy) * self.s

    def font(self, size: float) -> Any:
        """DejaVu Sans at ``size`` [pt], drawn at the supersampled size."""
        f = self._fonts.get((size, self.s))
        if f is None:
            from PIL import ImageFont

            px = self.pt(size) * self.s
            f = (ImageFont.truetype(self._path, px) if self._path
                 else ImageFont.load_default(px))
            self._fonts[size, self.s] = f
        return f

    def _key(self, size: float) -> tuple[str | None, float]:
        return self._path, self.pt(size) * self.s

    def text_width(self, text: str, size: float) -> float:
        """Width [px] of the widest line of ``text`` at ``size`` [pt]."""
        key = (*self._key(size), text)
        w = _WIDTHS.get(key)
        if w is None:
            f = self.font(size)
            w = _remember(_WIDTHS, key, max(float(f.getlength(ln)) for ln in text.split("\n")))
        return w / self.s

    def _lp(self, size: float) -> tuple[float, float]:
        """Ascent and descent [drawn px] of "lp" at ``size`` [pt]."""
        key = self._key(size)
        m = _METRICS.get(key)
        if m is None:
            box = self.font(size).getbbox("lp", anchor="ls")
            m = _remember(_METRICS, key, (-float(box[1]), float(box[3])))
        return m

    def line_height(self, size: float) -> float:
        """Height [px] of a line of text at ``size`` [pt] (ascent to descent, as
        matplotlib measures a line: the extent of "lp")."""
        asc, desc = self._lp(size)
        return (asc + desc) / self.s

    def line_step(self, size: float) -> float:
        """The distance [px] between the baselines of two lines of text at ``size`` [pt]:
        1.2 line heights (matplotlib's line spacing)."""
        return 1.2 * self.line_height(size)

    def text_height(self, text: str, size: float) -> float:
        """Height [px] of ``text``, as matplotlib measures it: its lines :meth:`line_step`
        apart, and a descent more when there are several."""
        if not text:
            return 0.0
        n = text.count("\n")
        descent = self._lp(size)[1] / self.s
        return self.line_height(size) + n * self.line_step(size) + (descent if n else 0.0)

    # ------------------------------------------------------------------ text

    def text(self, x: float, y: float, text: str, size: float, color: Color = "black",
             anchor: str = "la", rotate: bool = False) -> None:
        """``text`` at ``(x, y)`` [px] (rounded to the drawn pixel), Pillow's ``anchor``
        (e.g. ``"mm"``, ``"ra"``; lines of several are stacked :meth:`line_step` apart,
        placed as ``anchor`` says); ``rotate``: one line turned 90° counter-clockwise
        (``anchor`` then on the turned text's box: ``"rm"``, its right edge and middle)."""
        if not text:
            return
        ink = rgba(color)[:3]
        if rotate:
            mask, w, h = self._turned(text, size)
            cx, cy = self._xy(x, y)
            hx = {"l": 0.0, "m": w / 2, "r": float(w)}[anchor[0]]
            vy = {"a": 0.0, "t": 0.0, "m": h / 2, "s": float(h), "b": float(h), "d": float(h)}
            self._paste(ink, cx - hx, cy - vy[anchor[1]], mask)
            return
        lines = text.split("\n")
        step = self.line_step(size)
        v = anchor[1]
        y0 = y - (step * (len(lines) - 1) if v in "sdb" else
                  step * (len(lines) - 1) / 2 if v == "m" else 0.0)
        for i, ln in enumerate(lines):
            if not ln:
                continue
            mask, left, top = self._mask(ln, size, anchor)
            cx, cy = self._xy(x, y0 + i * step)
            if math.isfinite(cx) and math.isfinite(cy):
                self._paste(ink, round(cx) + left, round(cy) + top, mask)

    def _paste(self, ink: tuple[int, ...], x: float, y: float, mask: Any) -> None:
        """``mask`` pasted in ``ink`` with its top left at ``(x, y)`` [drawn px] (rounded),
        unless it falls outside the image (or its place is not finite)."""
        if not (math.isfinite(x) and math.isfinite(y)):
            return
        w, h = mask.size
        if x + w <= 0 or y + h <= 0 or x >= self.img.width or y >= self.img.height:
            return
        self.img.paste(ink, (round(x), round(y)), mask)

    def _mask(self, line: str, size: float, anchor: str) -> tuple[Any, int, int]:
        """The coverage of one line of text (an "L" image) and its offset from the anchor
        point [drawn px], rendered once per process."""
        key = (*self._key(size), line, anchor)
        hit = _MASKS.get(key)
        if hit is None:
            from PIL import Image, ImageDraw

            f = self.font(size)
            left, top, right, bottom = f.getbbox(line, anchor=anchor)
            mask = Image.new("L", (max(1, right - left), max(1, bottom - top)), 0)
            ImageDraw.Draw(mask).text((-left, -top), line, fill=255, font=f, anchor=anchor)
            hit = _remember(_MASKS, key, (mask, int(left), int(top)))
        return hit

    def _turned(self, line: str, size: float) -> tuple[Any, int, int]:
        """The coverage of one line of text turned 90° counter-clockwise, its box the
        line's advance × the "lp" height, and that box's width and height [drawn px]."""
        key = (*self._key(size), line, "turned")
        hit = _MASKS.get(key)
        if hit is None:
            from PIL import Image, ImageDraw

            f = self.font(size)
            asc, desc = self._lp(size)
            w = int(math.ceil(f.getlength(line))) + 2
            h = int(math.ceil(asc + desc)) + 2
            mask = Image.new("L", (w, h), 0)
            ImageDraw.Draw(mask).text((1, 1 + asc), line, fill=255, font=f, anchor="ls")
            mask = mask.transpose(Image.Transpose.ROTATE_90)  # now h wide, w high
            hit = _remember(_MASKS, key, (mask, h, w))
        return hit

    # ------------------------------------------------------------------ shapes

    def rect(self, x0: float, y0: float, x1: float, y1: float, fill: Color | None = None,
             edge: Color | None = None, width: float = 0.8) -> None:
        """A box [px] filled (``fill``, with its alpha) and/or framed ``width`` [pt]."""
        if not all(math.isfinite(v) for v in (x0, y0, x1, y1)):
            return
        w = max(1, round(self.pt(width) * self.s))
        a, b, c, d = self._bounded(*self._xy(min(x0, x1), min(y0, y1)),
                                   *self._xy(max(x0, x1), max(y0, y1)), pad=2 * w)
        if c < a or d < b:
            return
        if fill is not None:
            self.draw.rectangle([a, b, c, d], fill=rgba(fill))
        if edge is not None:  # four strips centred on the edges
            lo, hi = w // 2, w - w // 2 - 1
            ink = rgba(edge)
            L, T, R, B = round(a), round(b), round(c), round(d)
            for box in ((L - lo, T - lo, R + hi, T + hi), (L - lo, B - lo, R + hi, B + hi),
                        (L - lo, T - lo, L + hi, B + hi), (R - lo, T - lo, R + hi, B + hi)):
                self.draw.rectangle(box, fill=ink)

    def _bounded(self, a: float, b: float, c: float, d: float, pad: float
                 ) -> tuple[float, float, float, float]:
        """The box ``a, b .. c, d`` [drawn px] cut to the image and ``pad`` around it (the
        part that shows; empty, ``c < a`` or ``d < b``, when none does)."""
        w, h = self.img.size
        return (max(a, -pad), max(b, -pad), min(c, w + pad), min(d, h + pad))

    def _shows(self, pts: Sequence[tuple[float, float]], pad: float) -> bool:
        """Whether the points [drawn px] are finite and their box meets the image."""
        xs, ys = [p[0] for p in pts], [p[1] for p in pts]
        if not all(math.isfinite(v) for v in (*xs, *ys)):
            return False
        a, b, c, d = self._bounded(min(xs), min(ys), max(xs), max(ys), pad)
        return a <= c and b <= d

    def polygon(self, xy: Sequence[tuple[float, float]], fill: Color | None,
                edge: Color | None = None, width: float = 0.0) -> None:
        """A filled polygon [px], framed ``width`` [pt] in ``edge`` if given (nothing when
        it lies off the image, or a point is not finite)."""
        pts = [self._xy(x, y) for x, y in xy]
        if not self._shows(pts, 16.0):
            return
        w = max(1, round(self.pt(width) * self.s)) if edge is not None and width > 0 else 0
        self.draw.polygon(pts, fill=None if fill is None else rgba(fill),
                          outline=None if not w else rgba(edge or "black"), width=w)

    def marker(self, kind: str, x: float, y: float, size: float, face: Color = "black",
               edge: Color | None = None, width: float = 1.0) -> None:
        """A marker of matplotlib's ``markersize`` ``size`` [pt] at ``(x, y)`` [px]:
        ``"v"``/``"^"`` (triangles), ``"x"``, ``"tickdown"`` (a short line down), ``"o"``."""
        r = self.pt(size) / 2
        if kind in ("v", "^"):
            sgn = 1.0 if kind == "v" else -1.0
            self.polygon([(x, y + sgn * r), (x - r, y - sgn * r), (x + r, y - sgn * r)],
                         fill=face, edge=edge, width=width)
        elif kind == "x":
            for dx in (r, -r):
                self.segments([np.array([[x - dx, y - r], [x + dx, y + r]])], face, width)
        elif kind == "tickdown":
            self.segments([np.array([[x, y], [x, y + 2 * r]])], face, width)
        elif kind == "o":
            a, b = self._xy(x - r, y - r)
            c, d = self._xy(x + r, y + r)
            if not self._shows([(a, b), (c, d)], 16.0):
                return
            w = max(1, round(self.pt(width) * self.s))
            self.draw.ellipse([a, b, c, d], fill=rgba(face),
                              outline=None if edge is None else rgba(edge), width=w)
        else:
            raise ValueError(f"unknown marker {kind!r}")

    # ------------------------------------------------------------------ lines

    def segments(self, parts: Sequence[np.ndarray], color: Color, width: float,
                 dashes: tuple[float, ...] | None = None, round_joints: bool = True) -> None:
        """Polylines [px], each an (N, 2) array, ``width`` [pt] wide, dashed by the on/off
        lengths ``dashes`` [pt] (the pattern carried on along each polyline); broken where
        a point is not finite, cut where they leave the image."""
        self._segments(parts, color, width, dashes, round_joints, checked=False)

    def _segments(self, parts: Sequence[np.ndarray], color: Color, width: float,
                  dashes: tuple[float, ...] | None, round_joints: bool, checked: bool
                  ) -> None:
        """:meth:`segments`; ``checked``: the parts are known finite and on the image."""
        w = max(1, round(self.pt(width) * self.s))
        fill = rgba(color)
        # Pillow rounds the joints in Python (a pie slice per vertex): only for few points
        joint = "curve" if round_joints and w > 2 else None
        pattern = None if dashes is None else _drawn_dashes(dashes, self.pt(1.0) * self.s)
        iw, ih = self.img.size
        pad = 2.0 * w + 2.0
        box = (-pad, -pad, iw + pad, ih + pad)  # the image, where the lines show
        for part in parts:
            drawn = (np.asarray(part, dtype=float) - (self.ox, self.oy)) * self.s
            if len(drawn) < 2:
                continue
            if checked or _inside(drawn, box):
                self._line(drawn, fill, w, joint, pattern)
                continue
            for piece in paths.finite_runs(drawn):
                for q in paths.clip(piece, box):
                    self._line(q, fill, w, joint, pattern)

    def _line(self, q: np.ndarray, fill: tuple[int, int, int, int], w: int,
              joint: str | None, pattern: np.ndarray | None) -> None:
        """One polyline [drawn px, finite, on the image]."""
        if len(q) < 2:
            return
        if pattern is None:
            self.draw.line(q.ravel().tolist(), fill=fill, width=w,
                           joint=joint if len(q) <= _ROUND_MAX else None)
            return
        for piece in paths.dash(q, pattern):
            self.draw.line(piece.ravel().tolist(), fill=fill, width=w, joint=None)

    def polyline(self, x: np.ndarray, y: np.ndarray, color: Color, width: float,
                 dashes: tuple[float, ...] | None = None,
                 clip: tuple[float, float, float, float] | None = None) -> None:
        """The curve through ``(x[i], y[i])`` [px] (NaN breaks it), clipped to ``clip``
        (x0, y0, x1, y1 [px]; the line ends where it leaves the box) and thinned to at most
        four points per drawn pixel column."""
        pad = self.pt(width) * 2 + 2  # the image's edges: a line leaving it is cut beyond
        x0, y0, x1, y1 = self.clip_box()
        box = (x0 - pad, y0 - pad, x1 + pad, y1 + pad)
        if clip is not None:
            box = (max(box[0], clip[0]), max(box[1], clip[1]), min(box[2], clip[2]),
                   min(box[3], clip[3]))
            if not (box[0] <= box[2] and box[1] <= box[3]):
                return
        pts = np.column_stack([np.asarray(x, dtype=float), np.asarray(y, dtype=float)])
        parts = [paths.thin(c, self.s) for piece in paths.finite_runs(pts)
                 for c in paths.clip(piece, box)]
        self._segments(parts, color, width, dashes, True, checked=True)

    def clip_box(self) -> tuple[float, float, float, float]:
        """This image's extent in the figure [px]."""
        w, h = self.img.size
        return self.ox, self.oy, self.ox + w / self.s, self.oy + h / self.s

    def _child(self, img: Any, scale: int, ox: float, oy: float) -> Canvas:
        from PIL import ImageDraw

        sub = Canvas.__new__(Canvas)
        sub.dpi, sub.s, sub.width, sub.height = self.dpi, scale, self.width, self.height
        sub.img, sub.draw = img, ImageDraw.Draw(img, "RGBA")
        sub.ox, sub.oy = ox, oy
        sub._fonts, sub._path = self._fonts, self._path
        return sub

    def _box(self, x0: float, y0: float, x1: float, y1: float
             ) -> tuple[int, int, int, int] | None:
        """The drawn pixels covering ``x0, y0 .. x1, y1`` [px] cut to the image; None when
        the box is empty, not finite or off the image."""
        v = [(x0 - self.ox) * self.s, (y0 - self.oy) * self.s,
             (x1 - self.ox) * self.s, (y1 - self.oy) * self.s]
        if not all(math.isfinite(t) for t in v):
            return None
        w, h = self.img.size
        a, b = max(0, math.floor(min(v[0], v[2]))), max(0, math.floor(min(v[1], v[3])))
        c, d = min(w, math.ceil(max(v[0], v[2]))), min(h, math.ceil(max(v[1], v[3])))
        return (a, b, c, d) if c > a and d > b else None

    def _scratch(self, scale: int) -> Canvas:
        """A canvas of one drawn pixel outside this image: what is drawn on it is lost."""
        from PIL import Image

        return self._child(Image.new("RGB", (1, 1), "white"), scale, -1e9, -1e9)

    @contextlib.contextmanager
    def clipped(self, x0: float, y0: float, x1: float, y1: float) -> Iterator[Canvas]:
        """A canvas on the box ``x0, y0 .. x1, y1`` [px] of this one: what is drawn on it
        is clipped to the box (and the image; put back when the block ends)."""
        box = self._box(x0, y0, x1, y1)
        if box is None:
            yield self._scratch(self.s)
            return
        a, b, c, d = box
        sub = self._child(self.img.crop((a, b, c, d)), self.s, self.ox + a / self.s,
                          self.oy + b / self.s)
        yield sub
        self.img.paste(sub.img, (a, b))

    @contextlib.contextmanager
    def layer(self, x0: float, y0: float, x1: float, y1: float,
              scale: int) -> Iterator[Canvas]:
        """A white canvas on the box ``x0, y0 .. x1, y1`` [px] drawn ``scale`` times this
        one's resolution (a multiple of it), reduced and put over the box when the block
        ends: lines and shapes drawn on it are smooth; text drawn here directly is sharp
        (FreeType smooths it at its size, as matplotlib does). Only the part of the box on
        the image is drawn (nothing when the box is empty or off the image)."""
        from PIL import Image

        if scale % self.s:
            raise ValueError(f"a layer's scale {scale} is not a multiple of {self.s}")
        k = scale // self.s
        box = self._box(x0, y0, x1, y1)
        if box is None:
            yield self._scratch(scale)
            return
        a, b, c, d = box
        img = Image.new("RGB", ((c - a) * k, (d - b) * k), "white")
        sub = self._child(img, scale, self.ox + a / self.s, self.oy + b / self.s)
        yield sub
        self.img.paste(img.reduce(k) if k > 1 else img, (a, b))

    # ------------------------------------------------------------------ output

    def png(self, compress_level: int = 1) -> bytes:
        """The image reduced to its size, as PNG bytes (zlib ``compress_level``)."""
        img = self.img.reduce(self.s) if self.s > 1 else self.img
        return encode_png(np.asarray(img), compress_level)


def _inside(q: np.ndarray, box: tuple[float, float, float, float]) -> bool:
    """Whether the points ``q`` (N, 2) are finite and inside ``box`` (x0, y0, x1, y1)."""
    if len(q) <= 4:  # a tick or a grid line: in Python (NaN compares false)
        v = q.ravel().tolist()
        return (all(box[0] <= x <= box[2] for x in v[0::2])
                and all(box[1] <= y <= box[3] for y in v[1::2]))
    lo, hi = q.min(axis=0).tolist(), q.max(axis=0).tolist()
    return lo[0] >= box[0] and lo[1] >= box[1] and hi[0] <= box[2] and hi[1] <= box[3]


def encode_png(rgb: np.ndarray, compress_level: int = 1) -> bytes:
    """An (H, W, 3) uint8 image as PNG bytes: 8-bit RGB, every row unfiltered, zlib at
    ``compress_level``. Pillow's encoder tries the five PNG filters on every row, which
    costs twice the compression for a figure (mostly white: unfiltered rows compress
    about as well)."""
    h, w, _ = rgb.shape
    raw = np.zeros((h, 1 + 3 * w), dtype=np.uint8)  # a 0 byte (no filter) ahead of each row
    raw[:, 1:] = rgb.reshape(h, 3 * w)

    def chunk(kind: bytes, data: bytes) -> bytes:
        return (struct.pack(">I", len(data)) + kind + data
                + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF))

    header = struct.pack(">IIBBBBB", w, h, 8, 2, 0, 0, 0)
    return (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", header)
            + chunk(b"IDAT", zlib.compress(raw.tobytes(), compress_level))
            + chunk(b"IEND", b""))
