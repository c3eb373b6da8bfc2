#!/usr/bin/env python
"""Regenerate docs/controllers.md and its figures (docs/figures/controllers_*.png).

    python scripts/controllers.py [--workers 2] [--swarm 30] [--iters 25]

All six laws (the thesis's PID, SMC, STSMC; computed torque, adaptive-gain and implicit
super-twisting) on the thesis arm: each tuned by PSO at each control period h = 0.01,
0.005, 0.001 s with the same swarm, iterations and seed, then run on the step, the
disturbance and a payload sweep (0–5 kg) with the thesis's gains (a law's defaults where the
thesis has none) and with the tuned gains; the joint-1 overshoot of explicit and implicit
super-twisting over h; and every law's defaults on every listed arm. The computations are in
scripts/_controllers_study.py, the figures in scripts/_controllers_figures.py. Every number
in the document comes from this run, and a rerun writes the same bytes except the one line
that gives the run time (10 to 15 minutes on two shared cores; ``--cache FILE`` keeps the
results to rework the text only).
"""

from __future__ import annotations

import argparse
import math
import pickle
import sys
from pathlib import Path

import numpy as np
from _controllers_figures import (
    SET_WORDS,
    figure_disturbance,
    figure_h,
    figure_payload,
    figure_pso,
    figure_step,
)
from _controllers_scalar import K1, K2, scalar_runs
from _controllers_study import (
    BY_PATH,
    CTRLS,
    FINE_H,
    GAINSETS,
    H_SCAN,
    HS,
    PAYLOADS,
    TARGET,
    THESIS_LAWS,
    Row,
    Study,
    arms,
    h_facts,
    label,
    load_arm,
    run_study,
)

import arm3dof
from arm3dof import load_scenario
from arm3dof.controllers import ASTA, get_controller
from arm3dof.controllers.design import Design
from arm3dof.controllers.gains import design_for, design_path
from arm3dof.model.dynamics import Dynamics
from arm3dof.outputs import atomic_write_text
from arm3dof.presets import get_preset
from arm3dof.scenarios import resolve_scenario

ROOT = Path(__file__).resolve().parents[1]
DOC = ROOT / "docs" / "controllers.md"
METRICS = (("rise", "rise [s]", 3, "min"), ("settle", "settling [s]", 3, "min"),
           ("overshoot", "overshoot [%]", 2, "min"), ("over_j1", "j1 over [%]", 2, "min"),
           ("steady", "steady error [rad]", 5, "min"), ("iae", "IAE [rad·s]", 4, "min"),
           ("tv", "TV(u) [N·m/s]", 1, "min"), ("peak", "peak [N·m]", 1, "min"),
           ("cost", "J", 4, "min"))


def f(x: float, d: int = 3) -> str:
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return "—"
    if abs(x) >= 1e5 or (0 < abs(x) < 10 ** -d):
        return f"{x:.2e}"
    return f"{x:.{d}f}"


def g3(x: float) -> str:
    """Three significant digits."""
    return "—" if x is None or math.isnan(x) else f"{x:.3g}"


def table(head: list[str], rows: list[list[str]], left: int = 1) -> str:
    out = ["| " + " | ".join(head) + " |",
           "|" + "|".join(":---" if i < left else "---:" for i in range(len(head))) + "|"]
    out += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(out)


def best(study: Study, attr: str, h: float, gs: str, scenario: str = "step",
         payload: float = 0.0, among: tuple[str, ...] = CTRLS) -> str:
    """The law with the smallest ``attr`` (NaN, e.g. not settled, counts as worst)."""
    vals = {n: getattr(study.row(n, h, gs, scenario, payload), attr) for n in among}
    ok = {n: v for n, v in vals.items() if not math.isnan(v)}
    return min(ok, key=lambda n: ok[n]) if ok else "none"


# ----------------------------------------------------------------------------- sections
def row_cells(r: Row) -> list[str]:
    if r.diverged:
        return ["diverged"] + ["—"] * (len(METRICS) - 1)
    return [f(getattr(r, attr), d) for attr, _, d, _ in METRICS]


