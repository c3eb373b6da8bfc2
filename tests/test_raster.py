"""The figure set's files drawn by arm3dof's own renderer (arm3dof.viz.raster and
arm3dof.viz.plots.raster): the same content as the matplotlib figures (limits, ticks, zoom,
inset, marks, titles, legend), PNGs that show it, the same bytes for the same inputs, and
no matplotlib imported on the way."""

from __future__ import annotations

import dataclasses
import io
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from arm3dof.model.perturbations import Pulse
from arm3dof.viz import plots
from arm3dof.viz.plots.marks import inset_of
from arm3dof.viz.plots.raster import draw_png, layout
from arm3dof.viz.plots.rasterspec import overview_spec, per_joint_spec
from arm3dof.viz.plots.style import BAND, DISTURBANCE, LIMIT
from arm3dof.viz.raster.canvas import encode_png
from arm3dof.viz.raster.paths import clip, dash, thin
from arm3dof.viz.raster.ticks import linear_ticks
from test_plots import make_result, three

MPL = {"positions": plots.plot_positions, "torques": plots.plot_torques,
       "velocities": plots.plot_velocities, "errors": plots.plot_errors,
       "sliding": plots.plot_sliding}


def _runs(case: str) -> tuple[dict, dict]:
    """Runs and figure arguments: the thesis arm's three laws; seven joints with a
    diverged run, a torque limit and pulses; one run without zoom."""
    kw: dict = {"zoom": "auto", "disturbance_window": None}
    if case == "three":
        return three(), kw
    if case == "seven":
        runs = three(7)
        runs["PID"] = make_result("PID", 7, diverge_at=2.5)
        runs["SMC"] = dataclasses.replace(runs["SMC"], torque_limit=np.full(7, 20.0))
        kw["disturbance_window"] = [Pulse(start=2.0, end=2.5, joints=(1, 4)),
                                    Pulse(start=0.5, end=0.7)]
        return runs, kw
    if case == "six_limits":
        runs = three(6)
        runs["STSMC"] = dataclasses.replace(runs["STSMC"],
                                            torque_limit=np.array([20, 1e4, 8, 20, 20, 20.0]))
        kw["disturbance_window"] = (2.0, 2.5)
        return runs, kw
    if case == "scaled":  # offset texts and powers of ten on the y axes (item: room)
        r = make_result("SMC")
        return {"SMC": dataclasses.replace(r, u=r.u * 1e-3 + 12345.678, s=r.s * 1e-7,
                                           v=r.v * 1e12, e=r.e * 1e7)}, kw
    if case == "scaled_neg":
        r = make_result("STSMC", 7)
        return {"STSMC": dataclasses.replace(r, u=r.u * 1e-4 - 98765.4321, q=r.q * 1e12,
                                             s=r.s * 1e-12 + 0.37e-12)}, kw
    if case == "one_sample":  # t0 == t1: matplotlib widens the time limits
        return {"SMC": make_result("SMC", T=1)}, {"zoom": None, "disturbance_window": None}
    if case == "one_sample_zoomed":
        return {"SMC": make_result("SMC", T=1), "PID": make_result("PID", T=1)}, kw
    if case == "zoom_outside":  # the zoom shows no sample: the whole run's values
        return three(), {"zoom": (20.0, 30.0), "disturbance_window": (1.0, 1.5)}
    if case == "tiny_span":  # a span of 1e-11: the ticks measured are the ones drawn
        r = make_result("SMC")
        return {"SMC": dataclasses.replace(r, s=r.s * 7e-12 + 0.37 * 7e-12)}, {
            "zoom": None, "disturbance_window": None}
    if case == "tiny":  # values of 1e-290: matplotlib views them as -0.05 .. 0.05
        r = make_result("SMC")
        return {"SMC": dataclasses.replace(r, s=r.s * 1e-290, e=r.e * 1e-310)}, kw
    if case == "labels":  # hidden ("_"), a run named like a reference, two lines
        r = three()
        runs = {"_hidden": r["PID"], "reference model": r["SMC"], "a\nb": r["STSMC"],
                "2 % band": make_result("SMC", tau=0.5)}
        return runs, {"zoom": "auto", "disturbance_window": (1.0, 1.5)}
    assert case == "one_unzoomed"
    return {"SMC": make_result("SMC")}, {"zoom": None, "disturbance_window": (1.0, 1.5)}


