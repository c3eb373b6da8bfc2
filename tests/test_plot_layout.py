"""The figures' fixed layout (measured once, no constrained layout): every text inside the
figure, axis labels clear of their tick labels and of the neighbouring axes, titles clear of
the axes above."""

from __future__ import annotations

import dataclasses

import pytest
from matplotlib.figure import Figure

from arm3dof.viz import plots
from test_plots import three


def _shown(axis):
    """The tick labels drawn: those of the ticks inside the axis's view."""
    lo, hi = sorted(axis.get_view_interval())
    tol = 1e-9 * max(1.0, hi - lo)
    return [t.label1 for t in axis._update_ticks() if lo - tol <= t.get_loc() <= hi + tol
            and t.label1.get_visible() and t.label1.get_text()]


def _texts(fig: Figure):
    for ax in fig.axes:
        yield from (ax.title, ax.xaxis.label, ax.yaxis.label)
        yield from _shown(ax.xaxis)
        yield from _shown(ax.yaxis)
    for leg in fig.legends:
        yield from leg.get_texts()
    if fig._suptitle is not None:
        yield fig._suptitle


def _check_layout(fig: Figure) -> None:
    fig.canvas.draw()
    r = fig.canvas.get_renderer()
    W, H = fig.bbox.width, fig.bbox.height
    for t in _texts(fig):
        if not t.get_text() or not t.get_visible():
            continue
        b = t.get_window_extent(r)
        assert b.x0 >= -0.5 and b.y0 >= -0.5 and b.x1 <= W + 0.5 and b.y1 <= H + 0.5, \
            (t.get_text(), b.bounds)
    boxes = [ax.get_window_extent(r) for ax in fig.axes]
    for ax, box in zip(fig.axes, boxes, strict=True):
        ticks = [t.get_window_extent(r) for t in _shown(ax.yaxis)]
        ylab = ax.yaxis.label.get_window_extent(r)
        if ax.yaxis.label.get_text():
            assert all(ylab.x1 <= tb.x0 + 0.5 for tb in ticks)  # beside its tick labels
        for other in boxes:  # nothing of this axes' left side inside another axes
            if other is not box and other.y0 < box.y1 and other.y1 > box.y0:
                if ax.yaxis.label.get_text():
                    assert not (other.x0 < ylab.x0 < other.x1 - 0.5), ax.get_title()
        if ax.get_title():
            tb = ax.title.get_window_extent(r)
            for other in boxes:
                if other is not box and other.x0 < tb.x1 and other.x1 > tb.x0:
                    assert not (other.y0 < tb.y0 < other.y1), ax.get_title()
        xticks = [t.get_window_extent(r) for t in _shown(ax.xaxis)]
        for other in boxes:  # the time tick labels do not run into the axes below
            if other is not box and other.x0 < box.x1 and other.x1 > box.x0:
                assert all(not (other.y0 < b.y0 < other.y1) for b in xticks)


def _long_names(runs, names):
    return {k: dataclasses.replace(v, joint_names=tuple(names)) for k, v in runs.items()}


@pytest.mark.parametrize("n", [1, 3, 7])
def test_every_figure_fits(n: int):
    runs = three(n)
    big = dataclasses.replace(runs["SMC"], u=runs["SMC"].u * 1e4)  # wide y tick labels
    tiny = dataclasses.replace(runs["PID"], e=runs["PID"].e * 1e-6)  # an offset text
    for rs in (runs, {"SMC": big}, {"PID": tiny},
               _long_names(runs, [f"a_rather_long_joint_name_{j}" for j in range(n)])):
        for fn in (plots.plot_positions, plots.plot_torques, plots.plot_errors,
                   plots.plot_overview):
            _check_layout(fn(rs))


def test_fixed_layout_draws_the_axes_where_the_layout_put_them():
    fig = plots.plot_torques(three())
    assert fig.get_layout_engine() is None
    xs = [ax.get_position().x0 for ax in fig.axes]
    widths = {round(ax.get_position().width, 9) for ax in fig.axes}
    assert xs == sorted(xs) and len(widths) == 1  # one row of equal axes