def section_laws() -> list[str]:
    md = ["## The laws\n"]
    rows = []
    for n in CTRLS:
        cls = get_controller(n)
        gains = ", ".join(f"`{g}`" for g in cls.gain_names)
        published = get_preset("thesis").gains(n) is not None
        rows.append([label(n), cls.summary, gains, "yes" if published else "no"])
    md.append(table(["law", "what it does", "gains", "thesis preset"], rows, left=4))
    md.append("\nThe sliding-mode laws share the surface `s = c∘e + ė` and the model "
              "feed-forward `u_ff = M θ̈r + C(θ, θ̇) θ̇r + G`; each law's docstring states it "
              "with units and cites its source. ISTSMC's preset is the thesis's STSMC gains "
              "(the thesis never ran it: with the same gains the difference is the "
              "discretisation). CTC and ASTA have no thesis preset; their rows marked "
              "*preset* use their defaults for the thesis arm (`default_gains` from the mass "
              "matrix along the path and h).\n")
    return md


def section_setup(study: Study) -> list[str]:
    return [
        "## Setup\n",
        "The thesis arm (docs/model.md), its step (θ(0) = [5, 1, 1] → [6, 2, 3] rad, friction on, "
        "10 s), its disturbance scenario (10 N·m pulse from 2.0 to 2.5 s plus 0.1 N·m "
        "noise) and a payload at the tool from 0 to 5 kg on the step (the plant changes, "
        "the controllers keep the nominal model). RK4, one step per control period, at "
        f"h = {', '.join(f'{h:g}' for h in HS)} s.\n",
        f"PSO (`arm3dof.studies.tuning.plan_tuning` + `arm3dof.studies.pso.tune`): swarm "
        f"{study.swarm}, {study.iters} iterations, seed {study.seed}, for every law and "
        "every h, on the step, each law with its own torque weight w in J (0.1 for PID, "
        "0.05 for the others, as the thesis's text) and its spec's bounds (the thesis's "
        "Tables 5.1/5.6/5.11 for PID, SMC, STSMC and ISTSMC, `bound_factors` × the "
        "defaults for CTC and ASTA). The thesis used a swarm of 50 and 40 iterations; "
        f"{study.swarm} × {study.iters} is {2000 / (study.swarm * study.iters):.1f} times "
        "fewer simulations, which keeps "
        "the whole script near a quarter of an hour on two cores (the h = 0.001 s runs "
        "are ten times longer than the thesis's).\n",
        "Figures per run, aggregated over the three joints: rise and settling time of the "
        "slowest joint (MATLAB `stepinfo`, 2 % band; — when a joint has not settled by "
        "10 s), the largest overshoot and joint 1's, the largest |e| at t = 10 s (*steady "
        "error*), IAE = Σ∫|e| dt, TV(u) = Σ total variation of the torque per second (the "
        "chattering measure), the peak |u| and J (4.25) with the law's w (so PID's J is "
        "not comparable with the others').\n",
    ]