def _shown(axis) -> tuple[list[float], list[str]]:
    lo, hi = sorted(axis.get_view_interval())
    tol = 1e-9 * max(1.0, hi - lo)
    ticks = [t for t in axis._update_ticks() if lo - tol <= t.get_loc() <= hi + tol]
    return [float(t.get_loc()) for t in ticks], [t.label1.get_text() for t in ticks]


def _pairs(case: str):
    runs, kw = _runs(case)
    for name, fn in MPL.items():
        if name == "sliding" and all(r.s is None for r in runs.values()):
            continue
        yield name, fn(runs, **kw), per_joint_spec(runs, name, run_index=0, **kw)
    yield "overview", plots.plot_overview(runs, **kw), overview_spec(runs, run_index=0, **kw)


# ----------------------------------------------------------------------------- agreement


@pytest.mark.parametrize("case", ["three", "seven", "six_limits", "one_unzoomed", "scaled",
                                  "scaled_neg", "one_sample", "one_sample_zoomed",
                                  "zoom_outside", "tiny", "tiny_span", "labels"])
def test_raster_figures_show_what_the_matplotlib_ones_show(case: str):
    for name, fig, spec in _pairs(case):
        fig.canvas.draw()
        lay = layout(spec)
        assert draw_png(spec).startswith(b"\x89PNG"), name  # and it draws
        assert (lay.canvas.width, lay.canvas.height) == tuple(
            round(v) for v in fig.bbox.size), name
        assert len(fig.axes) == len(lay.axes), name
        assert fig._suptitle.get_text() == spec.title
        assert [t.get_text() for t in fig.legends[0].get_texts()] == [
            e.label for e in spec.legend], name
        H = fig.bbox.height
        for ax, pl in zip(fig.axes, lay.axes, strict=True):
            f, content, what = pl.frame, pl.spec.content, (name, ax.get_title())
            assert np.allclose(ax.get_xlim(), f.xlim) and np.allclose(ax.get_ylim(), f.ylim)
            xv, xl = _shown(ax.xaxis)
            yv, yl = _shown(ax.yaxis)
            assert np.allclose(xv, pl.xticks.values) and xl == pl.xticks.labels, what
            assert np.allclose(yv, pl.yticks.values) and yl == pl.yticks.labels, what
            if not pl.spec.xlabels:
                assert not ax.xaxis.get_tick_params()["labelbottom"]
            assert ax.get_title() == pl.spec.title
            assert ax.get_ylabel() == pl.spec.ylabel and ax.get_xlabel() == pl.spec.xlabel
            ins = inset_of(ax)
            assert (ins is None) == (content.inset is None), what
            if ins is not None:
                assert np.allclose(ins.bounds, content.inset.bounds), what
                assert np.allclose(ins.ylim, content.inset.ylim), what
            # the marks: the same ones on the same axes
            assert len(ax.patches) == len(content.windows), what
            assert (len(ax.collections) - len(content.peaks) - bool(content.limits)
                    == (content.band is not None)), what
            assert [ln.get_label() for ln in ax.lines] == [c.label for c in content.curves]
            # the same place, to a few pixels (the fonts are measured by two renderers)
            b = ax.get_window_extent()
            assert abs(b.x0 - f.x0) < 3 and abs((H - b.y1) - f.y0) < 3, what
            assert abs(b.width - f.width) < 3 and abs(b.height - f.height) < 3, what


