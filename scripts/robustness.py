#!/usr/bin/env python
"""Regenerate docs/robustness.md and its figures (docs/figures/robustness_*.png).

    /work/venv/bin/python scripts/robustness.py

The thesis claims its controllers are robust to parameter uncertainty, but simulates them
on the very model they were designed on. Here the controllers keep the nominal model (the
thesis arm, thesis gains) while the plant changes (arm3dof.model.mismatch): a payload at the tool
from 0 to 5 kg, scaled link masses, scaled friction; then a Monte-Carlo sweep
(arm3dof.studies.sweep) over all of them at once. Every number and every conclusion in the
document is computed by this run; the document carries no timestamp, so a rerun with
nothing changed is byte-identical. It takes about half a minute.
"""

from __future__ import annotations

import math
import shutil
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

import arm3dof
from arm3dof import load_gains, load_robot, load_scenario
from arm3dof.analysis.metrics import cost_j, iae, step_info
from arm3dof.controllers import get_controller
from arm3dof.model.batch import PlantBatch
from arm3dof.model.dynamics import Dynamics
from arm3dof.model.mismatch import PlantChange, plant_friction, plant_model
from arm3dof.outputs import atomic_write_text
from arm3dof.simulate import SimResult, simulate
from arm3dof.studies.sweep import read_samples, run_sweep
from arm3dof.viz.plots import CONTROLLER_COLORS, save_figure

ROOT = Path(__file__).resolve().parents[1]
DOC = ROOT / "docs" / "robustness.md"
FIGDIR = ROOT / "docs" / "figures"

CTRLS = ("pid", "smc", "stsmc")
LABEL = {"pid": "PID", "smc": "SMC", "stsmc": "STSMC"}
PAYLOADS = tuple(float(p) for p in np.round(np.arange(0.0, 5.0001, 0.25), 2))
TABLE_PAYLOADS = (0.0, 0.5, 1.0, 2.0, 3.0, 4.0, 5.0)
MASS_SCALES = tuple(float(m) for m in np.round(np.arange(0.6, 1.4001, 0.05), 2))
FRICTION_SCALES = (0.0, 0.25, 0.5, 1.0, 2.0, 4.0, 8.0)
SUBSTEPS = (1, 20)
SWEEP_SAMPLES = 512


@dataclass
class Curve:
    """Per-run figures of one controller over a batch of plants."""

    iae: np.ndarray          # Σ_j ∫|e_j| dt [rad·s]
    settle: np.ndarray       # latest joint settling time [s] (NaN: not settled)
    overshoot: np.ndarray    # largest joint overshoot [%]
    final: np.ndarray        # max_j |e_j(T)| [rad]
    cost: np.ndarray         # J (4.25)
    diverged: np.ndarray     # bool
    result: SimResult


def run_plants(robot, scenario, name: str, changes: list[PlantChange],
               substeps: int) -> Curve:
    """One batched simulation of ``name`` (nominal model, thesis gains) on ``changes``."""
    b = len(changes)
    plant = PlantBatch([plant_model(robot, c) for c in changes],
                       [plant_friction(scenario.friction, c) for c in changes])
    gains = {}
    for g, v in load_gains("thesis", name).items():
        a = np.asarray(v, dtype=float).reshape(-1)
        gains[g] = np.tile(np.full(3, a[0]) if a.size == 1 else a, (b, 1))
    ctrl = get_controller(name)(Dynamics(robot), gains)
    res = simulate(plant, ctrl, scenario.reference, np.array(scenario.q0),
                   np.array(scenario.v0), duration=scenario.duration, h=scenario.h,
                   substeps=substeps, friction=None, disturbance=scenario.disturbance,
                   on_divergence="mark", backend="numpy", scenario=scenario.name,
                   joint_names=tuple(robot.joint_names))
    target = res.q_ref[-1]
    settle, over = np.full(b, np.nan), np.full(b, np.nan)
    for k in range(b):
        if res.diverged[k]:
            continue
        infos = [step_info(res.t, res.q[k, :, j], float(target[j])) for j in range(3)]
        times = [i.settling_time for i in infos]
        settle[k] = np.nan if any(math.isnan(x) for x in times) else max(times)
        over[k] = max(i.overshoot for i in infos)
    with np.errstate(invalid="ignore"):
        final = np.abs(res.e[:, -1, :]).max(axis=1)
    w = get_controller(name).cost_weight
    return Curve(iae(res).sum(axis=1), settle, over, final, cost_j(res, w),
                 np.asarray(res.diverged, dtype=bool), res)