def section_h_target(study: Study, facts: dict[str, float]) -> list[str]:
    ex = study.h_scan[("stsmc", 0.001)].over_j1
    im = study.h_scan[("istsmc", 0.01)].over_j1
    ex10 = study.h_scan[("stsmc", 0.01)].over_j1
    gap = abs(im - ex)
    verdict = ("met" if gap <= 1.0 else f"missed by {gap - 1.0:.2f} percentage points")
    md = ["## Implicit super-twisting and the control period\n",
          f"With the thesis's STSMC gains, explicit STSMC overshoots joint 1 by {ex10:.2f} % at "
          f"h = 0.01 s and {ex:.2f} % at h = 0.001 s. ISTSMC, with the same gains, overshoots "
          f"it by **{im:.2f} % at h = 0.01 s**, {gap:.2f} percentage points from the explicit "
          f"law at h = 0.001 s: the target (within 1 point) is {verdict}.\n"]
    rows = []
    for h in sorted(H_SCAN, reverse=True):
        e, i = study.h_scan[("stsmc", h)], study.h_scan[("istsmc", h)]
        rows.append([f"{h:g}", *(("diverged",) * 3 if e.diverged else
                                 (f(e.over_j1, 2), f(e.settle_j[0], 3), f(e.tv, 1))),
                     *(("diverged",) * 3 if i.diverged else
                       (f(i.over_j1, 2), f(i.settle_j[0], 3), f(i.tv, 1)))])
    md.append(table(["h [s]", "STSMC j1 over [%]", "STSMC j1 settle [s]", "STSMC TV",
                     "ISTSMC j1 over [%]", "ISTSMC j1 settle [s]", "ISTSMC TV"], rows))
    md.append(
        f"\nWhy. Joint 1's effective inertia falls {facts['dip']:.0f}-fold as the arm passes "
        "over its base in this step. The explicit law holds `−k1 |s|^½ tanh(s/0.6)` for a "
        "whole period while the joint responds that much faster to it: it overshoots the "
        "surface and rings (the TV above). The implicit law solves, per joint and sample, "
        "the backward-Euler equation of the super-twisting law on the model's one-step "
        "prediction of s (a quadratic in sqrt|s| with a dead zone, derived in "
        "`controllers/istsmc.py`), so its torque never carries s past the predicted "
        "surface, and in the dead zone it lands on it. The prediction includes the drift "
        "the feed-forward leaves (`c∘ė − M⁻¹ C(q, q̇) ė`); without it, the implicit law "
        f"overshoots joint 1 by {facts['nodrift']:.2f} % at h = 0.01 s: where the inertia "
        "dips the arm's own motion "
        "spins joint 1 up (the `Ṁ q̇` part of `C q̇`), and a law that does not anticipate "
        "it brakes too late. What the implicit law does not remove is the sensitivity of "
        "the *model's* one-step prediction to h: at h = 0.05 s it converges where the "
        "explicit law diverges, but with a large overshoot.\n")
    return md


def section_tables(study: Study, scenario: str) -> list[str]:
    title = {"step": "The step", "disturbance": "The disturbance"}[scenario]
    md = [f"## {title}\n"]
    for h in HS:
        for gs in GAINSETS:
            md.append(f"**h = {h:g} s, {SET_WORDS[gs]}**\n")
            rows = [[label(n), *row_cells(study.row(n, h, gs, scenario))] for n in CTRLS]
            md.append(table(["law", *(m[1] for m in METRICS)], rows) + "\n")
    if scenario == "disturbance":
        hit = [(n, h) for h in HS for n in CTRLS
               if study.row(n, h, "tuned", scenario).over_j1 > 50.0]
        if hit:
            md.append("Tuned on the nominal step, some gains do not survive the pulse: "
                      + "; ".join(f"{label(n)} at h = {h:g} s overshoots by "
                                  f"{study.row(n, h, 'tuned', scenario).overshoot:.0f} %"
                                  for n, h in hit)
                      + " (joint 1's overshoot: the pulse acts on every joint, and joint 1, "
                      "about the vertical axis, carries no gravity load, so the step the "
                      "gains were tuned on never tested its gains against a load; the "
                      "thesis's tuning, on the step alone, has the same blind spot).\n")
    return md


def section_payload(study: Study) -> list[str]:
    md = ["## Payload sweep\n",
          "Largest |e| at t = 10 s [rad] with a payload at the tool (the step scenario; the "
          "controllers keep the nominal model). *div.* marks a diverged run.\n"]
    lines = []
    for h in HS:
        for gs in GAINSETS:
            md.append(f"**h = {h:g} s, {SET_WORDS[gs]}**\n")
            rows = []
            for n in CTRLS:
                cells = []
                for kg in PAYLOADS:
                    r = study.row(n, h, gs, "step", kg)
                    cells.append("div." if r.diverged else g3(r.steady))
                rows.append([label(n), *cells])
            md.append(table(["law", *(f"{kg:g} kg" for kg in PAYLOADS)], rows) + "\n")
            ra = [study.row("asta", h, gs, "step", kg) for kg in PAYLOADS]
            rs = [study.row("stsmc", h, gs, "step", kg) for kg in PAYLOADS]
            a = ["div." if r.diverged else g3(r.steady) for r in ra]
            s = ["STSMC diverging" if r.diverged else g3(r.steady) for r in rs]
            wins = [kg for kg, x, y in zip(PAYLOADS, ra, rs, strict=True)
                    if not x.diverged and (y.diverged or x.steady < y.steady)]
            lines.append(f"- h = {h:g} s, {SET_WORDS[gs]}: ASTA's steady error is smaller than "
                         f"STSMC's at {len(wins)} of {len(PAYLOADS)} payloads"
                         + ("" if len(wins) == len(PAYLOADS) else
                            f" (not at {', '.join(f'{kg:g}' for kg in PAYLOADS if kg not in wins)} "
                            "kg)")
                         + f"; at 5 kg {a[-1]} rad against {s[-1]}"
                         + ("" if rs[-1].diverged else " rad") + ".")
    five = study.row("asta", 0.01, GAINSETS[0], "step", PAYLOADS[-1])
    ratio = five.steady / ASTA.STEADY_ERROR  # μ/c of the defaults
    md.append("ASTA against STSMC (the target: a smaller steady error at every payload):\n")
    md += lines
    md.append("\nWhy STSMC keeps an error: its integral gain k2 is small (the thesis's 0.1 "
              "to 0.6 N·m/s, as its tanh-smoothed law needs), so the integral takes minutes "
              "to build the payload's torque, and `k1 |s|^½ tanh(s/0.6)` balances the rest "
              "with a standing s. ASTA grows k1 and k2 together while |s| stays out of its "
              "band and so builds the integral faster; inside the band they shrink back. The "
              "band is not a bound on the error of a run: |e| <= μ/c would hold only once s "
              "had entered the band and stayed, and at 5 kg (h = 0.01 s, its defaults) the "
              f"error at 10 s is {ratio:.0f} times μ/c with k1 still growing on joints 2 and "
              "3.\n")
    return md


