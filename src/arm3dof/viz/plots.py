"""The thesis's figure set, drawn with matplotlib's Agg backend.

Every function builds a :class:`matplotlib.figure.Figure` attached to a
:class:`~matplotlib.backends.backend_agg.FigureCanvasAgg` directly, without pyplot: no global
backend switch, nothing registered with pyplot's figure manager, so nothing to close and no
figure leaks into a user's interactive session.

The plotting functions take ``runs``, a mapping ``label -> SimResult`` (a bare
:class:`~arm3dof.simulate.SimResult` is accepted too); run ``run_index`` of each batch is
drawn, and several runs are overlaid, each controller in a fixed colour (PID, SMC and STSMC
always get the same ones). A run that diverged is drawn only up to its divergence, ended
with a cross, and its legend entry says when it diverged.

Example:
    >>> figs = write_figure_set({"PID": pid, "SMC": smc, "STSMC": stsmc}, "out/")
"""

from __future__ import annotations

import io
import logging
import math
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.artist import Artist
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.ticker import MaxNLocator

from arm3dof.outputs import atomic_write_bytes
from arm3dof.simulate import SimResult

__all__ = [
    "CONTROLLER_COLORS",
    "DEFAULT_DPI",
    "controller_color",
    "plot_convergence",
    "plot_errors",
    "plot_overview",
    "plot_positions",
    "plot_sliding",
    "plot_torques",
    "plot_velocities",
    "save_figure",
    "write_figure_set",
]

logger = logging.getLogger(__name__)

#: Resolution of written figures [dots per inch].
DEFAULT_DPI = 100

#: Fixed colour of each controller law (keys upper-case).
CONTROLLER_COLORS: dict[str, str] = {
    "PID": "#1f77b4",  # blue
    "SMC": "#ff7f0e",  # orange
    "STSMC": "#2ca02c",  # green
}

#: Colours handed out, in order, to labels that are not a known controller.
_FALLBACK_COLORS: tuple[str, ...] = (
    "#d62728", "#9467bd", "#8c564b", "#e377c2", "#7f7f7f", "#bcbd22", "#17becf",
)

_REF_STYLE: dict[str, Any] = {"color": "black", "linestyle": "--", "linewidth": 1.2}

_DIVERGED_GID = "arm3dof-diverged"

#: Maximum number of subplot columns in a per-joint grid.
_MAX_COLS = 3

JointSelector = int | str | Sequence[int | str] | None
Runs = Mapping[str, SimResult] | SimResult


# ----------------------------------------------------------------------------- helpers


def _normalise(name: str) -> str:
    return "".join(ch for ch in name.upper() if ch.isalnum())


def controller_color(label: str, controller: str = "") -> str | None:
    """The fixed colour of a controller, or None if neither name is a known law.

    Args:
        label: the run's label (e.g. ``"STSMC"``, ``"smc"``, ``"Super-twisting"`` is unknown).
        controller: the run's ``SimResult.controller``, tried when the label is unknown.

    Returns:
        A matplotlib colour string, or None.
    """
    for name in (label, controller):
        key = _normalise(name)
        if key in CONTROLLER_COLORS:
            return CONTROLLER_COLORS[key]
        for law in ("STSMC", "SMC", "PID"):  # longest first: "STSMC" contains "SMC"
            if key.startswith(law):
                return CONTROLLER_COLORS[law]
    return None


def _as_runs(runs: Runs) -> dict[str, SimResult]:
    if isinstance(runs, SimResult):
        return {runs.controller or "run": runs}
    out = dict(runs)
    if not out:
        raise ValueError("runs is empty: give at least one label -> SimResult")
    for label, res in out.items():
        if not isinstance(res, SimResult):
            raise TypeError(f"runs[{label!r}] is {type(res).__name__}, not SimResult")
    return out


