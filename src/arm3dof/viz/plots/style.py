"""The look of the figures' runs: their colours (from :mod:`arm3dof.viz.colors`, shared with
the 3-D scene), their line styles, and the style of the reference lines."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from arm3dof.simulate.result import SimResult

from ..colors import CONTROLLER_COLORS, SINGLE_COLOR, controller_color, run_colors

__all__ = ["CONTROLLER_COLORS", "LINE_STYLES", "SINGLE_COLOR", "controller_color"]


#: The marks' colours and opacities: the disturbance windows, the 2 % band, the zoomed span
#: in an inset; the torque limit's colour, dashes (matplotlib's ``(offset, on-off)`` [line
#: widths]) and width [pt]; the inset's frame and text.
DISTURBANCE = ("#f4a261", 0.25)
BAND = ("#2a9d8f", 0.2)
ZOOM_SHADE = ("#adb5bd", 0.35)
LIMIT: tuple[str, Any, float] = ("#9b2226", (0, (1.2, 1.6)), 1.3)
INSET_EDGE = "#6c757d"
INSET_TEXT = "#495057"

#: Legend labels of the marks.
DISTURBANCE_LABEL = "disturbance"
BAND_LABEL = "2 % band"
LIMIT_LABEL = "torque limit"
PEAK_LABEL = "peak |u|"

_REF_STYLE: dict[str, Any] = {"color": "black", "linestyle": "--", "linewidth": 1.2}

#: Line style and width of the runs, by their order in ``runs`` (cycled): overlapping curves
#: stay apart by their dashes, not by colour alone (the first, solid, is the widest, so the
#: dashed ones drawn over it leave it visible).
LINE_STYLES: tuple[tuple[Any, float], ...] = (
    ("-", 2.0),
    ((0, (5.0, 1.8)), 1.6),
    ((0, (6.0, 1.6, 1.4, 1.6)), 1.6),
    ((0, (1.3, 1.3)), 1.8),
    ((0, (9.0, 2.0)), 1.4),
    ((0, (4.0, 1.5, 1.2, 1.5, 1.2, 1.5)), 1.4),
)


def _styles(runs: Mapping[str, SimResult]) -> dict[str, tuple[Any, float]]:
    """Line style and width of each run, by its position in ``runs`` (the same in every
    figure of a set, also where a run is left out)."""
    return {label: LINE_STYLES[i % len(LINE_STYLES)] for i, label in enumerate(runs)}


def _colors(runs: Mapping[str, SimResult]) -> dict[str, str]:
    """Each run's colour (:func:`arm3dof.viz.colors.run_colors`: the scene's too)."""
    labels = list(runs)
    return dict(zip(labels, run_colors(labels, [runs[k].controller for k in labels]),
                    strict=True))