def _agree(ax, lo, hi, nbins, steps, rtol, atol=0.0):
    """matplotlib's default locator and formatter on ``ax`` (its y limits set) and
    :func:`linear_ticks` give the same ticks, labels and offset text; ours returned."""
    from matplotlib.ticker import MaxNLocator, ScalarFormatter

    ax.yaxis.set_major_locator(MaxNLocator(nbins=nbins, steps=steps))
    ax.yaxis.set_major_formatter(ScalarFormatter())
    values, labels = _shown(ax.yaxis)
    ours = linear_ticks(lo, hi, nbins, steps)
    assert labels == ours.labels, (lo, hi, nbins)
    assert np.allclose(values, ours.values, rtol=rtol, atol=atol), (lo, hi, nbins)
    assert ax.yaxis.get_major_formatter().get_offset() == ours.offset, (lo, hi, nbins)
    return ours


def test_ticks_as_matplotlibs_locator_and_formatter():
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure()
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    rng = np.random.default_rng(1)
    for i in range(400):
        centre = rng.choice([0.0, 1e-6, 1e-3, 1.0, 5.0, 1e3, 1e5, 1e7, 12345.6])
        span = 10 ** rng.uniform(-7, 7)
        lo = centre * rng.uniform(-2, 2) + rng.uniform(-1, 1) * span
        hi = lo + span * rng.uniform(0.01, 10)
        nbins = int(rng.integers(1, 10))
        steps = [1, 2, 2.5, 5, 10] if i % 2 else [1, 2, 5, 10]
        ax.set_ylim(lo, hi)
        _agree(ax, lo, hi, nbins, steps, rtol=1e-5, atol=1e-8)


def test_ticks_as_matplotlibs_from_1e_300_to_1e300():
    """Spans from 1e-300 to 1e300, around 0, near their size, or offset by up to 1e17
    spans (the offset text) or anywhere; some of no span at all (matplotlib widens them):
    the ticks inside the view and their labels are matplotlib's."""
    import warnings

    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure()
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    rng = np.random.default_rng(3)
    cases = [(-3.32e-15, 3.99e-15, 5), (1e-290, 3e-290, 5), (0.0, 0.0, 5), (7.0, 7.0, 4),
             (1e300, 1e300, 5), (-1e-300, 1e-300, 9), (12345.678, 12345.679, 5)]
    for i in range(600):
        span = 10 ** rng.uniform(-300, 300)
        centre = [0.0, span * 10 ** rng.uniform(0, 3), span * 10 ** rng.uniform(3, 17),
                  10 ** rng.uniform(-300, 300)][i % 4] * rng.choice([-1, 1])
        lo = centre + rng.uniform(-1, 1) * span
        hi = lo if i % 50 == 7 else lo + span * rng.uniform(0.01, 10)
        cases.append((lo, hi, int(rng.integers(1, 10))))
    for i, (lo, hi, nbins) in enumerate(cases):
        steps = [1, 2, 2.5, 5, 10] if i % 2 else [1, 2, 5, 10]
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # "identical low and high ylims"
            ax.set_ylim(lo, hi)
        ours = _agree(ax, lo, hi, nbins, steps, rtol=1e-9)
        vlo, vhi = ax.get_ylim()
        assert all(vlo - 1e-10 * (vhi - vlo) <= v <= vhi + 1e-10 * (vhi - vlo)
                   for v in ours.values), (lo, hi, nbins)


def test_the_legend_by_kind_not_by_label():
    """Runs first, then the references, then the marks, one entry per label, none for a
    label starting with "_" (both renderers: :func:`.content.legend_order`); a run named
    as a mark drawn before it ("2 % band") shares the mark's entry, as in matplotlib."""
    runs, kw = _runs("labels")
    spec = per_joint_spec(runs, "positions", run_index=0, **kw)
    labels = [e.label for e in spec.legend]
    assert labels == ["reference model", "a\nb", "reference", "disturbance", "2 % band"]
    assert [e.kind for e in spec.legend] == ["line", "line", "line", "patch", "patch"]
    fig = plots.plot_positions(runs, **kw)
    assert [t.get_text() for t in fig.legends[0].get_texts()] == labels