def _colors(runs: Mapping[str, SimResult]) -> dict[str, str]:
    colors: dict[str, str] = {}
    used = set()
    for label, res in runs.items():
        c = controller_color(label, res.controller)
        if c is not None and c not in used:
            colors[label] = c
            used.add(c)
    spare = [c for c in (*_FALLBACK_COLORS, *CONTROLLER_COLORS.values()) if c not in used]
    i = 0
    for label in runs:
        if label not in colors:
            colors[label] = spare[i % len(spare)]
            i += 1
    return colors


def _n_joints(runs: Mapping[str, SimResult]) -> int:
    ns = {res.u.shape[-1] for res in runs.values()}
    if len(ns) != 1:
        raise ValueError(f"runs have different numbers of joints: {sorted(ns)}")
    return ns.pop()


def _joint_names(res: SimResult, n: int) -> list[str]:
    names = list(res.joint_names)
    if len(names) != n:
        return [f"joint {j + 1}" for j in range(n)]
    return names


def _select_joints(joint: JointSelector, names: Sequence[str]) -> list[int]:
    if joint is None:
        return list(range(len(names)))
    items = [joint] if isinstance(joint, (int, str, np.integer)) else list(joint)
    out = []
    for item in items:
        if isinstance(item, str):
            if item not in names:
                raise ValueError(f"unknown joint {item!r}; joints are {list(names)}")
            out.append(list(names).index(item))
        else:
            j = int(item)
            if not -len(names) <= j < len(names):
                raise IndexError(f"joint index {j} out of range for {len(names)} joints")
            out.append(j % len(names))
    if not out:
        raise ValueError("no joint selected")
    return out


def _check_index(runs: Mapping[str, SimResult], run_index: int) -> None:
    for label, res in runs.items():
        if not -res.batch <= run_index < res.batch:
            raise IndexError(f"run_index {run_index} out of range for {label!r} "
                             f"(batch of {res.batch})")


def _cut(res: SimResult, run_index: int) -> tuple[int, str]:
    """Number of samples to draw and the legend suffix, for a possibly diverged run."""
    n = res.t.shape[0]
    if not bool(res.diverged[run_index]):
        return n, ""
    at = float(res.diverged_at[run_index])
    if math.isfinite(at):
        n = int(np.searchsorted(res.t, at, side="right"))
        return max(n, 1), f" (diverged at {at:.3g} s)"
    return n, " (diverged)"


