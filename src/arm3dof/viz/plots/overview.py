"""The summary figures: the overview (positions, torques and errors of every joint in one
figure) and the PSO convergence (best cost per iteration)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.ticker import MaxNLocator

from ..colors import FALLBACK_COLORS as _FALLBACK_COLORS
from ..colors import SINGLE_COLOR, controller_color
from .content import OVERVIEW_ROWS, overview_size
from .drawing import _legend, _new_figure, _title
from .layout import fit_grid
from .panels import _Series, _View, draw_panel, finish_panel, limit_note
from .runs import Runs, _as_runs, _check_index, _joint_names, _n_joints
from .window import DisturbanceWindows, Zoom

__all__ = ["plot_convergence", "plot_overview"]


def plot_convergence(best_cost: Sequence[float] | Mapping[str, Sequence[float]],
                     title: str = "PSO convergence") -> Figure:
    """Best cost per PSO iteration (the thesis's Fig. 5.3).

    The y-axis is logarithmic when the (positive) costs span more than one decade.

    Args:
        best_cost: the swarm's best cost after each iteration (cost J, in the units of the
            cost function, dimensionless here), or a mapping label -> such a sequence to
            overlay several tunings in their controller colours.
        title: the figure title.

    Returns:
        A figure with one axes and one line per sequence.

    Raises:
        ValueError: if a sequence is empty.
    """
    series: dict[str, np.ndarray]
    if isinstance(best_cost, Mapping):
        series = {str(k): np.asarray(v, dtype=float).ravel() for k, v in best_cost.items()}
    else:
        series = {"best cost": np.asarray(best_cost, dtype=float).ravel()}
    if not series or any(v.size == 0 for v in series.values()):
        raise ValueError("best_cost is empty")

    fig = _new_figure(6.4, 4.0)
    ax = fig.add_subplot()
    spare = iter(_FALLBACK_COLORS * 4)
    for label, y in series.items():
        color = controller_color(label) or (SINGLE_COLOR if len(series) == 1 else next(spare))
        ax.plot(np.arange(1, y.size + 1), y, marker="o", markersize=3, color=color,
                label=label)
    allv = np.concatenate(list(series.values()))
    allv = allv[np.isfinite(allv)]
    if allv.size and allv.min() > 0 and allv.max() / allv.min() > 10.0:
        ax.set_yscale("log")
    ax.set_xlabel("iteration")
    ax.set_ylabel("best cost J")
    ax.set_title(title)
    ax.grid(True, which="both", alpha=0.3)
    if len(series) > 1:
        ax.legend()
    return fig


def plot_overview(runs: Runs, *, run_index: int = 0, zoom: Zoom = "auto",
                  disturbance_window: DisturbanceWindows = None) -> Figure:
    """One combined figure: rows positions / torques / errors, one column per joint.

    Args:
        runs: label -> result; several are overlaid in their controller colours.
        run_index: which run of each batch to draw.
        zoom: ``"auto"`` zooms the time axes on the transient (an inset shows the whole
            run), ``(t0, t1)`` [s] on that span, None shows the whole run.
        disturbance_window: ``(t0, t1)`` [s], pulses (``start``/``end``) or a sequence of
            those: shaded on the axes of the joints they act on.

    Returns:
        A figure with ``3 × n`` axes (row-major: positions of joints 1..n, then torques,
        then errors); the position row also shows the dashed reference.
    """
    rs = _as_runs(runs)
    _check_index(rs, run_index)
    nj = _n_joints(rs)
    names = _joint_names(next(iter(rs.values())), nj)
    view = _View.of(rs, run_index, zoom, disturbance_window)
    rows = OVERVIEW_ROWS
    width, height, narrow = overview_size(nj)  # narrow: thin out the time ticks
    fig = _new_figure(width, height, fixed=True)
    gs = fig.add_gridspec(len(rows), nj)
    axes: list[Axes] = []
    for r, (attr, ref_attr, ylabel) in enumerate(rows):
        series = _Series.of(rs, attr, ref_attr, run_index)
        for j in range(nj):
            ax = fig.add_subplot(gs[r, j], sharex=axes[0] if axes else None)
            axes.append(ax)
            off_scale = draw_panel(ax, view, series, j)
            if narrow:
                ax.xaxis.set_major_locator(MaxNLocator(nbins=4, steps=[1, 2, 5, 10]))
            if r == 0:
                ax.set_title(names[j], y=1.0)
            elif off_scale:
                ax.set_title(limit_note("", off_scale).lstrip(" ·"), fontsize=8, y=1.0)
            if j == 0 or nj <= 4:
                ax.set_ylabel(ylabel)
            if r == len(rows) - 1:
                ax.set_xlabel("time [s]")
            else:  # the rows share their time axis: its labels under the last row only
                ax.tick_params(axis="x", labelbottom=False)
    for k, ax in enumerate(axes):
        finish_panel(ax, view, k % nj, label=not narrow)
    fig.suptitle(view.title_text(_title(rs, "Overview"), fig.get_figwidth()))
    _legend(fig, axes)
    fit_grid(fig, [axes[r * nj:(r + 1) * nj] for r in range(len(rows))])
    return fig
