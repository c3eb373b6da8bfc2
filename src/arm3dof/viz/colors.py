"""The colour of each run, one source for the figures and the 3-D scene: a fixed one per
controller law that names its ``color`` (the thesis's three always get the same), others
handed out in order, never two runs of a set in the same colour."""

from __future__ import annotations

from collections.abc import Iterator, Mapping, Sequence

from arm3dof.controllers import CONTROLLERS

__all__ = ["CONTROLLER_COLORS", "FALLBACK_COLORS", "SINGLE_COLOR", "controller_color",
           "run_colors"]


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
FALLBACK_COLORS: tuple[str, ...] = (
    "#d62728", "#9467bd", "#8c564b", "#e377c2", "#7f7f7f", "#bcbd22", "#17becf",
)


def _normalise(name: str) -> str:
    return "".join(ch for ch in name.upper() if ch.isalnum())


def controller_color(label: str, controller: str = "") -> str | None:
    """The fixed colour of a controller, or None if neither name is a known law.

    Args:
        label: the run's label (e.g. ``"STSMC"``, ``"smc"``, ``"Super-twisting"`` is unknown).
        controller: the run's controller name, tried when the label is unknown.

    Returns:
        A colour ``"#rrggbb"``, or None.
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


def run_colors(labels: Sequence[str], controllers: Sequence[str] = ()) -> list[str]:
    """The colour of each of a set of runs, in order: its law's (by label, else by
    ``controllers[i]``) unless an earlier run has it, else the next unused fallback.

    Args:
        labels: the runs' labels, e.g. ``["PID", "STSMC"]``.
        controllers: the runs' controller names (optional, same length).

    Returns:
        One ``"#rrggbb"`` per run.
    """
    names = list(controllers) + [""] * (len(labels) - len(controllers))
    colors: list[str | None] = []
    used: set[str] = set()
    for label, ctrl in zip(labels, names, strict=True):
        c = controller_color(label, ctrl)
        if c is not None and c not in used:
            used.add(c)
            colors.append(c)
        else:
            colors.append(None)
    spare = [c for c in (*FALLBACK_COLORS, *CONTROLLER_COLORS.values()) if c not in used]
    out, i = [], 0
    for c in colors:
        if c is None:
            c = spare[i % len(spare)]
            i += 1
        out.append(c)
    return out
