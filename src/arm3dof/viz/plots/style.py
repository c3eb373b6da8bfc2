"""The colours of the figures: a fixed one per controller law that says its ``color`` in its
spec (the thesis's three always get the same), others handed out in order, and the style of
the reference lines."""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from typing import Any

from arm3dof.controllers import CONTROLLERS
from arm3dof.simulate.result import SimResult

__all__ = ["CONTROLLER_COLORS", "LINE_STYLES", "SINGLE_COLOR", "controller_color"]


class _LawColors(Mapping[str, str]):
    """The registered laws' fixed colours, keyed by their normalised labels (read live, so
    a plug-in registered later has its colour too)."""

    def _table(self) -> dict[str, str]:
        return {_normalise(c.display_name()): c.color for c in CONTROLLERS.values() if c.color}

    def __getitem__(self, key: str) -> str:
        return self._table()[key]

    def __iter__(self) -> Iterator[str]:
        return iter(self._table())

    def __len__(self) -> int:
        return len(self._table())


#: Fixed colour of each controller law (keys: labels upper-case, alphanumeric).
CONTROLLER_COLORS: Mapping[str, str] = _LawColors()
#: The colour of a single unnamed series (matplotlib's first).
SINGLE_COLOR = "#1f77b4"

#: Colours handed out, in order, to labels that are not a known controller.
_FALLBACK_COLORS: tuple[str, ...] = (
    "#d62728", "#9467bd", "#8c564b", "#e377c2", "#7f7f7f", "#bcbd22", "#17becf",
)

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
    table = dict(CONTROLLER_COLORS)
    laws = sorted(table, key=len, reverse=True)  # longest first (a label may extend another)
    for name in (label, controller):
        key = _normalise(name)
        if key in table:
            return table[key]
        for law in laws:
            if key.startswith(law):
                return table[law]
    return None


def _styles(runs: Mapping[str, SimResult]) -> dict[str, tuple[Any, float]]:
    """Line style and width of each run, by its position in ``runs`` (the same in every
    figure of a set, also where a run is left out)."""
    return {label: LINE_STYLES[i % len(LINE_STYLES)] for i, label in enumerate(runs)}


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
