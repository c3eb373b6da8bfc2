"""HTML building blocks of the report: number formatting, table cells, units and the CSS.

Every number of the report goes through :func:`_num` (fixed decimals, ``—`` for a missing or
NaN value, ``∞`` for infinity); :data:`_CSS` is the report's only style sheet, inlined in its
``<style>``.
"""

from __future__ import annotations

import html
from typing import Any

from ..util.htmltable import number_text as _num

__all__: list[str] = []

_CSS = """
:root { color-scheme: light; }
body { margin: 0; background: #fff; color: #1f2328;
  font: 15px/1.45 system-ui, -apple-system, "Segoe UI", Roboto, Helvetica, Arial, sans-serif; }
main { max-width: 1120px; margin: 0 auto; padding: 22px 28px 48px; }
h1 { font-size: 1.65em; margin: 0 0 4px; }
h2 { font-size: 1.3em; margin: 2em 0 .5em; padding-bottom: 4px; border-bottom: 1px solid #d0d7de; }
h3 { font-size: 1.05em; margin: 1.5em 0 .35em; }
p.summary { margin: 0 0 6px; color: #3d444d; font-size: 1.05em; }
nav { font-size: .92em; margin: 8px 0 0; }
nav a { color: #0969da; text-decoration: none; margin-right: 14px; }
nav a:hover { text-decoration: underline; }
table { border-collapse: collapse; margin: .3em 0 .5em; font-variant-numeric: tabular-nums; }
th, td { border: 1px solid #d0d7de; padding: 3px 8px; vertical-align: top; }
thead th { background: #f3f5f7; font-weight: 600; text-align: center; }
div.wide { overflow-x: auto; }
table.metrics { width: 100%; }
tbody th { background: #f8f9fa; font-weight: 600; text-align: left; }
td.num { text-align: right; white-space: nowrap; }
td.reported, th.reported { color: #656d76; background: #f8f9fb; font-style: italic; }
tfoot td { background: #fbfbfc; }
table.config td { font-family: ui-monospace, SFMono-Regular, Menlo, Consolas, monospace;
  font-size: .86em; word-break: break-word; }
table.config th.group { background: #eef1f4; }
.note { color: #57606a; font-size: .9em; margin: .2em 0 .8em; }
.bad { color: #cf222e; font-weight: 600; }
figure { margin: 1.2em 0; }
figure img { display: block; max-width: 100%; height: auto; border: 1px solid #e4e7eb; }
figcaption { color: #57606a; font-size: .9em; margin-top: 4px; }
iframe.scene { display: block; width: 100%; height: 620px; border: 1px solid #d0d7de;
  background: #fff; }
pre { background: #f6f8fa; border: 1px solid #e4e7eb; padding: 10px 12px; overflow: auto;
  font-size: 12.5px; line-height: 1.4; }
details { margin: .6em 0; }
details > summary { cursor: pointer; color: #0969da; }
footer { margin-top: 3em; color: #6e7781; font-size: .85em; }
@media print { iframe.scene, nav { display: none; } main { max-width: none; } }
"""


def _g(x: float) -> str:
    return f"{x:g}"


def _cell(x: Any, digits: int, cls: str = "num") -> str:
    return f'<td class="{cls}">{_num(x, digits)}</td>'


def _item(seq: Any, j: int) -> Any:
    return seq[j] if isinstance(seq, list) and j < len(seq) else None


def _unit(label: str, unit: str) -> str:
    return f"{html.escape(label)} [{html.escape(unit)}]"