# ----------------------------------------------------------------------------- formatting
def f(x: float, digits: int = 3) -> str:
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return "—"
    if isinstance(x, float) and math.isinf(x):
        return "∞"
    return f"{x:.{digits}f}"


def cell(c: Curve, k: int, attr: str, digits: int = 3) -> str:
    if c.diverged[k]:
        return "div."
    x = float(getattr(c, attr)[k])
    if attr == "settle" and math.isnan(x):
        return "not settled"
    return f(x, digits)


def first(payloads, mask) -> float | None:
    idx = np.flatnonzero(mask)
    return float(payloads[idx[0]]) if idx.size else None


def kg(x: float | None) -> str:
    return "none up to 5 kg" if x is None else f"{x:g} kg"


# ----------------------------------------------------------------------------- figures
def new_figure(w: float, h: float) -> Figure:
    fig = Figure(figsize=(w, h), layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def figure_payload(curves: dict[tuple[str, int], Curve], path: Path) -> None:
    fig = new_figure(11, 7.2)
    axes = fig.subplots(2, 2).ravel()
    spec = (("iae", "IAE Σ∫|e| dt [rad·s]", True), ("settle", "settling time [s]", False),
            ("overshoot", "largest overshoot [%]", False),
            ("final", "largest error at t = 10 s [rad]", True))
    p = np.array(PAYLOADS)
    for ax, (attr, label, log) in zip(axes, spec, strict=True):
        for name in CTRLS:
            for sub, style in zip(SUBSTEPS, ("-", "--"), strict=True):
                c = curves[(name, sub)]
                y = np.where(c.diverged, np.nan, getattr(c, attr)).astype(float)
                ax.plot(p, y, style, marker="o", markersize=3,
                        color=CONTROLLER_COLORS[LABEL[name]],
                        label=f"{LABEL[name]} · RK4 × {sub}")
                div = c.diverged
                if div.any():  # crosses along the bottom edge (axes coordinates in y)
                    ax.plot(p[div], np.full(div.sum(), 0.03 if sub == 1 else 0.07), "x",
                            color=CONTROLLER_COLORS[LABEL[name]], markersize=6,
                            transform=ax.get_xaxis_transform(), clip_on=False)
        ax.set_xlabel("payload at the tool [kg]")
        ax.set_ylabel(label)
        if log:
            ax.set_yscale("log")
        ax.grid(True, alpha=0.3)
    axes[0].legend(fontsize=7, ncol=3, loc="upper left")
    fig.suptitle("Step scenario, thesis gains, controllers on the nominal model\n× along "
                 "the bottom: diverged (lower row RK4 × 1, upper RK4 × 20) · gaps in settling: "
                 "not settled by 10 s", fontsize=10)
    save_figure(fig, path)


def figure_positions(robot, scenario, path: Path) -> None:
    shown = (0.0, 1.0, 2.5, 5.0)
    fig = new_figure(12, 8)
    axes = fig.subplots(3, 3, sharex=True)
    shades = ("#000000", "#555555", "#999999", "#cccccc")
    for r, name in enumerate(CTRLS):
        c = run_plants(robot, scenario, name, [PlantChange(payload=p) for p in shown], 20)
        res = c.result
        for j in range(3):
            ax = axes[r, j]
            ax.plot(res.t, res.q_ref[:, j], ":", color="red", linewidth=1, label="reference")
            for k, p in enumerate(shown):
                ax.plot(res.t, res.q[k, :, j], color=CONTROLLER_COLORS[LABEL[name]],
                        alpha=1.0 - 0.22 * k, label=f"{p:g} kg", linewidth=1.3,
                        markeredgecolor=shades[k])
            ax.set_title(f"{LABEL[name]} · joint {j + 1}", fontsize=9)
            ax.grid(True, alpha=0.3)
            if r == 2:
                ax.set_xlabel("t [s]")
            if j == 0:
                ax.set_ylabel("θ [rad]")
    axes[0, 0].legend(fontsize=7)
    fig.suptitle("Joint positions with a payload of 0 / 1 / 2.5 / 5 kg at the tool (darkest = "
                 "lightest payload), RK4 × 20", fontsize=10)
    save_figure(fig, path)


def figure_scales(mass: dict[str, Curve], fric: dict[str, Curve], path: Path) -> None:
    fig = new_figure(11, 3.8)
    a, b = fig.subplots(1, 2)
    for name in CTRLS:
        col = CONTROLLER_COLORS[LABEL[name]]
        a.plot(MASS_SCALES, np.where(mass[name].diverged, np.nan, mass[name].iae), "-o",
               markersize=3, color=col, label=LABEL[name])
        b.plot(FRICTION_SCALES, np.where(fric[name].diverged, np.nan, fric[name].iae), "-o",
               markersize=3, color=col, label=LABEL[name])
    a.set_xlabel("link-mass scale (plant / nominal)")
    b.set_xlabel("friction scale (plant / nominal)")
    b.set_xscale("symlog", linthresh=0.25)
    b.set_xticks(FRICTION_SCALES)
    b.set_xticklabels([f"{x:g}" for x in FRICTION_SCALES])
    b.minorticks_off()
    for ax in (a, b):
        ax.set_ylabel("IAE [rad·s]")
        ax.set_yscale("log")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8)
    fig.suptitle("Step scenario, RK4 × 1: scaled link masses (left), scaled friction (right); "
                 "gaps: diverged", fontsize=10)
    save_figure(fig, path)