# ----------------------------------------------------------------------------- the PNGs


def _image(spec) -> np.ndarray:
    return np.asarray(Image.open(io.BytesIO(draw_png(spec))).convert("RGB")).astype(int)


def _rgb(color: str, alpha: float = 1.0) -> np.ndarray:
    c = np.array([int(color[i:i + 2], 16) for i in (1, 3, 5)], dtype=float)
    return np.round(alpha * c + (1 - alpha) * 255.0)


def _has(img: np.ndarray, box, color: np.ndarray, tol: float = 12.0) -> bool:
    x0, y0, x1, y1 = (int(round(v)) for v in box)
    part = img[max(y0, 0):y1, max(x0, 0):x1]
    return bool((np.abs(part - color).max(axis=-1) <= tol).any())


@pytest.mark.parametrize("case", ["three", "seven"])
def test_each_panel_shows_its_runs_in_their_colours(case: str):
    runs, kw = _runs(case)
    for name in ("positions", "torques", "errors"):
        spec = per_joint_spec(runs, name, run_index=0, **kw)
        img = _image(spec)
        for pl in layout(spec).axes:
            f = pl.frame
            for curve in pl.spec.content.runs:
                sel = (curve.x >= f.xlim[0]) & (curve.x <= f.xlim[1]) & np.isfinite(curve.y)
                if not sel.any():
                    continue
                assert _has(img, (f.x0, f.y0, f.x1, f.y1), _rgb(curve.color)), (
                    name, pl.spec.title, curve.label)


def test_marks_are_drawn():
    runs, kw = _runs("six_limits")
    spec = per_joint_spec(runs, "positions", run_index=0, **kw)
    img = _image(spec)
    for pl in layout(spec).axes:
        f, band = pl.frame, pl.spec.content.band
        assert band is not None
        x = float(f.tx(f.xlim[0] + 0.9 * (f.xlim[1] - f.xlim[0])))
        y0, y1 = float(f.ty(band.centre + band.half)), float(f.ty(band.centre - band.half))
        assert _has(img, (x - 3, y0, x + 3, y1 + 1), _rgb(BAND[0], BAND[1]), tol=8)
        w = pl.spec.content.windows[0]
        xm = float(f.tx(0.5 * (w.t0 + w.t1)))
        assert _has(img, (xm - 2, f.y0 + 2, xm + 2, f.y1 - 2),
                    _rgb(DISTURBANCE[0], DISTURBANCE[1]), tol=8)
    spec = per_joint_spec(runs, "torques", run_index=0, **kw)
    img = _image(spec)
    placed = layout(spec).axes
    assert placed[1].spec.content.off_scale == [1e4] and "|u| ≤ 10000 N·m" in placed[1].spec.title
    for pl in placed:
        f, content = pl.frame, pl.spec.content
        assert len(content.peaks) == 3
        for lim in content.limits:
            y = float(f.ty(lim))
            assert _has(img, (f.x0, y - 2, f.x1, y + 2), _rgb(LIMIT[0]), tol=30)


