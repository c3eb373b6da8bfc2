"""Drawing shared by the figures: a figure on an Agg canvas (no pyplot), the grid of per-joint
axes, the run lines (a diverged one ended with a cross), the dashed references, the title and
the figure legend."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from matplotlib.artist import Artist
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from arm3dof.simulate import SimResult

from .content import MARK, REFERENCE, RUN, legend_columns, legend_order
from .content import figure_title as _title
from .content import grid_shape as _grid
from .content import unique_refs as _unique_refs
from .style import _REF_STYLE

__all__ = ["_grid", "_title", "_unique_refs"]

_DIVERGED_GID = "arm3dof-diverged"
_REFERENCE_GID = "arm3dof-reference"



def _new_figure(width: float, height: float, fixed: bool = False) -> Figure:
    """A figure [inches] on an Agg canvas; ``fixed``: without a layout engine (the axes are
    placed by :func:`.layout.fit_grid`), else with matplotlib's constrained layout."""
    fig = Figure(figsize=(width, height), layout=None if fixed else "constrained")
    FigureCanvasAgg(fig)
    return fig


def _joint_axes(fig: Figure, n: int) -> list[Axes]:
    nrows, ncols = _grid(n)
    axes = []
    first: Axes | None = None
    for k in range(n):
        ax = fig.add_subplot(nrows, ncols, k + 1, sharex=first)
        first = first or ax
        axes.append(ax)
    return axes


def _draw(ax: Axes, t: np.ndarray, y: np.ndarray, n: int, color: str, label: str,
          diverged: bool, style: tuple[Any, float] = ("-", 1.4)) -> Line2D:
    y = np.asarray(y[:n], dtype=float)
    y = np.where(np.isfinite(y), y, np.nan)
    kw: dict[str, Any] = {}
    if diverged:
        kw["gid"] = _DIVERGED_GID
        finite = np.flatnonzero(np.isfinite(y))
        if finite.size:
            kw.update(marker="x", markevery=[int(finite[-1])], markersize=8)
    (line,) = ax.plot(t[:n], y, color=color, linestyle=style[0], linewidth=style[1],
                      label=label, **kw)
    return line


def _draw_refs(ax: Axes, refs: Sequence[tuple[str, SimResult]], attr: str, j: int) -> None:
    for i, (rlabel, rres) in enumerate(refs):
        lab = "reference" if len(refs) == 1 else f"reference ({rlabel})"
        style = _REF_STYLE if i == 0 else {**_REF_STYLE, "linestyle": ":"}
        ax.plot(rres.t, getattr(rres, attr)[:, j], label=lab, zorder=3, gid=_REFERENCE_GID,
                **style)


def _legend(fig: Figure, axes: Sequence[Axes]) -> None:
    """One legend under the figure (:func:`.content.legend_order`): the runs, then the
    references (lines of the gid :data:`_REFERENCE_GID`), then the marks (patches and
    collections)."""
    items: list[tuple[str, int]] = []
    handles: list[Artist] = []
    for ax in axes:
        for h, lab in zip(*ax.get_legend_handles_labels(), strict=True):
            group = (MARK if not isinstance(h, Line2D) else
                     REFERENCE if h.get_gid() == _REFERENCE_GID else RUN)
            items.append((lab, group))
            handles.append(h)
    order = legend_order(items)
    if not order:
        return
    per_row = legend_columns(fig.get_figwidth())
    fig.legend([handles[i] for i in order], [items[i][0] for i in order],
               loc="outside lower center" if fig.get_layout_engine() else "lower center",
               borderaxespad=0.0, ncols=min(len(order), per_row), frameon=False)