def _new_figure(width: float, height: float) -> Figure:
    fig = Figure(figsize=(width, height), layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def _grid(n: int) -> tuple[int, int]:
    ncols = min(n, _MAX_COLS)
    return math.ceil(n / ncols), ncols


def _joint_axes(fig: Figure, n: int) -> list[Axes]:
    nrows, ncols = _grid(n)
    axes = []
    first: Axes | None = None
    for k in range(n):
        ax = fig.add_subplot(nrows, ncols, k + 1, sharex=first)
        first = first or ax
        axes.append(ax)
    return axes


def _title(runs: Mapping[str, SimResult], what: str) -> str:
    scenarios = {res.scenario for res in runs.values() if res.scenario}
    return f"{what} — {scenarios.pop()}" if len(scenarios) == 1 else what


def _draw(ax: Axes, t: np.ndarray, y: np.ndarray, n: int, color: str, label: str,
          diverged: bool) -> Line2D:
    y = np.asarray(y[:n], dtype=float)
    y = np.where(np.isfinite(y), y, np.nan)
    kw: dict[str, Any] = {}
    if diverged:
        kw["gid"] = _DIVERGED_GID
        finite = np.flatnonzero(np.isfinite(y))
        if finite.size:
            kw.update(marker="x", markevery=[int(finite[-1])], markersize=8)
    (line,) = ax.plot(t[:n], y, color=color, linewidth=1.4, label=label, **kw)
    return line


def _limit_diverged(ax: Axes, lines: Sequence[Line2D]) -> None:
    """Keep a diverged run from squashing the others: y-limits follow the runs that did not
    diverge (and the reference), widened to show the diverged one up to one extra span on
    either side; beyond that its line runs off the axes."""
    div = [ln for ln in lines if ln.get_gid() == _DIVERGED_GID]
    ok = [ln for ln in lines if ln.get_gid() != _DIVERGED_GID]
    if not div or not ok:
        return
    ys = [np.asarray(ln.get_ydata(), dtype=float) for ln in ok]
    y = np.concatenate(ys)
    y = y[np.isfinite(y)]
    if y.size == 0:
        return
    lo, hi = float(y.min()), float(y.max())
    span = hi - lo if hi > lo else max(abs(hi), 1.0)
    yd = np.concatenate([np.asarray(ln.get_ydata(), dtype=float) for ln in div])
    yd = yd[np.isfinite(yd)]
    if yd.size:
        lo = max(min(lo, float(yd.min())), lo - span)
        hi = min(max(hi, float(yd.max())), hi + span)
    pad = 0.05 * (hi - lo)
    ax.set_ylim(lo - pad, hi + pad)


def _unique_refs(runs: Mapping[str, SimResult], attr: str) -> list[tuple[str, SimResult]]:
    refs: list[tuple[str, SimResult]] = []
    for label, res in runs.items():
        r = getattr(res, attr)
        same = any(
            getattr(o, attr).shape == r.shape and o.t.shape == res.t.shape
            and np.allclose(getattr(o, attr), r, equal_nan=True) and np.allclose(o.t, res.t)
            for _, o in refs
        )
        if not same:
            refs.append((label, res))
    return refs


def _draw_refs(ax: Axes, refs: Sequence[tuple[str, SimResult]], attr: str, j: int) -> None:
    for i, (rlabel, rres) in enumerate(refs):
        lab = "reference" if len(refs) == 1 else f"reference ({rlabel})"
        style = _REF_STYLE if i == 0 else {**_REF_STYLE, "linestyle": ":"}
        ax.plot(rres.t, getattr(rres, attr)[:, j], label=lab, zorder=3, **style)


def _legend(fig: Figure, axes: Sequence[Axes]) -> None:
    handles: dict[str, Artist] = {}
    for ax in axes:
        for h, lab in zip(*ax.get_legend_handles_labels(), strict=True):
            handles.setdefault(lab, h)
    if handles:
        fig.legend(list(handles.values()), list(handles.keys()), loc="outside lower center",
                   ncols=min(len(handles), 4), frameon=False)


def _per_joint_figure(runs: Runs, *, attr: str, ref_attr: str | None, ylabel: str,
                      what: str, joint: JointSelector, run_index: int,
                      require_s: bool = False) -> Figure:
    rs = _as_runs(runs)
    _check_index(rs, run_index)
    nj = _n_joints(rs)
    first = next(iter(rs.values()))
    names = _joint_names(first, nj)
    joints = _select_joints(joint, names)
    colors = _colors(rs)
    drawn = {lab: res for lab, res in rs.items() if getattr(res, attr) is not None}
    if require_s and not drawn:
        raise ValueError("no run has a sliding variable s (PID has none)")

    nrows, ncols = _grid(len(joints))
    fig = _new_figure(min(4.2 * ncols, 14.0), 2.8 * nrows + 0.9)
    axes = _joint_axes(fig, len(joints))
    refs = _unique_refs(rs, ref_attr) if ref_attr else []
    for k, (ax, j) in enumerate(zip(axes, joints, strict=True)):
        if ref_attr:
            _draw_refs(ax, refs, ref_attr, j)
        for label, res in drawn.items():
            n, note = _cut(res, run_index)
            _draw(ax, res.t, getattr(res, attr)[run_index, :, j], n, colors[label],
                  label + note, bool(res.diverged[run_index]))
        _limit_diverged(ax, ax.lines)
        ax.set_title(names[j])
        ax.set_ylabel(ylabel)
        if k + ncols >= len(joints):
            ax.set_xlabel("time [s]")
        ax.grid(True, alpha=0.3)
        ax.margins(x=0)
    fig.suptitle(_title(rs, what))
    _legend(fig, axes)
    return fig


# ----------------------------------------------------------------------------- figures


def plot_positions(runs: Runs, joint: JointSelector = None, *, run_index: int = 0) -> Figure:
    """Joint positions against the reference, one subplot per joint.

    Args:
        runs: label -> result; several are overlaid in their controller colours.
        joint: joint(s) to draw, by index or name; None draws all.
        run_index: which run of each batch to draw.

    Returns:
        A figure with one axes per joint: per axes one line per run [rad] and the dashed
        reference [rad] (one per distinct reference) against time [s].
    """
    return _per_joint_figure(runs, attr="q", ref_attr="q_ref", ylabel="position [rad]",
                             what="Joint positions", joint=joint, run_index=run_index)


def plot_velocities(runs: Runs, joint: JointSelector = None, *, run_index: int = 0) -> Figure:
    """Joint velocities [rad/s] against the reference velocity, one subplot per joint.

    Args:
        runs: label -> result; several are overlaid in their controller colours.
        joint: joint(s) to draw, by index or name; None draws all.
        run_index: which run of each batch to draw.

    Returns:
        A figure with one axes per joint (runs plus the dashed reference).
    """
    return _per_joint_figure(runs, attr="v", ref_attr="v_ref", ylabel="velocity [rad/s]",
                             what="Joint velocities", joint=joint, run_index=run_index)


def plot_torques(runs: Runs, joint: JointSelector = None, *, run_index: int = 0) -> Figure:
    """Controller torques [N·m], one subplot per joint.

    Args:
        runs: label -> result; several are overlaid in their controller colours.
        joint: joint(s) to draw, by index or name; None draws all.
        run_index: which run of each batch to draw.

    Returns:
        A figure with one axes per joint, one line per run.
    """
    return _per_joint_figure(runs, attr="u", ref_attr=None, ylabel="torque [N·m]",
                             what="Control torques", joint=joint, run_index=run_index)


def plot_errors(runs: Runs, joint: JointSelector = None, *, run_index: int = 0) -> Figure:
    """Tracking errors ``e = q − q_ref`` [rad], one subplot per joint.

    Args:
        runs: label -> result; several are overlaid in their controller colours.
        joint: joint(s) to draw, by index or name; None draws all.
        run_index: which run of each batch to draw.

    Returns:
        A figure with one axes per joint, one line per run.
    """
    return _per_joint_figure(runs, attr="e", ref_attr=None, ylabel="error [rad]",
                             what="Tracking errors", joint=joint, run_index=run_index)


def plot_sliding(runs: Runs, joint: JointSelector = None, *, run_index: int = 0) -> Figure:
    """Sliding variables ``s = c∘e + ė`` [rad/s], one subplot per joint.

    Runs without a sliding variable (PID) are left out.

    Args:
        runs: label -> result.
        joint: joint(s) to draw, by index or name; None draws all.
        run_index: which run of each batch to draw.

    Returns:
        A figure with one axes per joint, one line per run that has ``s``.

    Raises:
        ValueError: if no run has a sliding variable.
    """
    return _per_joint_figure(runs, attr="s", ref_attr=None, ylabel="sliding variable [rad/s]",
                             what="Sliding variables", joint=joint, run_index=run_index,
                             require_s=True)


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
        color = controller_color(label) or (CONTROLLER_COLORS["PID"] if len(series) == 1
                                            else next(spare))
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


def plot_overview(runs: Runs, *, run_index: int = 0) -> Figure:
    """One combined figure: rows positions / torques / errors, one column per joint.

    Args:
        runs: label -> result; several are overlaid in their controller colours.
        run_index: which run of each batch to draw.

    Returns:
        A figure with ``3 × n`` axes (row-major: positions of joints 1..n, then torques,
        then errors); the position row also shows the dashed reference.
    """
    rs = _as_runs(runs)
    _check_index(rs, run_index)
    nj = _n_joints(rs)
    names = _joint_names(next(iter(rs.values())), nj)
    colors = _colors(rs)
    rows = (("q", "q_ref", "position [rad]"), ("u", None, "torque [N·m]"),
            ("e", None, "error [rad]"))
    width = min(3.6 * nj, 17.0)
    narrow = width / nj < 3.0  # inches per column: thin out the time ticks
    fig = _new_figure(width, 7.6)
    gs = fig.add_gridspec(len(rows), nj)
    axes: list[Axes] = []
    refs = _unique_refs(rs, "q_ref")
    for r, (attr, ref_attr, ylabel) in enumerate(rows):
        for j in range(nj):
            ax = fig.add_subplot(gs[r, j], sharex=axes[0] if axes else None)
            axes.append(ax)
            if ref_attr:
                _draw_refs(ax, refs, ref_attr, j)
            for label, res in rs.items():
                n, note = _cut(res, run_index)
                _draw(ax, res.t, getattr(res, attr)[run_index, :, j], n, colors[label],
                      label + note, bool(res.diverged[run_index]))
            _limit_diverged(ax, ax.lines)
            if narrow:
                ax.xaxis.set_major_locator(MaxNLocator(nbins=4, steps=[1, 2, 5, 10]))
            if r == 0:
                ax.set_title(names[j])
            if j == 0 or nj <= 4:
                ax.set_ylabel(ylabel)
            if r == len(rows) - 1:
                ax.set_xlabel("time [s]")
            ax.grid(True, alpha=0.3)
            ax.margins(x=0)
    fig.suptitle(_title(rs, "Overview"))
    _legend(fig, axes)
    return fig


# ----------------------------------------------------------------------------- writing


def save_figure(fig: Figure, path: str | os.PathLike[str], dpi: int = DEFAULT_DPI) -> Path:
    """Write a figure atomically: to a temporary file in the same directory, then rename.

    A reader never sees a partial file, and an interrupted write leaves nothing behind.
    The format follows the suffix of ``path`` (PNG when there is none).

    Args:
        fig: the figure.
        path: destination file; its directory is created if needed.
        dpi: resolution [dots per inch].

    Returns:
        The destination path.
    """
    dest = Path(path)
    fmt = dest.suffix.lstrip(".").lower() or "png"
    buf = io.BytesIO()
    fig.savefig(buf, format=fmt, dpi=dpi)
    atomic_write_bytes(dest, buf.getvalue())
    logger.debug("wrote %s (%d bytes)", dest, dest.stat().st_size)
    return dest


def write_figure_set(runs: Runs, out_dir: str | os.PathLike[str], prefix: str = "", *,
                     run_index: int = 0, dpi: int = DEFAULT_DPI) -> list[Path]:
    """Write the figure set as PNGs, each atomically.

    Files: ``positions.png``, ``torques.png``, ``velocities.png``, ``errors.png``,
    ``sliding.png`` (only when some run has a sliding variable) and ``overview.png``, each
    name preceded by ``prefix``.

    Args:
        runs: label -> result; several are overlaid.
        out_dir: output directory, created if needed.
        prefix: prepended to each file name (e.g. ``"step_"``).
        run_index: which run of each batch to draw.
        dpi: resolution [dots per inch].

    Returns:
        The written paths, in the order above.
    """
    rs = _as_runs(runs)
    out = Path(out_dir)
    makers = [
        ("positions", plot_positions),
        ("torques", plot_torques),
        ("velocities", plot_velocities),
        ("errors", plot_errors),
    ]
    if any(res.s is not None for res in rs.values()):
        makers.append(("sliding", plot_sliding))
    paths = []
    for name, make in makers:
        paths.append(save_figure(make(rs, run_index=run_index), out / f"{prefix}{name}.png",
                                 dpi=dpi))
    paths.append(save_figure(plot_overview(rs, run_index=run_index),
                             out / f"{prefix}overview.png", dpi=dpi))
    logger.info("wrote %d figures to %s", len(paths), out)
    return paths