def test_a_diverged_run_ends_with_a_cross():
    runs = three()
    runs["SMC"] = make_result("SMC", diverge_at=1.0)
    spec = per_joint_spec(runs, "positions", run_index=0, zoom=None, disturbance_window=None)
    assert "SMC (diverged at 1 s)" in [e.label for e in spec.legend]
    img = _image(spec)
    for pl in layout(spec).axes:
        f = pl.frame
        smc = next(c for c in pl.spec.content.runs if c.label.startswith("SMC"))
        assert smc.diverged and np.nanmax(smc.x[np.isfinite(smc.y)]) < 1.0
        k = np.flatnonzero(np.isfinite(smc.y))[-1]
        cx, cy = float(f.tx(smc.x[k])), float(f.ty(smc.y[k]))
        r = 0.45 * 8 * 100 / 72  # the cross's arms reach half its 8 pt size
        color = _rgb(smc.color)
        for dx, dy in ((-1, -1), (1, -1), (-1, 1), (1, 1)):  # its four arms
            x, y = cx + dx * 0.8 * r, cy + dy * 0.8 * r
            assert _has(img, (x - 2, y - 2, x + 3, y + 3), color, tol=40), (dx, dy)
        # nothing of the run is drawn after it diverged
        after = float(f.tx(1.3))
        assert not _has(img, (after, f.y0, f.x1, f.y1), color, tol=20)


def test_seven_joints_in_three_rows():
    runs, kw = _runs("seven")
    lay = layout(per_joint_spec(runs, "velocities", run_index=0, **kw))
    rows = sorted({round(pl.frame.y0) for pl in lay.axes})
    assert len(lay.axes) == 7 and len(rows) == 3
    assert lay.canvas.width == 1260 and lay.canvas.height == round(100 * (3 * 2.8 + 0.9))
    lay = layout(overview_spec(runs, run_index=0, **kw))
    assert len(lay.axes) == 21 and lay.canvas.width == 1700
    for pl in lay.axes:  # the narrow overview's time ticks: at most 4 intervals
        assert len(pl.xticks.values) <= 5 and pl.frame.width > 160


# ----------------------------------------------------------------------------- the files


def test_same_bytes_for_the_same_inputs(tmp_path: Path):
    runs, kw = _runs("seven")
    a = plots.write_figure_set(runs, tmp_path / "a", **kw)
    plots.write_figure_set(three(), tmp_path / "other")  # no state carried between sets
    b = plots.write_figure_set(runs, tmp_path / "b", **kw)
    assert [p.name for p in a] == [p.name for p in b]
    assert [p.read_bytes() for p in a] == [p.read_bytes() for p in b]
    for p in a:
        img = Image.open(p)
        assert img.format == "PNG" and img.mode == "RGB"


def test_a_run_writes_its_figures_without_importing_matplotlib(tmp_path: Path):
    code = ("import sys; from arm3dof.cli import main; "
            f"code = main(['run', 'step', '--out', {str(tmp_path / 'run')!r}]); "
            "assert code == 0; assert 'matplotlib' not in sys.modules, 'matplotlib imported'")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    assert len(list((tmp_path / "run").glob("*.png"))) == 6


# ----------------------------------------------------------------------------- canvas


def test_png_encoder_round_trips():
    rgb = np.random.default_rng(0).integers(0, 256, (7, 5, 3), dtype=np.uint8)
    back = np.asarray(Image.open(io.BytesIO(encode_png(rgb))).convert("RGB"))
    assert np.array_equal(back, rgb)


def test_clip_dash_and_thin():
    p = np.array([[0.0, 0.0], [10.0, 0.0], [10.0, 1e9], [20.0, 0.0], [30.0, 0.0]])
    parts = clip(p, (-1.0, -5.0, 31.0, 5.0))
    assert len(parts) == 2
    assert np.allclose(parts[0], [[0, 0], [10, 0], [10, 5]])
    assert np.allclose(parts[1][-2:], [[20, 0], [30, 0]]) and parts[1][0][1] == 5.0
    dashes = dash(np.array([[0.0, 0.0], [10.0, 0.0]]), np.array([2.0, 1.0]))
    assert [(d[0, 0], d[-1, 0]) for d in dashes] == [(0, 2), (3, 5), (6, 8), (9, 10)]
    x = np.linspace(0, 10, 10001)
    thinned = thin(np.column_stack([x, np.sin(40 * x)]), 1)
    assert len(thinned) <= 4 * 11 + 4 and thinned[:, 1].max() == pytest.approx(1.0, abs=1e-3)
