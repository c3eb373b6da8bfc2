"""arm3dof's own renderer on figures whose texts leave the axes little or no room (many
joints, long joint names, many runs in the legend) and on boxes that are empty, inverted,
off the image or not finite: every axes keeps a size, every primitive draws or skips, the
figure set is written."""

from __future__ import annotations

import dataclasses
import io
import math

import numpy as np
import pytest
from PIL import Image

from arm3dof.simulate.result import SimResult
from arm3dof.viz import plots
from arm3dof.viz.plots.content import MIN_AXES
from arm3dof.viz.plots.raster import draw_png, layout
from arm3dof.viz.plots.rasterspec import overview_spec, per_joint_spec
from arm3dof.viz.raster.canvas import Canvas
from test_plots import make_result


def _named(res: SimResult, length: int) -> SimResult:
    """``res`` with joint names ``length`` characters long (distinct)."""
    names = tuple((f"j{j}_" + "x" * length)[:length] for j in range(res.q.shape[-1]))
    return dataclasses.replace(res, joint_names=names)


def _runs(n_joints: int, name_len: int | None, n_runs: int, T: int = 41
          ) -> dict[str, SimResult]:
    base = make_result("SMC", n_joints, T=T, h=0.25)
    base = base if name_len is None else _named(base, name_len)
    return {f"run {i:02d} of a longish label": base for i in range(n_runs)}


def _specs(runs: dict[str, SimResult]):
    kw = {"run_index": 0, "zoom": "auto", "disturbance_window": (1.0, 2.0)}
    yield per_joint_spec(runs, "positions", **kw)
    yield per_joint_spec(runs, "torques", **kw)
    yield overview_spec(runs, **kw)


def _check_layout(spec) -> None:
    lay = layout(spec)
    for pl in lay.axes:
        f = pl.frame
        assert all(math.isfinite(v) for v in (f.x0, f.y0, f.x1, f.y1))
        assert f.width >= MIN_AXES - 1e-9 and f.height >= MIN_AXES - 1e-9, (f, pl.spec.title)
        lo, hi = f.ylim
        assert hi > lo and all(lo - 1e-9 * (hi - lo) <= v <= hi + 1e-9 * (hi - lo)
                               for v in pl.yticks.values)


def _renamed(spec, length: int):
    """``spec`` with its joints' names (the titles naming them) ``length`` characters long
    (what the names change in a figure: the titles they are written in)."""
    def title(t: str) -> str:
        if not t.startswith("joint"):
            return t
        name, _, rest = t.partition(" ")
        new = (f"j{name[5:]}_" + "x" * length)[:length]
        return f"{new} {rest}" if rest else new

    rows = [[dataclasses.replace(p, title=title(p.title)) for p in row] for row in spec.rows]
    return dataclasses.replace(spec, rows=rows)


# joint counts 1..30 × joint names 1..80 characters × 1..100 runs
JOINTS = (1, 2, 3, 4, 5, 6, 7, 9, 12, 16, 20, 24, 28, 30)
NAMES = (1, 10, 24, 32, 40, 60, 80)
RUNS = (1, 4, 100)


@pytest.mark.parametrize("n_joints", JOINTS)
def test_every_axes_keeps_a_size(n_joints: int):
    for n_runs in RUNS:
        for spec in _specs(_runs(n_joints, None, n_runs)):
            for name_len in NAMES:
                _check_layout(_renamed(spec, name_len))


@pytest.mark.parametrize(("n_joints", "name_len", "n_runs"), [
    (7, 32, 1), (28, 4, 1), (1, 40, 1), (3, 60, 1), (3, 5, 100), (30, 80, 3)])
def test_figures_with_no_room_are_drawn(n_joints: int, name_len: int, n_runs: int):
    for spec in _specs(_runs(n_joints, name_len, n_runs)):
        img = Image.open(io.BytesIO(draw_png(spec)))
        assert img.size == (round(100 * spec.width), round(100 * spec.height))


def test_no_room_as_matplotlib_places_it():
    """The matplotlib figures' layout keeps the same least size, in the same places."""
    runs = _runs(28, 4, 1)
    fig = plots.plot_overview(runs, zoom="auto", disturbance_window=None)
    fig.canvas.draw()
    lay = layout(overview_spec(runs, run_index=0, zoom="auto", disturbance_window=None))
    H = fig.bbox.height
    for k, (ax, pl) in enumerate(zip(fig.axes, lay.axes, strict=True)):
        b, f = ax.get_window_extent(), pl.frame
        assert b.width == pytest.approx(MIN_AXES, abs=0.01) and f.width == MIN_AXES
        assert abs((H - b.y1) - f.y0) < 3 and abs(b.height - f.height) < 3
        # the titles' widths (two renderers) set the columns' gaps: ~1 px apart per column
        assert abs(b.x0 - f.x0) < 3 + 1.5 * (k % 28)