# ----------------------------------------------------------------------------- the study
def main() -> int:
    t0 = time.perf_counter()
    robot = load_robot("arm3dof")
    step = load_scenario("step")
    FIGDIR.mkdir(parents=True, exist_ok=True)
    p = np.array(PAYLOADS)

    curves = {(n, s): run_plants(robot, step, n, [PlantChange(payload=x) for x in PAYLOADS], s)
              for n in CTRLS for s in SUBSTEPS}
    mass = {n: run_plants(robot, step, n, [PlantChange(mass_scale=m) for m in MASS_SCALES], 1)
            for n in CTRLS}
    fric = {n: run_plants(robot, step, n, [PlantChange(friction_scale=x)
                                           for x in FRICTION_SCALES], 1) for n in CTRLS}
    figure_payload(curves, FIGDIR / "robustness_payload.png")
    figure_positions(robot, step, FIGDIR / "robustness_positions.png")
    figure_scales(mass, fric, FIGDIR / "robustness_mass_friction.png")

    sweeps, unsettled_final = {}, {}
    with tempfile.TemporaryDirectory() as tmp:
        for scn in ("step", "disturbance"):
            res = run_sweep(robot, load_scenario(scn), list(CTRLS), SWEEP_SAMPLES, 0,
                            Path(tmp) / scn, chunk_size=64)
            shutil.copyfile(res.files["boxplots.png"], FIGDIR / f"robustness_sweep_{scn}.png")
            sweeps[scn] = res
            unsettled_final[scn] = {n: np.array([
                r["final_error"] for r in read_samples(res.files["samples.csv"])
                if r["controller"] == n and r["failed"] and not r["diverged"]]) for n in CTRLS}
            print(f"sweep {scn}: {res.computed_samples / res.elapsed:.1f} samples/s",
                  file=sys.stderr)
    elapsed = time.perf_counter() - t0

    # ------------------------------------------------------------------ derived facts
    k5 = len(PAYLOADS) - 1
    facts = {}
    for n in CTRLS:
        c1, c20 = curves[(n, 1)], curves[(n, 20)]
        e_end = np.abs(c20.result.e[k5, -1, :])
        facts[n] = {
            "iae0": float(c20.iae[0]),
            "iae5": float(c20.iae[k5]),
            "iae_growth": float(c20.iae[k5] / c20.iae[0]),
            "monotone": bool(np.all(np.diff(c20.iae) > 0)) and not c20.diverged.any(),
            "monotone1": bool(np.all(np.diff(c1.iae) > 0)) and not c1.diverged.any(),
            "div1": first(p, c1.diverged),
            "div20": first(p, c20.diverged),
            "unsettled20": first(p, np.isnan(c20.settle) | c20.diverged),
            "final5": float(c20.final[k5]),
            "final0": float(c20.final[0]),
            "worst_joint": int(np.argmax(e_end)) + 1 if np.all(np.isfinite(e_end)) else None,
            "max_over": float(np.nanmax(np.where(c20.diverged, np.nan, c20.overshoot))),
        }
    ranking0 = sorted(CTRLS, key=lambda n: facts[n]["iae0"])
    ranking5 = sorted(CTRLS, key=lambda n: facts[n]["iae5"])
    most_robust = min(CTRLS, key=lambda n: facts[n]["iae_growth"])
    smooth = [n for n in CTRLS if facts[n]["monotone"]]
    rough = [n for n in CTRLS if not facts[n]["monotone"]]
    worse = all(facts[n]["iae5"] > facts[n]["iae0"] for n in CTRLS)
    smc_stable = all(facts[n]["div20"] is None for n in ("smc", "stsmc"))
    joints = {facts[n]["worst_joint"] for n in CTRLS}

    def joined(names):
        return ", ".join(LABEL[n] for n in names)

    # ------------------------------------------------------------------ the document
    L: list[str] = []
    w = L.append
    w("# Robustness to model mismatch")
    w("")
    w(f"Generated by `python scripts/robustness.py` (arm3dof {arm3dof.__version__}); do not "
      "edit by hand. Every number below comes from that run.")
    w("")
    w("The thesis claims robustness to parameter uncertainty, but its controllers are "
      "simulated on the very model they were designed on. Here the controllers keep the "
      "**nominal** model — the point-mass thesis arm, the thesis's gains (Tables 5.2, 5.7, "
      "5.12) — while the **plant** changes (`arm3dof.model.mismatch`): a point mass at the tool, "
      "scaled link masses, scaled friction. The scenario is the thesis's step "
      "θ(0) = [5, 1, 1] rad → θr = [6, 2, 3] rad over 10 s with friction, h = 0.01 s. The "
      "payload grid (21 plants) is simulated as one batch per controller: "
      "`arm3dof.model.mismatch.PlantBatch` stacks the plant models into one Pinocchio forest, "
      "bitwise equal to simulating each plant alone.")
    w("")
    w("Two integrations of the plant are shown: **RK4 × 1** (one RK4 step per control "
      "period, the package's default, as in the reproduction) and **RK4 × 20** (the plant "
      "integrated accurately; the controller still samples every 10 ms). They differ where "
      "the step passes θ2 = π/2 with θ3 ≈ π: every point mass is then on joint 1's axis, "
      "the joint-1 inertia falls towards zero and one RK4 step of 10 ms is no longer "
      "stable (see docs/reproduction.md); with a payload the arm lingers there.")
    w("")
    w("## Summary")
    w("")
    if worse:
        w("- **A heavier payload worsens the tracking of every controller**: with 5 kg at "
          "the tool the IAE is " + ", ".join(
              f"×{facts[n]['iae_growth']:.1f} ({LABEL[n]})" for n in CTRLS)
          + " that without (RK4 × 20).")
    else:
        w("- A heavier payload does not worsen the tracking of every controller: "
          + ", ".join(f"{LABEL[n]} ×{facts[n]['iae_growth']:.2f}" for n in CTRLS) + ".")
    if smooth:
        w(f"- {joined(smooth)} degrade{'s' if len(smooth) == 1 else ''} smoothly: the IAE "
          "grows monotonically over the whole grid"
          + (" with either integration" if all(facts[n]["monotone1"] for n in smooth)
             else "") + ".")
    if rough:
        w(f"- {joined(rough)} degrade{'s' if len(rough) == 1 else ''} erratically: the IAE is "
          "not monotone in the payload, because the arm swings through large excursions "
          + "(" + ", ".join(f"{LABEL[n]}: overshoot up to {facts[n]['max_over']:.0f} %"
                            for n in rough) + ") whose size depends on where it happens "
          "to pass the folded configuration.")
    w(f"- **Ranking.** Without payload the IAE ranks {' < '.join(LABEL[n] for n in ranking0)}"
      f"; at 5 kg {' < '.join(LABEL[n] for n in ranking5)}. The smallest relative "
      f"degradation is {LABEL[most_robust]}'s.")
    pid = facts["pid"]
    pg = {k: float(np.asarray(v).reshape(-1)[0]) for k, v in load_gains("thesis", "pid").items()}
    div20 = ("does not diverge up to 5 kg" if pid["div20"] is None
             else f"first diverges at {kg(pid['div20'])}")
    w(f"- **PID with the thesis gains does not carry a payload.** It first diverges at "
      f"{kg(pid['div1'])} with RK4 × 1; with the plant integrated accurately it {div20}, "
      f"and from {kg(pid['unsettled20'])} on it no longer settles within 10 s. The gravity "
      "feed-forward comes from the nominal model and misses the payload's weight; "
      f"Kp = {pg['kp']:g} N·m/rad cannot hold that, and the integral gain "
      f"Ki = {pg['ki']:g} is far too small to remove the error within the run.")
    for n in ("smc", "stsmc"):
        fa = facts[n]
        if fa["div1"] is None and fa["div20"] is None:
            stab = "does not diverge up to 5 kg with either integration"
        elif fa["div20"] is None:
            stab = (f"diverges from {kg(fa['div1'])} with RK4 × 1 only (not with the plant "
                    "integrated accurately)")
        else:
            stab = f"diverges from {kg(fa['div20'])} even with RK4 × 20"
        settle = ("settles within 10 s up to 5 kg" if fa["unsettled20"] is None
                  else f"no longer settles (2 % band) from {kg(fa['unsettled20'])} on")
        eps = get_controller("smc").default_eps
        why = (f"the boundary layer tanh(s/{eps:g}) turns the switching term into a finite "
               "gain, so an unmodelled gravity torque leaves a steady error inside the layer"
               if n == "smc" else
               "its integral (super-twisting) term would remove the error, but with "
               f"k2 = [{', '.join(f'{x:.3g}' for x in load_gains('thesis', 'stsmc')['k2'])}] "
               "N·m/s it takes far longer than the run")
        w(f"- **{LABEL[n]}** {stab}; it {settle}, and its largest error at t = 10 s grows "
          f"from {fa['final0']:.4f} rad (no payload) to {fa['final5']:.4f} rad (5 kg): {why}.")
    if len(joints) == 1 and None not in joints:
        j = joints.pop()
        w(f"- For all three the largest error at t = 10 s with 5 kg is on joint {j}"
          + (", the shoulder that lifts the payload against gravity." if j == 2 else "."))
    if smc_stable and worse:
        w("- **So the claim holds only in part.** The sliding-mode laws stay stable and keep "
          "the error bounded under a payload as heavy as a link — robust in the sense of "
          "stability — but none of the three *rejects* the mismatch: every error grows with "
          "the payload, and with the thesis's boundary layers and integral gains the "
          "steady-state error does not vanish within 10 s. PID, tuned on the exact model, "
          "is not robust to a payload at all.")
    else:
        w("- **The robustness claim does not hold** for this arm and these gains: "
          + ", ".join(f"{LABEL[n]} diverges from {kg(facts[n]['div20'])}"
                      for n in CTRLS if facts[n]["div20"] is not None) + ".")
    w("")
    w("## 1. Payload at the tool")
    w("")
    w("![payload](figures/robustness_payload.png)")
    w("")
    w("IAE [rad·s] / latest joint settling time [s] / largest overshoot [%] / largest "
      "|e(10 s)| [rad], RK4 × 20 (in parentheses: the IAE with RK4 × 1; *div.* = "
      "diverged):")
    w("")
    w("| payload [kg] | " + " | ".join(
        f"{LABEL[n]} IAE | {LABEL[n]} settle | {LABEL[n]} over | {LABEL[n]} e(T)"
        for n in CTRLS) + " |")
    w("|---:|" + "---:|" * (4 * len(CTRLS)))
    for x in TABLE_PAYLOADS:
        k = PAYLOADS.index(x)
        cells = []
        for n in CTRLS:
            c20, c1 = curves[(n, 20)], curves[(n, 1)]
            cells += [f"{cell(c20, k, 'iae')} ({cell(c1, k, 'iae')})", cell(c20, k, "settle"),
                      cell(c20, k, "overshoot", 2), cell(c20, k, "final", 4)]
        w(f"| {x:g} | " + " | ".join(cells) + " |")
    w("")
    w("![positions](figures/robustness_positions.png)")
    w("")
    w("## 2. Link masses and friction")
    w("")
    w("![mass and friction](figures/robustness_mass_friction.png)")
    w("")
    w("IAE [rad·s] with RK4 × 1 (*div.* = diverged):")
    w("")
    w("| link-mass scale | " + " | ".join(LABEL[n] for n in CTRLS) + " |")
    w("|---:|" + "---:|" * len(CTRLS))
    for k, m in enumerate(MASS_SCALES):
        if k % 2:
            continue
        w(f"| {m:g} | " + " | ".join(cell(mass[n], k, "iae") for n in CTRLS) + " |")
    w("")
    w("| friction scale | " + " | ".join(LABEL[n] for n in CTRLS) + " |")
    w("|---:|" + "---:|" * len(CTRLS))
    for k, x in enumerate(FRICTION_SCALES):
        w(f"| {x:g} | " + " | ".join(cell(fric[n], k, "iae") for n in CTRLS) + " |")
    w("")
    ms = np.array(MASS_SCALES)
    best_scale = {n: float(ms[int(np.nanargmin(np.where(mass[n].diverged, np.nan,
                                                         mass[n].iae)))]) for n in CTRLS}
    heavy = {n: first(ms, mass[n].diverged & (ms > 1)) for n in CTRLS}
    light = {n: first(ms[::-1], mass[n].diverged[::-1] & (ms[::-1] < 1)) for n in CTRLS}
    fr_range = {n: float(np.nanmax(fric[n].iae) / np.nanmin(fric[n].iae)) for n in CTRLS}
    para: list[str] = []
    if all(v == 1.0 for v in best_scale.values()):
        para.append("Every controller tracks best with the nominal link masses: lighter links "
                    "make the nominal gravity feed-forward too strong, heavier ones too weak, "
                    "and the IAE grows either way.")
    else:
        para.append("The smallest IAE is at a link-mass scale of "
                    + ", ".join(f"{best_scale[n]:g} ({LABEL[n]})" for n in CTRLS) + ".")
    divs = [f"{LABEL[n]} diverges from a scale of {heavy[n]:g}" for n in CTRLS
            if heavy[n] is not None]
    divs += [f"{LABEL[n]} diverges below {light[n]:g}" for n in CTRLS if light[n] is not None]
    para.append("; ".join(divs) + "; the others do not diverge between 0.6 and 1.4."
                if divs else "No controller diverges between 0.6 and 1.4.")
    small = max(fr_range.values()) < 1.25
    para.append(f"Friction {'matters little' if small else 'matters'} on this arm: from none "
                "to 8 × the nominal, the IAE changes by a factor of at most "
                + ", ".join(f"{fr_range[n]:.2f} ({LABEL[n]})" for n in CTRLS)
                + (" — the 5 kg links dwarf Fv = 0.003 N·m·s/rad and Fs = 0.04 N·m."
                   if small else "."))
    w(" ".join(para))
    w("")
    w("## 3. Monte Carlo")
    w("")
    w(f"`arm3dof sweep SCENARIO --samples {SWEEP_SAMPLES} --seed 0` draws each sample's "
      "plant independently: payload ~ U[0, 2] kg at the tool, link masses × U[0.8, 1.2], "
      "friction × LogU[0.5, 2], and the seed of the disturbance noise (see "
      "`arm3dof.studies.sweep`). A run *fails* if it diverges or a joint is not within 2 % of its "
      "step at 10 s. Simulated here with RK4 × 1, the package's default.")
    w("")
    for scn, res in sweeps.items():
        w(f"**{scn}** ({SWEEP_SAMPLES} samples):")
        w("")
        w("| controller | failed | diverged | not settled | settling [s] median (q25–q75) | "
          "overshoot [%] median (q25–q75) | J median (q25–q75) |")
        w("|:---|---:|---:|---:|---:|---:|---:|")
        for n in CTRLS:
            s = res.stats[n]

            def span(q, d=3):
                return f"{f(q['median'], d)} ({f(q['q25'], d)}–{f(q['q75'], d)})"

            w(f"| {LABEL[n]} | {100 * s['failure_rate']:.1f} % | {s['diverged']} | "
              f"{s['not_settled']} | {span(s['settling_time'])} | "
              f"{span(s['overshoot'], 2)} | {span(s['cost'])} |")
        w("")
        w(f"![sweep {scn}](figures/robustness_sweep_{scn}.png)")
        w("")
    st = sweeps["step"].stats
    best = min(CTRLS, key=lambda n: st[n]["failure_rate"])
    para = [f"On the step, {LABEL[best]} fails least ({100 * st[best]['failure_rate']:.1f} %"
            f"); " + ", ".join(f"{LABEL[n]} {100 * st[n]['failure_rate']:.1f} % "
                               f"({st[n]['diverged']} diverged)" for n in CTRLS if n != best)
            + "."]
    near = []
    for n in CTRLS:
        e = unsettled_final["step"][n]
        if e.size:
            near.append(f"{LABEL[n]} {np.median(e):.4f} rad ({100 * np.mean(e < 0.04):.0f} % "
                        "of them within 0.04 rad)")
    if near:
        para.append("The runs that fail without diverging end outside the 2 % band (0.02 rad "
                    "on joints 1 and 2, 0.04 rad on joint 3); their median largest error at "
                    "10 s is " + "; ".join(near) + ".")
    w(" ".join(para))
    w("")
    w("## Reproduce")
    w("")
    w("```")
    w("python scripts/robustness.py                       # this document")
    w(f"arm3dof sweep step --samples {SWEEP_SAMPLES} --seed 0     # one sweep; "
      "--workers N or --dask ADDRESS to spread it")
    w("```")
    w("")
    atomic_write_text(DOC, "\n".join(L))
    print(f"wrote {DOC.relative_to(ROOT)} and {len(list(FIGDIR.glob('robustness_*.png')))} "
          f"figures in {elapsed:.1f} s", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
