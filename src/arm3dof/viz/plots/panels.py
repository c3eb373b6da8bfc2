"""One time-series axes of a figure, shared by the per-joint figures and the overview: the
marks (disturbance, 2 % band, torque limit and peaks), the references, the runs' lines, the
y-limits of what is shown, the zoom on the transient and the inset with the whole run."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.ticker import MaxNLocator

from arm3dof.simulate.result import SimResult

from .drawing import _draw, _draw_refs, _unique_refs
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
from .style import _colors, _styles
from .window import DisturbanceWindows, Zoom, _Band, _Window, _windows, resolve_zoom, step_bands

__all__: list[str] = []

#: At most this many intervals between the time ticks (matplotlib's default gives twice as
#: many, each a tick, a grid line and a label to draw).
_TIME_BINS = 5


@dataclass(frozen=True)
class _View:
    """What every axes of a figure shows: the time span, the zoom, the disturbance windows."""

    t0: float  # the run's first and last sample time [s]
    t1: float
    zoom: tuple[float, float] | None
    windows: list[_Window]
    run_index: int

    @staticmethod
    def of(runs: Mapping[str, SimResult], run_index: int, zoom: Zoom,
           disturbance_window: DisturbanceWindows) -> _View:
        windows = _windows(disturbance_window)
        t0 = min(float(r.t[0]) for r in runs.values())
        t1 = max(float(r.t[-1]) for r in runs.values())
        z = resolve_zoom(zoom, runs, run_index, windows)
        return _View(t0, t1, z, windows, run_index)

    @property
    def shown(self) -> tuple[float, float]:
        """The time span [s] the axes show."""
        return self.zoom if self.zoom is not None else (self.t0, self.t1)

    def title(self, fig: Figure, title: str) -> None:
        """The figure's title, saying what is zoomed (on a second line if narrow)."""
        if self.zoom is not None:
            z0, z1 = self.zoom
            span = (f"first {z1 - z0:g} s" if np.isclose(z0, self.t0)
                    else f"{z0:g}–{z1:g} s")
            note = f"{span} of {self.t1 - self.t0:g} s; insets: the whole run"
            title += f"\n{note}" if fig.get_figwidth() < 8.0 else f" ({note})"
        fig.suptitle(title)


def _bands(runs: Mapping[str, SimResult], attr: str, run_index: int) -> dict[int, _Band]:
    if attr == "q":
        return step_bands(runs, run_index, error=False)
    if attr == "e":
        return step_bands(runs, run_index, error=True)
    return {}


def _limits(runs: Mapping[str, SimResult], j: int) -> list[float]:
    """The distinct torque limits [N·m] of joint ``j`` among the runs."""
    out: list[float] = []
    for res in runs.values():
        if res.torque_limit is None:
            continue
        lim = np.broadcast_to(np.asarray(res.torque_limit, dtype=float), (res.u.shape[-1],))
        v = float(lim[j])
        if np.isfinite(v) and v > 0 and not any(np.isclose(v, o) for o in out):
            out.append(v)
    return out


@dataclass(frozen=True)
class _Series:
    """One quantity of the runs: ``attr`` of the results, its reference, its runs' look."""

    runs: Mapping[str, SimResult]  # the runs drawn (those that have ``attr``)
    attr: str
    ref_attr: str | None
    refs: Sequence[tuple[str, SimResult]]
    colors: Mapping[str, str]
    styles: Mapping[str, tuple[Any, float]]
    bands: Mapping[int, _Band]

    @staticmethod
    def of(runs: Mapping[str, SimResult], attr: str, ref_attr: str | None,
           run_index: int) -> _Series:
        """``attr`` of the runs that have it; colours and styles from all ``runs``."""
        drawn = {lab: res for lab, res in runs.items() if getattr(res, attr) is not None}
        refs = _unique_refs(runs, ref_attr) if ref_attr else []
        return _Series(drawn, attr, ref_attr, refs, _colors(runs), _styles(runs),
                       _bands(runs, attr, run_index))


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
        for lim in _limits(series.runs, j):
            far = mark_limit(ax, lim, view.t0, view.t1)
            if far is None:
                levels += [-lim, lim]
            else:
                off_scale.append(far)
    band = series.bands.get(j)
    if band is not None:
        levels += [band.centre - band.half, band.centre + band.half]
    fit_y(ax, s0, s1, levels)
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


def limit_note(name: str, off_scale: Sequence[float]) -> str:
    """An axes title with the torque limits not drawn, e.g. ``elbow · |u| ≤ 150 N·m``."""
    if not off_scale:
        return name
    return f"{name} · |u| ≤ " + " / ".join(f"{v:g}" for v in off_scale) + " N·m"
