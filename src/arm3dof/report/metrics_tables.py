"""The report's metrics section: the summary table (cost J per controller) and the per-joint
metrics table of every controller, with the figures a preset reports for the law beside
the run's own where they belong (:meth:`_RunInfo.reported`).
"""

from __future__ import annotations

import html
import math
from collections.abc import Mapping
from typing import Any

from .markup import _cell, _g, _item, _num, _unit
from .rundir import _RunInfo

__all__: list[str] = []

#: Step figures: metrics key, column label, unit, decimals; a preset may report these.
_STEP_COLUMNS: tuple[tuple[str, str, str, int], ...] = (
    ("rise_time", "rise", "s", 4),
    ("settling_time", "settling", "s", 4),
    ("overshoot", "overshoot", "%", 3),
    ("undershoot", "undershoot", "%", 3),
)
#: Per-joint effort figures: metrics key, column label, unit, decimals.
_EFFORT_COLUMNS: tuple[tuple[str, str, str, int], ...] = (
    ("iae", "IAE", "rad·s", 4),
    ("peak_torque", "peak |u|", "N·m", 2),
    ("chattering", "chattering TV(u)", "N·m/s", 1),
)


def _metrics_section(info: _RunInfo, runs: Mapping[str, Mapping[str, Any]]) -> str:
    out = [_summary_table(info, runs)]
    first: Mapping[str, Any] | None = None
    for key, m in runs.items():
        reported = info.reported(key)
        first = first or reported
        out.append(f"<h3>{html.escape(info.labels[key])}</h3>")
        out.append(_controller_table(info, m, reported))
    osc = _oscillation_table(info, runs)
    if osc:
        out.append("<h3>Steady-state oscillation</h3>")
        out.append(osc)
    notes = ["— : not defined, e.g. the response did not settle within the 2 % band by the "
             "end of the run. IAE = ∫|e| dt; TV(u) = Σ|Δu| / T, the torque's total variation "
             "per second; J = ∫(Σ|e| + w Σ|u − u(T)|) dt (4.25)."]
    if first is not None:
        words = first.get("note")
        label = first.get("label")
        note = ("Italic columns: " + (words if isinstance(words, str) and words else
                                      f"the values {label} reports") + ".")
        duration = first.get("duration")
        if (info.duration is not None and isinstance(duration, int | float)
                and info.duration < duration):
            note += (f" This run lasts {_g(info.duration)} s only: a settling time "
                     "beyond it cannot be measured.")
        notes.append(note)
    out.extend(f'<p class="note">{html.escape(n)}</p>' for n in notes)
    return "\n".join(out)


def _summary_table(info: _RunInfo, runs: Mapping[str, Mapping[str, Any]]) -> str:
    rows = []
    for key, m in runs.items():
        iae = [x for x in m.get("iae") or [] if isinstance(x, int | float)]
        peak = [x for x in m.get("peak_torque") or [] if isinstance(x, int | float)]
        diverged = m.get("diverged") is True
        status = '<td class="bad">diverged</td>' if diverged else "<td>ok</td>"
        rows.append(
            f"<tr><th>{html.escape(info.labels[key])}</th>{_cell(m.get('cost'), 4)}"
            f"{_cell(m.get('w'), 3)}{_cell(sum(iae) if iae else None, 4)}"
            f"{_cell(max(peak) if peak else None, 2)}{status}</tr>"
        )
    head = ("<tr><th>controller</th><th>cost J (4.25)</th><th>w</th>"
            "<th>Σ IAE [rad·s]</th><th>max peak |u| [N·m]</th><th>run</th></tr>")
    return (f'<table class="summary-table"><thead>{head}</thead>'
            f"<tbody>{''.join(rows)}</tbody></table>")