def section_accuracy() -> list[str]:
    """ISTSMC's fixed point under an unmodelled perturbation, from the scalar runs of
    scripts/_controllers_scalar.py (they take a few seconds)."""
    runs = scalar_runs()
    md = ["### Accuracy under an unmodelled perturbation\n",
          "The implicit law's dead zone lands the *predicted* sliding variable on 0. A "
          "perturbation d̃ its one-step model does not know (a payload, friction, a model "
          "error) moves the real one by h·d̃ over the period, so its fixed point is "
          "**s = h·d̃**: an accuracy of O(h·|d̃|). The explicit law integrates the "
          "perturbation into w and keeps the O(h²·L) accuracy of second-order sliding "
          "(Levant, IJC 58(6), 1993), L the bound on d̃'s derivative. Scalar runs "
          f"(`scripts/_controllers_scalar.py`: ṡ = v + d̃, k1 = {K1:g}, k2 = {K2:g}, "
          "sign switching, 10 s, the largest |s| over the last 5 s [rad/s]):\n"]
    rows = []
    for r in runs:
        what = (f"{r.d0:g}" if not r.amp else
                f"{r.d0:g} + {r.amp:g} sin({r.omega:g} t)")
        rows.append([what, f"{r.h:g}", f"{r.explicit:.3g}", f"{r.implicit:.3g}",
                     f"{r.h * (r.d0 + r.amp):.3g}"])
    md.append(table(["d̃ [rad/s²]", "h [s]", "explicit law", "implicit law",
                     "h · max abs(d̃)"], rows))
    md.append("\nThe implicit law's largest |s| is h · max abs(d̃) to the digits shown and "
              "falls tenfold from h = 0.01 to 0.001 s; the explicit law's falls a hundredfold "
              "(h²). On the arm a payload the controller's model does not carry is such a "
              "perturbation (the payload sweep below).\n")
    return md


def section_claim(study: Study) -> list[str]:
    md = ["## The thesis's claim, with tuned gains\n",
          "The thesis: STSMC settles fastest on every joint and is chattering-free. Checked "
          "at each h with every law tuned the same way (step, PSO-tuned gains):\n"]
    for h in HS:
        st = {n: study.row(n, h, "tuned").settle for n in CTRLS}
        tv = {n: study.row(n, h, "tuned").tv for n in CTRLS}
        ranked = sorted(CTRLS, key=lambda n: (math.isnan(st[n]), st[n]))
        thesis_best = best(study, "settle", h, "tuned", among=THESIS_LAWS)
        per_joint = all(
            study.row("stsmc", h, "tuned").settle_j[j] <= min(
                study.row(n, h, "tuned").settle_j[j] for n in THESIS_LAWS if n != "stsmc")
            for j in range(3))
        smooth = sorted(CTRLS, key=lambda n: tv[n])
        md.append(
            f"- h = {h:g} s: fastest to settle {label(ranked[0])} ({f(st[ranked[0]])} s), "
            f"STSMC {f(st['stsmc'])} s (rank {ranked.index('stsmc') + 1} of 6); among the "
            f"thesis's three laws {label(thesis_best)} is fastest"
            + (" and STSMC settles every joint first" if per_joint else
               ", and STSMC does not settle every joint first")
            + f". TV(u): STSMC {f(tv['stsmc'], 1)} N·m/s, rank {smooth.index('stsmc') + 1} of 6 "
            f"(SMC {f(tv['smc'], 1)}, PID {f(tv['pid'], 1)}; the smoothest of all "
            f"{label(smooth[0])}).")
    return md + [""]


