"""The thesis's figure set: matplotlib figures to work with, PNG files drawn without it.

Every ``plot_*`` function builds a :class:`matplotlib.figure.Figure` attached to a
:class:`~matplotlib.backends.backend_agg.FigureCanvasAgg` directly, without pyplot: no global
backend switch, nothing registered with pyplot's figure manager, so nothing to close and no
figure leaks into a user's interactive session. :func:`write_figure_set` writes the same
figures as PNG files with arm3dof's own renderer (:mod:`arm3dof.viz.raster`, on Pillow):
the same content (axes, limits, ticks, marks, insets, legends; the pixels differ), in a
fraction of the time matplotlib takes to import and draw them.

The plotting functions take ``runs``, a mapping ``label -> SimResult`` (a bare
:class:`~arm3dof.simulate.SimResult` is accepted too); run ``run_index`` of each batch is
drawn, and several runs are overlaid, each controller in a fixed colour (PID, SMC and STSMC
always get the same ones) and each run in its own line style (solid, dashed, dash-dotted, ...),
so curves on top of each other stay apart. A run that diverged is drawn only up to its
divergence, ended with a cross, and its legend entry says when it diverged.

What the time series show (``zoom``, ``disturbance_window``):

* the time axes zoom on the transient (``zoom="auto"``, :mod:`.window`: until the runs'
  errors stay within 2 % of their excursion, rounded up), with an inset of the whole run in a
  corner that covers no data; values at ``t[0]`` (a step's torque peak) sit off the axis;
* the disturbance windows are shaded (``disturbance_window``: ``(t0, t1)`` [s] or pulses with
  ``start``/``end``/``joints``, e.g. ``scenario.disturbance.pulses``);
* positions and errors show the 2 % settling band of a step; torques show the torque limit
  (``SimResult.torque_limit``; a limit far beyond the torques is named in the axes title
  instead) and mark each run's peak ``|u|``.

The modules: ``style`` (the controllers' colours, the runs' line styles, the marks' look),
``runs`` (the ``runs`` argument: checked, joints selected, diverged runs cut), ``window``
(the zoom, the disturbance windows, the settling band), ``content`` (what an axes shows:
curves, marks, limits, the inset's corner; no matplotlib), then matplotlib's side:
``drawing`` (figures, axes, lines, references and legends), ``marks`` (the marks and the
inset as artists), ``panels`` (one time-series axes), ``joints`` (the per-joint time
series), ``overview`` (the overview and PSO convergence figures), ``layout`` (placing the
axes); and the files' side: ``rasterspec`` (the figures as data), ``raster`` (laid out and
drawn on :mod:`arm3dof.viz.raster`), ``writing`` (saving a figure, writing the figure set).

Example:
    >>> figs = write_figure_set({"PID": pid, "SMC": smc, "STSMC": stsmc}, "out/",
    ...                         disturbance_window=scenario.disturbance.pulses)
"""

from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from .joints import plot_errors, plot_positions, plot_sliding, plot_torques, plot_velocities
    from .overview import plot_convergence, plot_overview
    from .style import CONTROLLER_COLORS, LINE_STYLES, controller_color
    from .writing import DEFAULT_DPI, save_figure, write_figure_set

#: Where each name is defined: imported on first use, so that importing this package (or
#: writing the figure set) imports no matplotlib.
_WHERE = {
    "CONTROLLER_COLORS": "style", "LINE_STYLES": "style", "controller_color": "style",
    "plot_errors": "joints", "plot_positions": "joints", "plot_sliding": "joints",
    "plot_torques": "joints", "plot_velocities": "joints",
    "plot_convergence": "overview", "plot_overview": "overview",
    "DEFAULT_DPI": "writing", "save_figure": "writing", "write_figure_set": "writing",
}


def __getattr__(name: str) -> Any:
    where = _WHERE.get(name)
    if where is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    from importlib import import_module

    value = getattr(import_module(f".{where}", __name__), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted([*globals(), *_WHERE])


__all__ = [
    "CONTROLLER_COLORS",
    "DEFAULT_DPI",
    "LINE_STYLES",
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