def test_the_set_is_written_when_there_is_no_room(tmp_path):
    runs = {**_runs(7, 32, 1, T=201), **{f"extra {i}": make_result("PID", 7) for i in range(3)}}
    paths = plots.write_figure_set(runs, tmp_path / "a")
    assert [p.name for p in paths] == ["positions.png", "torques.png", "velocities.png",
                                       "errors.png", "sliding.png", "overview.png"]
    again = plots.write_figure_set(runs, tmp_path / "b")
    assert [p.read_bytes() for p in paths] == [p.read_bytes() for p in again]


# ----------------------------------------------------------------------------- primitives

BAD_BOXES = [(10, 10, 10, 10), (10, 10, 5, 5), (30, 5, 10, 25), (-50, -50, -10, -10),
             (500, 500, 900, 900), (-1e300, -1e300, 1e300, 1e300), (np.nan, 0, 10, 10),
             (0, 0, np.inf, 10), (-1e20, 5, -1e19, 10), (1e19, 1e19, 1e20, 1e20)]
BAD_POINTS = [(1e300, 5.0), (-1e300, -1e300), (np.nan, 5.0), (5.0, np.inf), (1e19, 1e19),
              (-3e9, 20.0)]


@pytest.mark.parametrize("scale", [1, 3])
def test_primitives_draw_or_skip_degenerate_boxes(scale: int):
    c = Canvas(0.4, 0.3, 100, scale)  # 40 × 30 px
    for box in BAD_BOXES:
        with c.layer(*box, 3 * scale) as a:
            a.rect(*box, fill="red", edge="black")
            a.polyline(np.array([box[0], box[2]]), np.array([box[1], box[3]]), "blue", 1.0,
                       (3.7, 1.6))
            a.text(box[0], box[1], "label", 10.0)
        with c.clipped(*box) as a:
            a.rect(*box, fill="red")
            a.marker("o", box[0], box[1], 5.0)
        c.rect(*box, fill="green", edge="black", width=2.0)
    for x, y in BAD_POINTS:
        c.text(x, y, "far away", 10.0)
        c.text(x, y, "turned", 10.0, anchor="rm", rotate=True)
        for kind in ("v", "^", "x", "tickdown", "o"):
            c.marker(kind, x, y, 6.0, face="red", edge="black")
        c.segments([np.array([[x, y], [10.0, 10.0], [y, x]])], "black", 1.0, (1.0, 1.65))
        c.polyline(np.array([x, 10.0, 20.0]), np.array([y, 10.0, 15.0]), "red", 1.5,
                   clip=(0.0, 0.0, 40.0, 30.0))
    img = np.asarray(Image.open(io.BytesIO(c.png())).convert("RGB"))
    assert img.shape == (30, 40, 3)


def test_a_layer_on_the_image_draws_as_before():
    """Cutting a layer to the image changes no pixel of what shows."""
    out = []
    for box in ((-20.0, -20.0, 60.0, 50.0), (0.0, 0.0, 40.0, 30.0)):
        c = Canvas(0.4, 0.3, 100)
        with c.layer(*box, 3) as a:
            a.polyline(np.array([-5.0, 20.0, 45.0]), np.array([-5.0, 25.0, 3.0]), "blue", 1.5)
            a.marker("v", 39.0, 2.0, 6.0, face="red", edge="black")
        out.append(np.asarray(Image.open(io.BytesIO(c.png()))))
    assert np.array_equal(out[0], out[1])


# ----------------------------------------------------------------------------- dashes


@pytest.mark.parametrize("style", ["--", ":", "-.", (0, (6.0, 1.6, 1.4, 1.6)),
                                   (0, (1.3, 1.3))])
@pytest.mark.parametrize(("width", "scale"), [(0.8, 1), (1.6, 1), (1.6, 3), (2.0, 3)])
def test_dashes_are_as_long_as_matplotlibs(style, width: float, scale: int):
    """Each dash and gap of a horizontal line covers its length (matplotlib's pattern,
    scaled by the line width) to a third of a pixel, whether drawn at the image's
    resolution (a legend) or supersampled (an axes)."""
    from arm3dof.viz.raster.canvas import dash_pattern

    base = {"--": (3.7, 1.6), ":": (1.0, 1.65), "-.": (6.4, 1.6, 1.0, 1.6)}
    pattern = dash_pattern(style, width)
    expect = [v * width for v in (base[style] if isinstance(style, str) else style[1])]
    assert pattern == pytest.approx(expect)
    c = Canvas(3.0, 0.2, 100, scale)
    c.segments([np.array([[0.0, 10.0], [300.0, 10.0]])], "black", width, pattern,
               round_joints=False)
    ink = 1.0 - np.asarray(Image.open(io.BytesIO(c.png())).convert("L"), float) / 255.0
    cover = ink.sum(axis=0) / ink.sum(axis=0).max()  # per column, 1 where fully inked
    px = 100 / 72.0
    period = sum(pattern) * px
    periods = int(250 // period)
    on = sum(pattern[0::2]) * px * periods
    drawn = cover[:int(round(periods * period))].sum()
    # each dash to within a third of a pixel on average, half at scale 1 (Pillow's line
    # covers a pixel more than its length: a dash 1 px longer, if not made up for)
    ndash = periods * len(pattern[0::2])
    assert abs(drawn - on) / ndash < (0.55 if scale == 1 else 0.34), (drawn, on, ndash)