def _asta_wins(study: Study, h: float, gs: str, kg: float) -> bool:
    a, s = study.row("asta", h, gs, "step", kg), study.row("stsmc", h, gs, "step", kg)
    return not a.diverged and (s.diverged or a.steady < s.steady)


def claim_holds(study: Study, h: float) -> tuple[bool, bool, bool]:
    """With tuned gains, among the thesis's three laws: whether STSMC settles first on every
    joint, whether its TV(u) is below SMC's, and whether it is below PID's too."""
    r = {n: study.row(n, h, "tuned") for n in THESIS_LAWS}
    fastest = all(r["stsmc"].settle_j[j] <= min(r[n].settle_j[j] for n in ("pid", "smc"))
                  for j in range(3))
    return fastest, r["stsmc"].tv < r["smc"].tv, r["stsmc"].tv < r["pid"].tv


def section_summary(study: Study, facts: dict[str, float]) -> list[str]:
    md = ["## Summary\n",
          "Which law is best on what (the smallest value; *settling* is the slowest "
          "joint's, and a law that leaves a joint unsettled cannot win it), on the thesis "
          "arm's step unless said otherwise:\n"]
    specs = (("settle", "settling", "step", 0.0), ("overshoot", "overshoot", "step", 0.0),
             ("iae", "IAE", "step", 0.0), ("tv", "TV(u) (chattering)", "step", 0.0),
             ("peak", "peak torque", "step", 0.0),
             ("iae", "disturbance IAE", "disturbance", 0.0),
             ("steady", "steady error under 5 kg", "step", 5.0))
    for gs in GAINSETS:
        rows = []
        for attr, words, sc, kg in specs:
            cells = []
            for h in HS:
                n = best(study, attr, h, gs, sc, kg)
                v = getattr(study.row(n, h, gs, sc, kg), attr) if n != "none" else math.nan
                cells.append(f"{label(n)} ({g3(v)})" if n != "none" else "none")
            rows.append([words, *cells])
        md.append(f"**{SET_WORDS[gs][0].upper() + SET_WORDS[gs][1:]}**\n")
        md.append(table(["", *(f"h = {h:g} s" for h in HS)], rows) + "\n")
    for gs in GAINSETS:
        winners: dict[str, list[str]] = {}
        for attr, words, sc, kg in specs:
            names = {best(study, attr, h, gs, sc, kg) for h in HS}
            key = label(names.pop()) + " at every h" if len(names) == 1 else "no single law"
            winners.setdefault(key, []).append(words)
        md.append(f"- **Best with {SET_WORDS[gs]}:** " + "; ".join(
            f"{who} on {', '.join(what)}" for who, what in winners.items()) + ".")
    ex = study.h_scan[("stsmc", 0.001)].over_j1
    im = study.h_scan[("istsmc", 0.01)].over_j1
    md.append(f"- **Implicit super-twisting.** With the thesis's STSMC gains ISTSMC overshoots "
              f"joint 1 by {im:.2f} % at h = 0.01 s, against {ex:.2f} % for explicit STSMC "
              f"at h = 0.001 s ({abs(im - ex):.2f} points apart; the target was 1) and "
              f"{study.h_scan[('stsmc', 0.01)].over_j1:.2f} % for explicit STSMC at "
              "h = 0.01 s; it converges at h = 0.05 s, where the explicit law diverges.")
    for gs in GAINSETS:
        wins = {h: sum(_asta_wins(study, h, gs, kg) for kg in PAYLOADS) for h in HS}
        md.append(f"- **ASTA under payload, {SET_WORDS[gs]}.** A smaller steady error than "
                  "STSMC's at " + ", ".join(f"{w} of {len(PAYLOADS)} payloads at h = {h:g} s"
                                            for h, w in wins.items()) + ".")
    verdicts = {h: claim_holds(study, h) for h in HS}
    speed = [h for h, v in verdicts.items() if v[0]]
    smc = [h for h, v in verdicts.items() if v[1]]
    pid = [h for h, v in verdicts.items() if v[2]]
    ratios = [study.row("smc", h, "tuned").tv / study.row("stsmc", h, "tuned").tv for h in HS]

    def at(hs: list[float]) -> str:
        if len(hs) == len(HS):
            return "at every h"
        return "at no h" if not hs else "only at h = " + ", ".join(f"{h:g}" for h in hs) + " s"

    md.append("- **The thesis's claim** (STSMC settles fastest on every joint and is "
              "chattering-free), among its three laws with each tuned by the same PSO: for "
              f"speed it holds {at(speed)}; for chattering, STSMC's TV(u) is below SMC's "
              f"{at(smc)} ({min(ratios):.1f} to {max(ratios):.1f} times lower) and below "
              f"PID's {at(pid)} (details below).")
    md.append("")
    return md