def _controller_table(info: _RunInfo, m: Mapping[str, Any],
                      reported: Mapping[str, Any] | None) -> str:
    steps = m.get("step") or []
    names = m.get("joint_names") or info.joints
    n = max(len(steps), len(names) if isinstance(names, list) else 0)
    metrics = None if reported is None else reported.get("metrics")
    ref = metrics if isinstance(metrics, Mapping) else None
    if ref is not None and reported is not None:
        heading = html.escape(str(reported.get("label") or "reported"))
        top = "".join(f'<th colspan="2">{_unit(label, unit)}</th>'
                      for _, label, unit, _ in _STEP_COLUMNS)
        top += "".join(f'<th rowspan="2">{_unit(label, unit)}</th>'
                       for _, label, unit, _ in _EFFORT_COLUMNS)
        sub = f'<th>run</th><th class="reported">{heading}</th>' * len(_STEP_COLUMNS)
        head = f'<tr><th rowspan="2">joint</th>{top}</tr><tr>{sub}</tr>'
    else:
        head = "<tr><th>joint</th>" + "".join(
            f"<th>{_unit(label, unit)}</th>" for _, label, unit, _ in
            (*_STEP_COLUMNS, *_EFFORT_COLUMNS)) + "</tr>"
    rows = []
    for j in range(n):
        step = _item(steps, j)
        step = step if isinstance(step, Mapping) else {}
        name = _item(names, j)
        cells = [f"<th>{html.escape(str(name) if name is not None else f'joint {j + 1}')}</th>"]
        for key, _, _, digits in _STEP_COLUMNS:
            cells.append(_cell(step.get(key), digits))
            if ref is not None:
                cells.append(_cell(_item(ref.get(key), j), digits, "num reported"))
        for key, _, _, digits in _EFFORT_COLUMNS:
            cells.append(_cell(_item(m.get(key), j), digits))
        rows.append("<tr>" + "".join(cells) + "</tr>")
    width = 1 + len(_STEP_COLUMNS) * (2 if ref is not None else 1) + len(_EFFORT_COLUMNS)
    cost = (f"cost J (4.25) = <strong>{_num(m.get('cost'), 4)}</strong> with w = "
            f"{_num(m.get('w'), 3)}")
    if m.get("diverged") is True:
        cost += ' · <span class="bad">the run diverged</span>'
    return (f'<div class="wide"><table class="metrics"><thead>{head}</thead>'
            f'<tbody>{"".join(rows)}</tbody>'
            f'<tfoot><tr><td colspan="{width}">{cost}</td></tr></tfoot></table></div>')


def _oscillation_table(info: _RunInfo, runs: Mapping[str, Mapping[str, Any]]) -> str:
    """Per controller and joint: dominant frequency, amplitudes of s and u, the torque's
    high-frequency share, and the predicted limit cycle where there is one ("" when no
    run oscillates)."""
    rows = []
    cutoff = start = None
    predicted = any(isinstance(m.get("limit_cycle_prediction"), list) for m in runs.values())
    for key, m in runs.items():
        osc = m.get("oscillation")
        if not isinstance(osc, Mapping) or not any(
                isinstance(f, int | float) and math.isfinite(f)
                for f in osc.get("frequency") or []):
            continue  # no periodic oscillation after settling
        cutoff, start = osc.get("cutoff"), osc.get("start")
        cycles = m.get("limit_cycle_prediction")
        names = m.get("joint_names") or info.joints
        for j, name in enumerate(names):
            cells = [f"<th>{html.escape(info.labels[key]) if j == 0 else ''}</th>",
                     f"<td>{html.escape(str(name))}</td>",
                     _cell(_item(osc.get("frequency"), j), 2),
                     _cell(_item(osc.get("amplitude_s"), j), 4),
                     _cell(_item(osc.get("amplitude_u"), j), 3),
                     _cell(100 * x if isinstance(x := _item(osc.get("hf_power"), j),
                                                 int | float) else None, 1)]
            if predicted:
                c = _item(cycles, j) if isinstance(cycles, list) else None
                c = c if isinstance(c, Mapping) else {}
                cells += [_cell(c.get("amplitude"), 4), _cell(c.get("frequency"), 2)]
            rows.append("<tr>" + "".join(cells) + "</tr>")
    if not rows:
        return ""
    head = ("<tr><th>controller</th><th>joint</th><th>f [Hz]</th><th>|s| [rad/s]</th>"
            f"<th>|u| [N·m]</th><th>power &gt; {_num(cutoff, 0)} Hz [%]</th>")
    if predicted:
        head += "<th>predicted |s| [rad/s]</th><th>predicted f [Hz]</th>"
    note = (f"FFT of s and u from t = {_num(start, 2)} s (after settling); |x| = √2 RMS of the "
            "detrended signal." + (" Predicted: the describing function of the law with the "
                                   "actuator lag and the hold delay h/2, each joint alone."
                                   if predicted else ""))
    return (f'<div class="wide"><table class="metrics"><thead>{head}</tr></thead>'
            f'<tbody>{"".join(rows)}</tbody></table></div><p class="note">'
            f"{html.escape(note)}</p>")
