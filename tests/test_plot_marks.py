"""The figures' zoom on the transient, the inset with the whole run, and the marks: disturbance
windows, the 2 % band, torque limits and peaks, line styles (the sweep's box plots, drawn
without matplotlib: test_sweep_boxplot.py). Synthetic results from test_plots.make_result."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import pytest
from matplotlib.collections import LineCollection, PathCollection, PolyCollection
from matplotlib.patches import Rectangle

from arm3dof.model.perturbations import Pulse
from arm3dof.viz import plots
from arm3dof.viz.plots.marks import inset_of
from arm3dof.viz.plots.window import _nice_ceil, settle_end, transient_window
from test_plots import make_result, three


@pytest.fixture(autouse=True)
def no_pyplot_leak():
    yield
    assert plt.get_fignums() == []


def run_lines(ax):
    return [ln for ln in ax.lines if not ln.get_label().startswith("reference")]


def legend_texts(fig):
    return {t.get_text() for leg in fig.legends for t in leg.get_texts()}


# ----------------------------------------------------------------------------- zoom


def test_transient_window_rounds_up_the_median_settling():
    runs = three()  # time constants 0.4, 0.25, 0.15 s (x 1.6 on joint 3): settled by ~2.5 s
    z = transient_window(runs, 0)
    assert z is not None and z[0] == 0.0
    ends = [settle_end(r.t, r.e[0]) for r in runs.values()]
    assert z[1] >= 1.2 * np.median(ends) - 1e-9
    assert z[1] == _nice_ceil(z[1]) and z[1] < 0.7 * 10.0
    assert [_nice_ceil(x) for x in (0.9, 1.0, 1.23, 2.6, 7.0, 0.031)] == [1, 1, 1.5, 3, 8, 0.04]


def test_zoomed_axes_and_inset_with_the_whole_run():
    runs = three()
    fig = plots.plot_positions(runs)
    z = transient_window(runs, 0)
    assert z is not None
    for ax in fig.axes:
        lo, hi = ax.get_xlim()
        assert hi == pytest.approx(z[1]) and lo < 0.0  # t = 0 is off the left spine
        ins = inset_of(ax)
        assert ins is not None and ins in ax.artists and ins not in ax.child_axes
        assert ins.xlim == pytest.approx((0.0, 10.0))
        assert len(ins.lines) == len(ax.lines)  # the same curves, whole run
        assert np.max(ins.lines[0].get_xdata()) == pytest.approx(10.0)
    assert len(fig.axes) == 3  # insets are children, not figure axes
    assert "first" in fig.get_suptitle() and "of 10 s" in fig.get_suptitle()


def test_inset_covers_no_data():
    for fig in (plots.plot_torques(three()), plots.plot_errors(three(4)),
                plots.plot_overview(three(7))):
        fig.canvas.draw()
        for ax in fig.axes:
            if inset_of(ax) is None:
                continue
            box = inset_of(ax).get_window_extent()
            to_px = ax.transData
            for ln in ax.lines:
                xy = np.column_stack([ln.get_xdata(), ln.get_ydata()]).astype(float)
                px = to_px.transform(xy[np.isfinite(xy).all(axis=1)])
                inside = ((px[:, 0] > box.x0) & (px[:, 0] < box.x1)
                          & (px[:, 1] > box.y0) & (px[:, 1] < box.y1))
                assert not inside.any(), (ax.get_title(), ln.get_label())


def test_zoom_off_explicit_and_bad():
    runs = three()
    full = plots.plot_errors(runs, zoom=None)
    assert full.axes[0].get_xlim()[1] == pytest.approx(10.0)
    assert all(inset_of(ax) is None for ax in full.axes)
    assert "first" not in full.get_suptitle()
    part = plots.plot_errors(runs, zoom=(2.0, 4.0))
    assert part.axes[0].get_xlim()[1] == pytest.approx(4.0)
    assert "2–4 s of 10 s" in part.get_suptitle()
    with pytest.raises(ValueError):
        plots.plot_errors(runs, zoom=(4.0, 2.0))
    with pytest.raises(ValueError):
        plots.plot_errors(runs, zoom="closer")


def test_no_zoom_when_the_transient_is_most_of_the_run():
    slow = {"PID": make_result("PID", tau=2.5), "SMC": make_result("SMC", tau=2.0)}
    assert transient_window(slow, 0) is None
    fig = plots.plot_positions(slow)
    assert fig.axes[0].get_xlim()[1] == pytest.approx(10.0) and inset_of(fig.axes[0]) is None


def test_zoom_reaches_past_the_disturbance():
    runs = three()
    z = transient_window(runs, 0)
    fig = plots.plot_positions(runs, disturbance_window=(3.0, 3.5))
    assert z is not None and z[1] < 3.5
    assert fig.axes[0].get_xlim()[1] >= 3.5 * 1.1


def test_diverged_run_does_not_set_the_zoom():
    runs = three()
    runs["PID"] = make_result("PID", tau=0.4, diverge_at=3.0)
    assert transient_window(runs, 0) == transient_window(
        {k: v for k, v in runs.items() if k != "PID"}, 0)
    alone = {"PID": runs["PID"]}
    assert transient_window(alone, 0) is None


# ----------------------------------------------------------------------------- marks


def test_disturbance_window_shaded_on_the_joints_it_acts_on():
    runs = three()
    fig = plots.plot_torques(runs, disturbance_window=[Pulse(start=2.0, end=2.5, joints=(1,))])
    spans = [[p for p in ax.patches if p.get_label().lstrip("_") == "disturbance"]
             for ax in fig.axes]
    assert [len(s) for s in spans] == [0, 1, 0]
    x = spans[1][0].get_x() if isinstance(spans[1][0], Rectangle) else None
    assert x == pytest.approx(2.0)
    assert "disturbance" in legend_texts(fig)
    fig = plots.plot_overview(runs, disturbance_window=(2.0, 2.5))
    assert all(any(p.get_label().lstrip("_") == "disturbance" for p in ax.patches)
               for ax in fig.axes)
    with pytest.raises(ValueError):
        plots.plot_torques(runs, disturbance_window=(2.5, 2.0))
    with pytest.raises(TypeError):
        plots.plot_torques(runs, disturbance_window="2..3")


def test_settling_band_on_positions_and_errors():
    runs = three()
    for fn, centre in ((plots.plot_positions, "target"), (plots.plot_errors, "zero")):
        fig = fn(runs)
        for j, ax in enumerate(fig.axes):
            (band,) = [c for c in ax.collections if isinstance(c, PolyCollection)]
            assert band.get_label() == "2 % band"
            ys = band.get_paths()[0].vertices[:, 1]
            yf = runs["PID"].q_ref[-1, j]
            size = abs(yf - runs["PID"].q[0, 0, j])
            mid = yf if centre == "target" else 0.0
            assert ys.min() == pytest.approx(mid - 0.02 * size)
            assert ys.max() == pytest.approx(mid + 0.02 * size)
        assert "2 % band" in legend_texts(fig)
    fig = plots.plot_torques(runs)
    assert not any(isinstance(c, PolyCollection) for ax in fig.axes for c in ax.collections)


def test_no_band_for_a_moving_reference():
    res = make_result("STSMC")
    moving = dataclasses.replace(res, v_ref=np.ones_like(res.v_ref))
    fig = plots.plot_positions({"STSMC": moving})
    assert not any(isinstance(c, PolyCollection) for c in fig.axes[0].collections)


def test_torque_limits_drawn_or_noted():
    res = make_result("SMC")
    top = np.abs(res.u[0]).max(axis=0)  # per joint
    near = dataclasses.replace(res, torque_limit=1.1 * top)
    fig = plots.plot_torques({"SMC": near})
    for ax, lim_j in zip(fig.axes, 1.1 * top, strict=True):
        (lim,) = [c for c in ax.collections if isinstance(c, LineCollection)]
        ys = sorted(seg[0, 1] for seg in lim.get_segments())
        assert ys == pytest.approx([-lim_j, lim_j])
        assert ax.get_ylim()[1] > lim_j and ax.get_ylim()[0] < -lim_j
    assert "torque limit" in legend_texts(fig)
    far = dataclasses.replace(res, torque_limit=np.array([1e3, 1e3, 1.1 * top[2]]))
    fig = plots.plot_torques({"SMC": far})
    assert fig.axes[0].get_title() == "joint1 · |u| ≤ 1000 N·m"
    assert fig.axes[0].get_ylim()[1] < 1e3
    assert fig.axes[2].get_title() == "joint3"
    fig = plots.plot_overview({"SMC": far})
    assert fig.axes[3].get_title() == "|u| ≤ 1000 N·m"


def test_torque_peaks_marked_inside_the_axes():
    runs = three()
    fig = plots.plot_torques(runs)
    for ax in fig.axes:
        peaks = [c for c in ax.collections if isinstance(c, PathCollection)]
        assert len(peaks) == 3
        for ln, pk in zip(run_lines(ax), peaks, strict=True):
            y = np.asarray(ln.get_ydata())
            k = int(np.argmax(np.abs(y)))
            assert list(pk.get_offsets()[0]) == pytest.approx([ln.get_xdata()[k], y[k]])
            assert ax.get_xlim()[0] < pk.get_offsets()[0][0]  # off the spine
    assert "peak |u|" in legend_texts(fig)


def test_runs_differ_by_line_style_in_every_figure():
    runs = three()
    styles = {}
    for fn in (plots.plot_positions, plots.plot_torques, plots.plot_sliding,
               plots.plot_overview):
        fig = fn(runs)
        for ln in run_lines(fig.axes[0]):
            styles.setdefault(ln.get_label(), set()).add(
                (ln.get_linewidth(), tuple(ln._unscaled_dash_pattern[1] or ())))
    assert all(len(v) == 1 for v in styles.values())  # SMC looks the same without PID
    assert len({next(iter(v)) for v in styles.values()}) == 3


def test_ax_lines_hold_only_runs_and_references():
    fig = plots.plot_positions(three(), disturbance_window=(2.0, 2.5))
    assert sorted(ln.get_label() for ln in fig.axes[0].lines) == [
        "PID", "SMC", "STSMC", "reference"]


def test_same_input_same_bytes(tmp_path: Path):
    runs = three()
    runs["SMC"] = dataclasses.replace(runs["SMC"], torque_limit=np.full(3, 20.0))
    a = plots.write_figure_set(runs, tmp_path / "a", disturbance_window=(2.0, 2.5))
    b = plots.write_figure_set(runs, tmp_path / "b", disturbance_window=(2.0, 2.5))
    assert [p.read_bytes() for p in a] == [p.read_bytes() for p in b]


def test_seven_joint_overview_stays_legible():
    fig = plots.plot_overview(three(7), disturbance_window=(2.0, 2.5))
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    assert fig.get_figwidth() <= 17.0
    for ax in fig.axes:
        box = ax.get_window_extent(renderer)
        assert box.width / fig.dpi > 1.6  # inches per axes
        if ax.get_title():
            assert ax.title.get_window_extent(renderer).width < 1.05 * box.width
        labels = [t.get_window_extent(renderer) for t in ax.get_xticklabels()
                  if t.get_text() and t.get_visible()]
        for a, b in zip(labels, labels[1:], strict=False):
            assert a.x1 <= b.x0 + 1.0  # time tick labels do not overlap