def section_any_arm(study: Study) -> list[str]:
    md = ["## Defaults on every listed arm\n",
          "The any-arm step (+0.3 rad on every joint from the arm's start pose, no friction, "
          "10 s, h = 0.01 s) with each law's defaults (the thesis's presets are not used "
          "off the thesis arm; on it, rows use them where they exist). Slowest joint's "
          "settling time [s]; *not settled* when a joint is still outside the 2 % band at "
          "10 s.\n"]
    rows = []
    for arm in arms():
        cells = []
        for n in CTRLS:
            ok, st, div = study.any_arm[(arm, n)]
            cells.append("diverged" if div else (f(st, 2) if ok else "not settled"))
        rows.append([arm, *cells])
    md.append(table(["arm", *(label(n) for n in CTRLS)], rows))
    missing = [(a, n) for (a, n), v in study.any_arm.items() if not v[0]]
    md.append(
        "\nThe defaults come from the mass matrix along the path (0.3 rad from the start on "
        "every joint, then through the positions the scenario's reference passes, so that a "
        "step, ramp or sine that goes further is designed for where it goes), the control "
        "period and the torque limits (`Design`, `design_for`): a diagonal law's modes respond "
        "between λ_min and λ_max times as fast as a lone joint of the scaled inertia "
        "(the eigenvalues of diag(d)^½ M⁻¹ diag(d)^½ along the path); the fastest must stay "
        "stable at h (λ_max b h ≤ 1.5) and the slowest must be fast enough, so the slowest "
        "mode decays at most at about 1.5 / (2 h κ), κ = λ_max/λ_min.\n")
    rows, kappa = [], {}
    for arm in arms():
        robot = load_arm(arm)
        setup = resolve_scenario(robot, load_scenario("step"))
        d = design_for(robot, setup.q0, passes=setup.passes)
        kappa[arm] = d.lam_max / d.lam_min
        rows.append([arm, f(d.lam_min, 3), f(d.lam_max, 2), f(kappa[arm], 0),
                     f(d.slowest_rate(), 2)])
    md.append(table(["arm", "λ_min", "λ_max", "κ", "linear laws' slowest rate [1/s]"], rows))
    if not missing:
        md.append("\nEvery law's defaults settle on every listed arm.")
    else:
        md += _not_settled(study, missing)
    md += _over_target(study, kappa)
    return md + [""]


