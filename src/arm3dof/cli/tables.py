"""The plain-text tables the commands print: per-joint metrics, a preset's reported figures beside
ours, and a sweep's summary."""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

from .common import fmt

if TYPE_CHECKING:
    from ..studies.experiment import Experiment

__all__ = ["metrics_table", "oscillation_table", "reported_comparison", "sweep_table"]


def metrics_table(exp: Experiment) -> str:
    """The per-joint metrics of every controller of an experiment."""
    lines = []
    labels = {name: exp.controllers[name].display_name() if name in exp.controllers else name
              for name in exp.metrics}
    cw = max(10, *(len(x) for x in labels.values()))
    jw = max(10, *(len(j) for m in exp.metrics.values() for j in m.joint_names))
    head = (f"{'controller':<{cw}} {'joint':<{jw}} {'rise [s]':>9} {'settle [s]':>10} "
            f"{'over [%]':>9} {'under [%]':>9} {'IAE [rad·s]':>11} {'peak|u| [N·m]':>13} "
            f"{'TV(u) [N·m/s]':>13}")
    lines.append(head)
    lines.append("-" * len(head))
    limited = any(any(x > 0 for x in m.saturated) for m in exp.metrics.values())
    if limited:
        lines[0] += f" {'at limit [s]':>12}"
        lines[1] = "-" * len(lines[0])
    for name, m in exp.metrics.items():
        label = labels[name]
        for j, (jn, st) in enumerate(zip(m.joint_names, m.step, strict=True)):
            lines.append(
                f"{label if j == 0 else '':<{cw}} {jn:<{jw}} {fmt(st.rise_time):>9} "
                f"{fmt(st.settling_time):>10} {fmt(st.overshoot, 3):>9} "
                f"{fmt(st.undershoot, 3):>9} {fmt(m.iae[j]):>11} {fmt(m.peak_torque[j], 2):>13} "
                f"{fmt(m.chattering[j], 1):>13}"
                + (f" {fmt(m.saturated[j], 2):>12}" if limited else "")
            )
        note = ""
        if m.diverged:
            note = f"  (diverged at t = {float(exp.results[name].diverged_at[0]):g} s)"
        lines.append(f"{'':<{cw}} cost J (4.25), w = {m.w:g}: {fmt(m.cost)}{note}")
    return "\n".join(lines)


def oscillation_table(exp: Experiment) -> str | None:
    """The steady-state oscillation of each controller that oscillates (and the predicted
    limit cycle where there is one), or None when nothing oscillates."""
    rows: list[tuple[str, str, str]] = []
    start = cutoff = None
    for name, m in exp.metrics.items():
        osc = m.oscillation
        if osc is None or not any(math.isfinite(f) for f in osc.frequency):
            continue  # no periodic oscillation after settling
        start, cutoff = osc.start, osc.cutoff
        label = exp.controllers[name].display_name() if name in exp.controllers else name
        cycles = exp.limit_cycles.get(name)
        for j, jn in enumerate(m.joint_names):
            pred = ""
            if cycles is not None:
                c = cycles[j]
                pred = ("     none" if c is None
                        else f"{fmt(c.amplitude, 4):>9} {fmt(c.frequency, 2):>8}")
            rows.append((label if j == 0 else "", jn,
                         f"{fmt(osc.frequency[j], 2):>8} {fmt(osc.amplitude_s[j], 4):>11} "
                         f"{fmt(osc.amplitude_u[j], 3):>10} "
                         f"{fmt(100 * osc.hf_power[j], 1):>9}  {pred}"))
    if not rows:
        return None
    cw = max(10, *(len(r[0]) for r in rows))  # columns as wide as the longest name
    jw = max(10, *(len(r[1]) for r in rows))
    lines = [f"{label:<{cw}} {jn:<{jw}} {rest}" for label, jn, rest in rows]
    head = (f"{'controller':<{cw}} {'joint':<{jw}} {'f [Hz]':>8} {'|s| [rad/s]':>11} "
            f"{'|u| [N·m]':>10} {f'>{cutoff:g} Hz [%]':>9}")
    if exp.limit_cycles:
        head += "  predicted |s|, f [Hz]"
    title = (f"steady-state oscillation from t = {start:g} s (FFT; |x| = √2 RMS; predicted: "
             "describing function of the law with the actuator lag)" if exp.limit_cycles
             else f"steady-state oscillation from t = {start:g} s (FFT; |x| = √2 RMS)")
    return "\n".join([title, head, "-" * len(head), *lines])


def reported_comparison(exp: Experiment, reported: Mapping[str, Mapping[str, Any]],
                        label: str) -> str:
    """This package's step figures beside a preset's reported ones, with the differences.

    Args:
        exp: the experiment. reported: controller name -> metric name (``rise_time``,
            ``settling_time``, ``overshoot``, ``undershoot``) -> per-joint values, as
            :meth:`arm3dof.presets.Preset.reported` gives them. label: the preset's label
            (the column's heading).
    """
    figures = (("rise [s]", "rise_time"), ("settle [s]", "settling_time"),
               ("over [%]", "overshoot"), ("under [%]", "undershoot"))
    jw = max(7, *(len(j) for m in exp.metrics.values() for j in m.joint_names))
    lines = [f"{'controller':<10} {'joint':<{jw}} {'figure':<11} {'arm3dof':>9} {label:>9} "
             f"{'diff':>9}"]
    lines.append("-" * len(lines[0]))
    for name, m in exp.metrics.items():
        cls = exp.controllers.get(name)
        theirs = reported.get(name)
        if cls is None or theirs is None:
            continue
        for j, st in enumerate(m.step):
            rows = [(text, getattr(st, key), theirs[key][j]) for text, key in figures
                    if key in theirs]
            for i, (text, a, b) in enumerate(rows):
                lines.append(
                    f"{cls.display_name() if j == 0 and i == 0 else '':<10} "
                    f"{m.joint_names[j] if i == 0 else '':<{jw}} {text:<11} {fmt(a):>9} "
                    f"{fmt(b):>9} "
                    f"{fmt(a - b):>9}"
                )
    return "\n".join(lines)


def sweep_table(stats: dict[str, Any], labels: dict[str, str] | None = None) -> str:
    """The per-controller summary of a sweep."""
    labels = labels or {}
    head = (f"{'controller':<10} {'failed':>8} {'diverged':>8} {'not settled':>11}  "
            f"{'settling [s] median (q25–q75)':>30}  {'overshoot [%] median (q25–q75)':>31}  "
            f"{'J median (q25–q75)':>24}")
    lines = [head, "-" * len(head)]

    def span(q: dict[str, Any], digits: int = 3) -> str:
        return f"{fmt(q['median'], digits)} ({fmt(q['q25'], digits)}–{fmt(q['q75'], digits)})"

    for name, s in stats.items():
        lines.append(
            f"{labels.get(name, name.upper()):<10} {100 * s['failure_rate']:>7.1f}% "
            f"{s['diverged']:>8d} {s['not_settled']:>11d}  {span(s['settling_time']):>30}  "
            f"{span(s['overshoot'], 2):>31}  {span(s['cost']):>24}")
    return "\n".join(lines)
