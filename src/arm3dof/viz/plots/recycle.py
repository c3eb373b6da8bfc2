"""Drawing the next figure of a set on the figure of the previous one.

The per-joint figures of a set (positions, torques, velocities, errors, sliding variables)
have the same size and the same grid of axes. Making a matplotlib axes, with its two axes'
ticks, costs more than drawing it; so :func:`~.writing.write_figure_set` draws each of them
on the previous one's figure, emptied by :func:`empty_figure` back to what a new one is: no
lines, patches, collections or texts, no legend, the titles and labels empty, the limits
automatic and the colour cycle at its start. Kept are the axes themselves and their ticks
(made again only when a figure needs more of them); the insets (artists of their axes,
:class:`~.marks.Inset`) go with the rest and are made again. The same figure drawn on a
new or on a recycled figure gives the same pixels (tests/test_plots.py).
"""

from __future__ import annotations

from matplotlib.axes import Axes
from matplotlib.figure import Figure

__all__: list[str] = []


def _empty_axes(ax: Axes) -> None:
    for art in (*ax.lines, *ax.patches, *ax.collections, *ax.texts, *ax.images, *ax.artists):
        art.remove()  # the inset too (an artist, .marks.Inset): made again if needed
    ax.set_title("")
    ax.set_xlabel("")
    ax.set_ylabel("")
    ax.set_prop_cycle(None)
    ax.relim()
    ax.set_autoscale_on(True)


def empty_figure(fig: Figure) -> list[Axes]:
    """Empty ``fig`` for the next figure of its set (see the module).

    Returns:
        Its axes, in the order they were made.
    """
    for leg in list(fig.legends):
        leg.remove()
    if getattr(fig, "_suptitle", None) is not None:
        fig.suptitle("")
    for ax in fig.axes:
        _empty_axes(ax)
    return list(fig.axes)