def _not_settled(study: Study, missing: list[tuple[str, str]]) -> list[str]:
    words = []
    for a, n in missing:
        robot = load_arm(a)
        setup = resolve_scenario(robot, load_scenario("step"))
        path = design_path(robot, setup.q0, passes=setup.passes)
        minv = np.linalg.inv(Dynamics(robot).mass_matrix(path))[0]
        root = np.sqrt(1.0 / np.diag(minv))
        _, vecs = np.linalg.eigh(root[:, None] * minv * root[None, :])
        slow = np.flatnonzero(np.abs(vecs[:, 0]) > 0.3) + 1
        ok, st, _ = study.any_arm_fine[(a, n)]
        fine = (f"at h = {FINE_H:g} s the same defaults settle it in {f(st, 2)} s" if ok else
                f"at h = {FINE_H:g} s it does not settle either")
        words.append(f"{label(n)} on {a} (its slowest mode moves joints "
                     f"{', '.join(map(str, slow))} together; {fine})")
    md = ["\nNot settled: " + "; ".join(words) + ".\n"]
    listed = [(a, n) for a, n in missing if a != BY_PATH]
    why = ("" if not listed or any(n != "stsmc" for _, n in listed) else
           f"On the listed arms the misses are STSMC's ({', '.join(a for a, _ in listed)}): "
           "its tanh-smoothed twisting term is weak near the surface (it vanishes like "
           "|s|^{3/2}), so the slowest mode of a strongly coupled arm does not finish within "
           "10 s at h = 0.01 s. ")
    md.append(
        f"{why}*{BY_PATH}* is the Panda as a user would load it with `--urdf`: no "
        "SRDF, so the step starts from the middle of the joint limits, where joints 1 and 3 "
        "are coaxial; the heavy mode that turns them together and the light one that turns "
        "them against each other are too far apart for any diagonal gains at h = 0.01 s, "
        "so only computed torque, which decouples the joints through M(q), settles it. "
        "Wherever the design predicts this (a slowest rate under 0.5 1/s, or 1.5 1/s for "
        "STSMC), `arm3dof run` warns, names the reason and points to a smaller `--h` or "
        "`arm3dof tune` (`default_caveat`).")
    return md


def _over_target(study: Study, kappa: dict[str, float]) -> list[str]:
    """Why a law's defaults take over TARGET seconds on a listed arm (or leave it unsettled),
    per arm: the coupling bound where it explains it, else the law's own reason."""
    h, rho = 0.01, Design.RHO
    late = {k: v for k, v in study.any_arm.items()
            if k[0] != BY_PATH and (not v[0] or v[1] > TARGET)}
    if not late:
        return [f"\nEvery law's defaults settle every listed arm within {TARGET:g} s."]
    bound = {a: 8 * h * kappa[a] / rho for a, _ in late}
    coupled = sorted({a for a in bound if bound[a] > TARGET})
    md = [f"\nOver {TARGET:g} s on the listed arms (at h = {FINE_H:g} s in brackets): " +
          "; ".join(f"{label(n)} on {a} "
                    f"{f(v[1], 2) + ' s' if v[0] else 'not settled'} "
                    f"({_fine(study, (a, n))})" for (a, n), v in late.items()) + ".\n"]
    if coupled:
        need = TARGET * rho / (8 * h)
        md.append(
            f"Coupling ({', '.join(coupled)}): no diagonal defaults settle every law there "
            f"within {TARGET:g} s. The fastest mode must stay stable at h (a velocity gain times "
            f"λ_max/d times h at most {rho:g}), so with the coupling range κ = λ_max/λ_min the "
            f"slowest mode decays at most at about {rho:g}/(2hκ) and settles (2 %) in at least "
            f"about 8hκ/{rho:g}: " +
            ", ".join(f"κ ≈ {kappa[a]:.0f} on {a} gives at least {bound[a]:.1f} s" for a in coupled)
            + f" at h = {h:g} s ({TARGET:g} s needs κ ≲ {need:.0f}); even at the stability limit "
            f"itself (2 instead of {rho:g}) the bound is " +
            ", ".join(f"{8 * h * kappa[a] / 2:.1f} s on {a}" for a in coupled) +
            ", with the fastest mode ringing undamped. Computed torque, which decouples the "
            "joints, settles them; so does a smaller h (in brackets).")
    rest = [(a, n) for a, n in late if a not in coupled]
    smoothed = [(a, n) for a, n in rest if n == "stsmc"]
    if smoothed:
        eps = get_controller("stsmc").default_eps
        grid = np.linspace(1e-6, 4 * eps, 40001)
        gain = np.tanh(grid / eps) / np.sqrt(grid)  # k1 |s|^½ tanh(s/ε) / |s|, per unit k1
        at = 0.05
        ratio = float(np.interp(at, grid, gain) / gain.max())
        md.append(
            f"\nSTSMC ({', '.join(a for a, _ in smoothed)}): its defaults are capped by the same "
            f"stability limit, on the largest gain |u|/|s| of k1 |s|^½ tanh(s/ε) (at |s| ≈ "
            f"{grid[np.argmax(gain)]:.2f} rad/s for the thesis's ε = {eps:g}); near the "
            f"surface that gain falls off like |s|^½ (at |s| = {at:g} rad/s it is "
            f"{ratio:.2f} of the largest), so the slowest mode ends about that much slower than "
            "the linear laws' with the same velocity gain; at a smaller h (in brackets) the cap "
            "is higher. " + " ".join(_siblings(study, a) for a, _ in smoothed))
    other = [(a, n) for a, n in rest if n != "stsmc"]
    if other:
        md.append("\nNot explained by either: " + ", ".join(f"{label(n)} on {a}"
                                                          for a, n in other) + ".")
    return md


