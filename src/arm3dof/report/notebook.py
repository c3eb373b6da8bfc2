"""What an ``Experiment`` shows in Jupyter (its ``_repr_html_``): the cost of each controller,
then each one's per-joint metrics, in the plain tables of :mod:`arm3dof.util.htmltable`.
The experiment is read by attribute (nothing here imports the studies)."""

from __future__ import annotations

import html
from typing import Any

from ..util.htmltable import Cell, html_table

__all__ = ["experiment_html"]

def experiment_html(exp: Any) -> str:
    """An experiment (:class:`~arm3dof.studies.experiment.Experiment`) in a notebook: the cost
    of each controller, then each controller's per-joint metrics table."""
    labels = {name: _label(exp, name) for name in exp.metrics}
    rows: list[list[Cell]] = []
    for name, m in exp.metrics.items():
        rows.append([labels[name], (m.cost, 4), (m.w, 3), (sum(m.iae), 4),
                     (max(m.peak_torque, default=float("nan")), 2),
                     "diverged" if m.diverged else "ok"])
    robot = getattr(getattr(exp, "robot", None), "name", "")
    scenario = getattr(getattr(exp, "scenario", None), "name", "")
    title = " · ".join(x for x in (scenario, robot) if x) or "experiment"
    out = [html_table(title, ["controller", "cost J", "w", "Σ IAE [rad·s]",
                              "max peak |u| [N·m]", "run"], rows)]
    for name, m in exp.metrics.items():
        out.append(f"<h4>{html.escape(labels[name])}</h4>")
        out.append(m._repr_html_())
    return "\n".join(out)


def _label(exp: Any, name: str) -> str:
    cls = getattr(exp, "controllers", {}).get(name)
    display = getattr(cls, "display_name", None)
    return str(display()) if callable(display) else str(name)
