"""The per-joint time-series figures, one subplot per joint: positions and velocities against
their reference, control torques, tracking errors and sliding variables."""

from __future__ import annotations

from typing import Any

from matplotlib.figure import Figure

from .content import PER_JOINT, per_joint_size
from .drawing import _grid, _joint_axes, _legend, _new_figure, _title
from .layout import fit_grid
from .panels import _Series, _View, draw_panel, finish_panel, limit_note
from .runs import (
    JointSelector,
    Runs,
    _as_runs,
    _check_index,
    _joint_names,
    _n_joints,
    _select_joints,
)
from .window import DisturbanceWindows, Zoom

__all__ = ["plot_errors", "plot_positions", "plot_sliding", "plot_torques", "plot_velocities"]

#: The per-joint figures of a set, by file name: what each draws (the arguments of
#: :func:`_per_joint_figure` besides the runs and the marks).
FIGURES: dict[str, dict[str, Any]] = {
    name: {"attr": attr, "ref_attr": ref, "ylabel": ylabel, "what": what,
           **({"require_s": True} if attr == "s" else {})}
    for name, (attr, ref, ylabel, what) in PER_JOINT.items()
}


def _per_joint_figure(runs: Runs, *, attr: str, ref_attr: str | None, ylabel: str,
                      what: str, joint: JointSelector, run_index: int, zoom: Zoom,
                      disturbance_window: DisturbanceWindows,
                      require_s: bool = False) -> Figure:
    """The figure of ``attr`` (see :func:`plot_positions`)."""
    rs = _as_runs(runs)
    _check_index(rs, run_index)
    nj = _n_joints(rs)
    first = next(iter(rs.values()))
    names = _joint_names(first, nj)
    joints = _select_joints(joint, names)
    series = _Series.of(rs, attr, ref_attr, run_index)
    if require_s and not series.runs:
        raise ValueError("no run has a sliding variable s (PID has none)")
    view = _View.of(rs, run_index, zoom, disturbance_window)

    nrows, ncols = _grid(len(joints))
    size = per_joint_size(len(joints))
    fig = _new_figure(*size, fixed=True)
    axes = _joint_axes(fig, len(joints))
    for k, (ax, j) in enumerate(zip(axes, joints, strict=True)):
        off_scale = draw_panel(ax, view, series, j)
        ax.set_title(limit_note(names[j], off_scale), y=1.0)
        ax.set_ylabel(ylabel)
        if k + ncols >= len(joints):
            ax.set_xlabel("time [s]")
    for ax, j in zip(axes, joints, strict=True):
        finish_panel(ax, view, j, label=True)
    fig.suptitle(view.title_text(_title(rs, what), fig.get_figwidth()))
    _legend(fig, axes)
    fit_grid(fig, [axes[r * ncols:(r + 1) * ncols] for r in range(nrows)])
    return fig


# ----------------------------------------------------------------------------- figures


def plot_positions(runs: Runs, joint: JointSelector = None, *, run_index: int = 0,
                   zoom: Zoom = "auto", disturbance_window: DisturbanceWindows = None
                   ) -> Figure:
    """Joint positions against the reference, one subplot per joint.

    Args:
        runs: label -> result; several are overlaid in their controller colours.
        joint: joint(s) to draw, by index or name; None draws all.
        run_index: which run of each batch to draw.
        zoom: ``"auto"`` zooms the time axes on the transient (an inset shows the whole
            run), ``(t0, t1)`` [s] on that span, None shows the whole run.
        disturbance_window: ``(t0, t1)`` [s], pulses (``start``/``end``) or a sequence of
            those: shaded on the axes of the joints they act on.

    Returns:
        A figure with one axes per joint: per axes one line per run [rad] and the dashed
        reference [rad] (one per distinct reference) against time [s].
    """
    return _per_joint_figure(runs, **FIGURES["positions"], joint=joint, run_index=run_index,
                             zoom=zoom, disturbance_window=disturbance_window)


def plot_velocities(runs: Runs, joint: JointSelector = None, *, run_index: int = 0,
                    zoom: Zoom = "auto", disturbance_window: DisturbanceWindows = None
                    ) -> Figure:
    """Joint velocities [rad/s] against the reference velocity, one subplot per joint.

    Arguments as for :func:`plot_positions`.

    Returns:
        A figure with one axes per joint (runs plus the dashed reference).
    """
    return _per_joint_figure(runs, **FIGURES["velocities"], joint=joint, run_index=run_index,
                             zoom=zoom, disturbance_window=disturbance_window)


def plot_torques(runs: Runs, joint: JointSelector = None, *, run_index: int = 0,
                 zoom: Zoom = "auto", disturbance_window: DisturbanceWindows = None
                 ) -> Figure:
    """Controller torques [N·m], one subplot per joint.

    Arguments as for :func:`plot_positions`.

    Returns:
        A figure with one axes per joint, one line per run.
    """
    return _per_joint_figure(runs, **FIGURES["torques"], joint=joint, run_index=run_index,
                             zoom=zoom, disturbance_window=disturbance_window)


def plot_errors(runs: Runs, joint: JointSelector = None, *, run_index: int = 0,
                zoom: Zoom = "auto", disturbance_window: DisturbanceWindows = None
                ) -> Figure:
    """Tracking errors ``e = q − q_ref`` [rad], one subplot per joint.

    Arguments as for :func:`plot_positions`.

    Returns:
        A figure with one axes per joint, one line per run.
    """
    return _per_joint_figure(runs, **FIGURES["errors"], joint=joint, run_index=run_index,
                             zoom=zoom, disturbance_window=disturbance_window)


def plot_sliding(runs: Runs, joint: JointSelector = None, *, run_index: int = 0,
                 zoom: Zoom = "auto", disturbance_window: DisturbanceWindows = None
                 ) -> Figure:
    """Sliding variables ``s = c∘e + ė`` [rad/s], one subplot per joint.

    Runs without a sliding variable (PID) are left out. Arguments as for
    :func:`plot_positions`.

    Returns:
        A figure with one axes per joint, one line per run that has ``s``.

    Raises:
        ValueError: if no run has a sliding variable.
    """
    return _per_joint_figure(runs, **FIGURES["sliding"], joint=joint, run_index=run_index,
                             zoom=zoom, disturbance_window=disturbance_window)
