"""The sweep's box plots, drawn with Pillow: the same boxes as matplotlib's boxplot (its
boxplot_stats), the same tick steps as its MaxNLocator, points and notes where a box needs
more values, a PNG of the figure's size, and no matplotlib imported to draw it."""

from __future__ import annotations

import io
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from arm3dof.studies.sweep.boxplot import _linear_ticks, box_stats, draw_png, panels
from arm3dof.studies.sweep.summary import BOX_METRICS, boxplots


def _samples(rng: np.random.Generator) -> list[np.ndarray]:
    return [rng.normal(size=7), rng.lognormal(size=1000), rng.exponential(size=50),
            np.round(rng.normal(size=200), 1), np.r_[np.ones(20), 5.0, -3.0],
            np.full(9, 2.5), rng.standard_cauchy(size=333)]


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_boxes_are_matplotlibs(seed: int):
    from matplotlib.cbook import boxplot_stats

    for x in _samples(np.random.default_rng(seed)):
        (want,) = boxplot_stats(x, whis=1.5)
        got = box_stats(x)
        for key in ("q1", "med", "q3", "whislo", "whishi"):
            assert getattr(got, "median" if key == "med" else key) == want[key], key
        assert np.array_equal(np.sort(got.fliers), np.sort(want["fliers"]))


@pytest.mark.parametrize(("lo", "hi"), [(-0.5, 10.4), (-11.6, 243.5), (-2.1, 46.6),
                                        (0.0012, 0.0031), (-3.0, 3.0), (97.0, 103.0),
                                        (0.45, 0.55)])
def test_tick_steps_are_maxnlocators(lo: float, hi: float):
    from matplotlib.ticker import MaxNLocator

    ticks, _ = _linear_ticks(lo, hi, 9)
    want = [v for v in MaxNLocator(nbins=9, steps=[1, 2, 2.5, 5, 10]).tick_values(lo, hi)
            if lo - 1e-12 <= v <= hi + 1e-12]
    assert ticks == pytest.approx(want)


def _columns() -> dict[str, dict[str, np.ndarray]]:
    one = {k: np.array([0.5]) for k in BOX_METRICS} | {"failed": np.array([False])}
    none = {k: np.array([np.nan]) for k in BOX_METRICS} | {"failed": np.array([True])}
    many = {k: np.linspace(0.1, 1.0, 9) for k in BOX_METRICS} | {"failed": np.zeros(9, bool)}
    return {"a": one, "b": none, "c": many}


def test_few_values_are_points_and_none_a_note():
    items = panels(_columns(), BOX_METRICS, {k: k for k in BOX_METRICS},
                   ["A", "B", "C"], ["#111111", "#222222", "#333333"])
    assert len(items) == len(BOX_METRICS)
    for p in items:
        assert p.points == [(1.0, 0.5, "#111111")]
        assert [text for *_, text in p.labels] == ["0.5"]
        assert p.empty == [2.0]
        (box,) = p.boxes
        assert box.position == 3.0 and box.median == pytest.approx(0.55)
        assert box.whislo == pytest.approx(0.1) and box.whishi == pytest.approx(1.0)


def test_boxplots_write_a_png_of_the_figures_size(tmp_path: Path):
    from PIL import Image

    path = boxplots(_columns(), tmp_path / "box.png", "few")
    with Image.open(path) as img:
        assert img.format == "PNG" and img.size == (round(3.2 * len(BOX_METRICS) * 100), 390)
        assert np.unique(np.asarray(img.convert("L"))).size > 10  # something is drawn
    data = path.read_bytes()
    assert boxplots(_columns(), tmp_path / "again.png", "few").read_bytes() == data
    empty = {"a": {k: np.array([]) for k in BOX_METRICS} | {"failed": np.array([], bool)}}
    assert draw_png(panels(empty, BOX_METRICS, {k: k for k in BOX_METRICS}, ["A"],
                           ["#999999"]), "nothing").startswith(b"\x89PNG")
    assert Image.open(io.BytesIO(data)).size[1] == 390


def test_drawing_them_does_not_import_matplotlib(tmp_path: Path):
    code = ("import sys, numpy as np; from pathlib import Path\n"
            "from arm3dof.studies.sweep.summary import BOX_METRICS, boxplots\n"
            "cols = {'a': {k: np.linspace(0.1, 1, 50) for k in BOX_METRICS}"
            " | {'failed': np.zeros(50, bool)}}\n"
            f"boxplots(cols, Path({str(tmp_path / 'b.png')!r}), 't')\n"
            "assert 'matplotlib' not in sys.modules, 'matplotlib was imported'\n")
    subprocess.run([sys.executable, "-c", code], check=True)
