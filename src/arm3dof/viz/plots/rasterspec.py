"""The figure set's figures as data, for arm3dof's own renderer (:mod:`.raster`): what each
axes shows (:class:`~.content.PanelContent`), its title and labels, the time ticks' rule,
the figure's size, title and legend entries. The same choices as the matplotlib figures
(:mod:`.joints`, :mod:`.overview`): sizes, grids, titles, the labels on the outer axes.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from arm3dof.simulate import SimResult

from ..raster.axes import Entry
from .content import (
    MARK,
    OVERVIEW_ROWS,
    PER_JOINT,
    REFERENCE,
    RUN,
    Curve,
    PanelContent,
    _Series,
    _View,
    figure_title,
    grid_shape,
    legend_columns,
    legend_order,
    limit_note,
    overview_size,
    panel_content,
    per_joint_size,
)
from .runs import _check_index, _joint_names, _n_joints
from .style import (
    BAND,
    BAND_LABEL,
    DISTURBANCE,
    DISTURBANCE_LABEL,
    LIMIT,
    LIMIT_LABEL,
    PEAK_LABEL,
)
from .window import DisturbanceWindows, Zoom

__all__ = ["FigureSpec", "PanelSpec", "overview_spec", "per_joint_spec"]

#: The time axes' ticks: at most this many intervals, on these steps (:mod:`.panels`).
TIME_TICKS = (5, (1.0, 2.0, 2.5, 5.0, 10.0))
NARROW_TIME_TICKS = (4, (1.0, 2.0, 5.0, 10.0))
#: Peak markers: matplotlib's ``scatter(s=30)`` is a marker ``√30`` pt wide.
PEAK_SIZE = 30 ** 0.5
#: The cross ending a diverged run [pt].
CROSS_SIZE = 8.0


@dataclass
class PanelSpec:
    """One axes: its content, title (at ``title_size`` [pt]), axis labels, whether the time
    tick labels are written under it, whether its inset names the run's span, and the
    rule of its time ticks (``(nbins, steps)``)."""

    content: PanelContent
    title: str
    title_size: float
    ylabel: str
    xlabel: str
    xlabels: bool = True
    inset_label: bool = True
    time_ticks: tuple[int, tuple[float, ...]] = TIME_TICKS


@dataclass
class FigureSpec:
    """A figure: its size [in], title, rows of axes (a short last row allowed) and legend
    (entries and the most columns)."""

    width: float
    height: float
    title: str
    rows: list[list[PanelSpec]]
    legend: list[Entry] = field(default_factory=list)
    legend_cols: int = 2


def legend_entries(panels: Sequence[PanelContent]) -> list[Entry]:
    """The figure legend's entries (:func:`~.content.legend_order`: one per label, the
    runs, then the references, then the marks), from the axes in the order they draw
    their artists (as the matplotlib figures' legend takes them)."""
    items: list[tuple[str, int]] = []
    entries: list[Entry] = []

    def add(group: int, e: Entry) -> None:
        items.append((e.label, group))
        entries.append(e)

    for p in panels:
        if p.windows:
            add(MARK, Entry(DISTURBANCE_LABEL, "patch", DISTURBANCE[0], alpha=DISTURBANCE[1]))
        if p.band is not None:
            add(MARK, Entry(BAND_LABEL, "patch", BAND[0], alpha=BAND[1]))
        for c in p.refs:
            add(REFERENCE, Entry(c.label, "line", c.color, c.style[0], c.style[1]))
        for c in p.runs:
            add(RUN, Entry(c.label, "line", c.color, c.style[0], c.style[1],
                           marker="x" if c.diverged and _has_finite(c) else "",
                           size=CROSS_SIZE))
        if p.peaks:
            _, y, color = p.peaks[0]
            add(MARK, Entry(PEAK_LABEL, "marker", color, marker="v" if y >= 0 else "^",
                            size=PEAK_SIZE))
        if p.limits:
            add(MARK, Entry(LIMIT_LABEL, "line", LIMIT[0], LIMIT[1], LIMIT[2]))
    return [entries[i] for i in legend_order(items)]


def _has_finite(c: Curve) -> bool:
    return bool(np.isfinite(c.y).any())


def _check(runs: Mapping[str, SimResult], run_index: int) -> tuple[int, list[str]]:
    _check_index(runs, run_index)
    nj = _n_joints(runs)
    return nj, _joint_names(next(iter(runs.values())), nj)


def per_joint_spec(runs: Mapping[str, SimResult], name: str, *, run_index: int,
                   zoom: Zoom, disturbance_window: DisturbanceWindows) -> FigureSpec:
    """The figure ``name`` of :data:`PER_JOINT` (as :func:`~.joints._per_joint_figure`
    draws it for all joints)."""
    attr, ref_attr, ylabel, what = PER_JOINT[name]
    nj, names = _check(runs, run_index)
    series = _Series.of(runs, attr, ref_attr, run_index)
    if attr == "s" and not series.runs:
        raise ValueError("no run has a sliding variable s (PID has none)")
    view = _View.of(runs, run_index, zoom, disturbance_window)
    nrows, ncols = grid_shape(nj)
    width, height = per_joint_size(nj)
    panels = []
    for k in range(nj):
        content = panel_content(view, series, k)
        panels.append(PanelSpec(content, limit_note(names[k], content.off_scale), 12.0,
                                ylabel, "time [s]" if k + ncols >= nj else ""))
    rows = [panels[r * ncols:(r + 1) * ncols] for r in range(nrows)]
    return FigureSpec(width, height, view.title_text(figure_title(runs, what), width), rows,
                      legend_entries([p.content for p in panels]), legend_columns(width))


def overview_spec(runs: Mapping[str, SimResult], *, run_index: int, zoom: Zoom,
                  disturbance_window: DisturbanceWindows) -> FigureSpec:
    """The overview (as :func:`~.overview.plot_overview` draws it): rows positions,
    torques, errors; a column per joint."""
    nj, names = _check(runs, run_index)
    view = _View.of(runs, run_index, zoom, disturbance_window)
    quantities = OVERVIEW_ROWS
    width, height, narrow = overview_size(nj)
    rows = []
    for r, (attr, ref_attr, ylabel) in enumerate(quantities):
        series = _Series.of(runs, attr, ref_attr, run_index)
        row = []
        for j in range(nj):
            content = panel_content(view, series, j)
            if r == 0:
                title, size = names[j], 12.0
            else:
                title, size = limit_note("", content.off_scale).lstrip(" ·"), 8.0
            last = r == len(quantities) - 1
            row.append(PanelSpec(content, title, size, ylabel if j == 0 or nj <= 4 else "",
                                 "time [s]" if last else "", xlabels=last,
                                 inset_label=not narrow,
                                 time_ticks=NARROW_TIME_TICKS if narrow else TIME_TICKS))
        rows.append(row)
    return FigureSpec(width, height, view.title_text(figure_title(runs, "Overview"), width),
                      rows, legend_entries([p.content for row in rows for p in row]),
                      legend_columns(width))
