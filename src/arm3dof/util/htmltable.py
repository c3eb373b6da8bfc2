"""Plain HTML tables, what ``SimResult`` and ``RunMetrics`` show in Jupyter (their
``_repr_html_``) and the report's number format: :func:`number_text` (fixed decimals, ``—``
for a missing or NaN value, ``∞`` for infinity) and :func:`html_table`. Deterministic; no
styling (Jupyter styles a ``<table>`` itself)."""

from __future__ import annotations

import html
import math
from collections.abc import Sequence
from typing import Any

__all__ = ["Cell", "html_table", "number_text"]


def number_text(x: Any, digits: int) -> str:
    """A number for a table cell: fixed decimals, — for missing/NaN, ∞ for infinity."""
    if isinstance(x, bool) or not isinstance(x, int | float):
        return "—"
    if math.isnan(x):
        return "—"
    if math.isinf(x):
        return "∞" if x > 0 else "−∞"
    return f"{x:.{digits}f}"


#: A table cell: text (escaped), or a number with its decimals.
Cell = str | tuple[Any, int]


def _td(cell: Cell) -> str:
    if isinstance(cell, tuple):
        return f'<td style="text-align:right">{number_text(cell[0], cell[1])}</td>'
    return f"<td>{html.escape(cell)}</td>"


def html_table(caption: str, head: Sequence[str], rows: Sequence[Sequence[Cell]],
               note: str = "") -> str:
    """A ``<table>`` with a caption, a header row and rows of cells (the first cell of a row
    is its header), and an optional note under it."""
    out = ["<table>", f"<caption style=\"text-align:left\"><b>{html.escape(caption)}</b>"
           "</caption>"]
    out.append("<thead><tr>" + "".join(f"<th>{html.escape(h)}</th>" for h in head)
               + "</tr></thead><tbody>")
    for row in rows:
        first, *rest = row
        name = first if isinstance(first, str) else number_text(first[0], first[1])
        out.append(f"<tr><th style=\"text-align:left\">{html.escape(name)}</th>"
                   + "".join(_td(c) for c in rest) + "</tr>")
    out.append("</tbody></table>")
    if note:
        out.append(f"<p><small>{html.escape(note)}</small></p>")
    return "".join(out)
