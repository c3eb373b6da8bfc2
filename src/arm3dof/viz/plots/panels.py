"""One time-series axes of a figure, shared by the per-joint figures and the overview: the
marks (disturbance, 2 % band, torque limit and peaks), the references, the runs' lines, the
y-limits of what is shown, the zoom on the transient and the inset with the whole run."""

from __future__ import annotations

from matplotlib.axes import Axes
from matplotlib.ticker import MaxNLocator

from .content import _Series, _View, limit_note, torque_limits
from .drawing import _draw, _draw_refs
from .marks import (
    add_inset,
    fit_y,
    mark_band,
    mark_disturbance,
    mark_limit,
    mark_peaks,
    remove_inset,
)
from .marks import set_time_range as _set_time_range
from .runs import _cut

__all__ = ["_Series", "_View", "draw_panel", "finish_panel", "limit_note"]

#: At most this many intervals between the time ticks (matplotlib's default gives twice as
#: many, each a tick, a grid line and a label to draw).
_TIME_BINS = 5


def draw_panel(ax: Axes, view: _View, series: _Series, j: int) -> list[float]:
    """Draw joint ``j`` of ``series`` on ``ax`` with its marks and fit its y-limits.

    Returns:
        The torque limits [N·m] too far out to be drawn (for the axes title).
    """
    mark_disturbance(ax, view.windows, j)
    mark_band(ax, series.bands.get(j))
    if series.ref_attr:
        _draw_refs(ax, series.refs, series.ref_attr, j)
    runs_lines = []
    for label, res in series.runs.items():
        n, note = _cut(res, view.run_index)
        runs_lines.append(_draw(ax, res.t, getattr(res, series.attr)[view.run_index, :, j], n,
                                series.colors[label], label + note,
                                bool(res.diverged[view.run_index]), series.styles[label]))
    s0, s1 = view.shown
    off_scale: list[float] = []
    levels: list[float] = []
    if series.attr == "u":
        mark_peaks(ax, runs_lines)
        for lim in torque_limits(series.runs, j):
            far = mark_limit(ax, lim, view.t0, view.t1)
            if far is None:
                levels += [-lim, lim]
            else:
                off_scale.append(far)
    band = series.bands.get(j)
    if band is not None:
        levels += [band.centre - band.half, band.centre + band.half]
    fit_y(ax, s0, s1, levels, (view.t0, view.t1))
    _set_time_range(ax, s0, s1)
    ax.xaxis.set_major_locator(MaxNLocator(nbins=_TIME_BINS, steps=[1, 2, 2.5, 5, 10]))
    ax.grid(True, alpha=0.3)
    return off_scale


def finish_panel(ax: Axes, view: _View, j: int, label: bool) -> None:
    """Add the inset with the whole run when the axes are zoomed (after the y-limits are
    final); ``label`` writes the run's span in it."""
    if view.zoom is not None:
        add_inset(ax, view.t0, view.t1, view.zoom, view.windows, j, label)
    else:
        remove_inset(ax)