def _siblings(study: Study, arm: str) -> str:
    """What STSMC's implicit form (ISTSMC: the same gains, no stability limit at h) and ASTA
    (k1 adapted) do on ``arm``."""
    words = []
    for n in ("istsmc", "asta"):
        ok, st, _ = study.any_arm[(arm, n)]
        words.append(f"{label(n)} {f(st, 2) + ' s' if ok else 'not settled'}")
    return f"On {arm}: " + ", ".join(words) + "."


def _fine(study: Study, key: tuple[str, str]) -> str:
    ok, st, _ = study.any_arm_fine[key]
    return f"{f(st, 2)} s" if ok else "not settled"


def section_gains(study: Study) -> list[str]:
    md = ["## Tuned gains\n"]
    for h in HS:
        rows = []
        for n in CTRLS:
            t = study.tuned[(n, h)]
            g = "; ".join(f"{k} = [{', '.join(f'{x:.4g}' for x in v)}]"
                          for k, v in t.gains.items())
            rows.append([label(n), f(t.cost, 4), g])
        md.append(f"**h = {h:g} s**\n")
        md.append(table(["law", "best J", "gains"], rows, left=1) + "\n")
    return md


def build(study: Study) -> str:
    import matplotlib
    import pinocchio

    figs = [figure_step(study), figure_h(study), figure_payload(study),
            figure_disturbance(study), figure_pso(study)]
    md = ["# Beyond the thesis's three laws: six controllers compared\n",
          f"Generated by `python scripts/controllers.py` (arm3dof {arm3dof.__version__}, "
          f"NumPy {np.__version__}, Pinocchio {pinocchio.__version__}, Matplotlib "
          f"{matplotlib.__version__}).\n",
          f"This run took {study.elapsed / 60:.1f} min.\n"]
    facts = h_facts()
    md += section_summary(study, facts)
    md += section_laws()
    md += section_setup(study)
    md += section_h_target(study, facts)
    md += section_accuracy()
    md += section_claim(study)
    md += section_tables(study, "step")
    md += section_tables(study, "disturbance")
    md += section_payload(study)
    md += section_any_arm(study)
    md += section_gains(study)
    md.append("## Figures\n")
    captions = ("positions on the step at h = 0.01 s", "joint-1 overshoot and TV(u) over h",
                "steady error over the payload", "joint-2 error around the disturbance pulse",
                "PSO convergence")
    for path, cap in zip(figs, captions, strict=True):
        md.append(f"![{cap}]({path})\n")
    return "\n".join(md) + "\n"


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--swarm", type=int, default=30)
    p.add_argument("--iters", type=int, default=25)
    p.add_argument("--cache", type=Path, help="keep the study's results in this pickle and "
                   "reuse them on the next run (to rework the document only)")
    args = p.parse_args(argv)
    if args.cache is not None and args.cache.exists():
        with open(args.cache, "rb") as fh:
            study = pickle.load(fh)
    else:
        study = run_study(args.workers, args.swarm, args.iters,
                          log=lambda s: print(s, file=sys.stderr, flush=True))
        if args.cache is not None:
            with open(args.cache, "wb") as fh:
                pickle.dump(study, fh)
    atomic_write_text(DOC, build(study))
    print(f"wrote {DOC.relative_to(ROOT)} in {study.elapsed / 60:.1f} min", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
