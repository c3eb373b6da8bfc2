"""Sections 2-4 of docs/reproduction.md: the step response against the thesis's tables, the
plant's evaluation schemes (the appendix code's), and STSMC against the control period h and
the RK4 substeps, with the joint-1 inertia that explains it."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from _reproduce_common import (
    CELL_LEGEND,
    CTRLS,
    DYN,
    FIGS,
    JOINTS,
    LABEL,
    SCHEMES,
    AppendixPlant,
    StepRuns,
    cell,
    f,
    fd,
    max_abs_diff,
    metrics,
    run,
    savefig,
    step4,
    table,
    xlim,
)
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from arm3dof import load_gains, simulate
from arm3dof.controllers import CONTROLLERS, get_controller
from arm3dof.presets import get_preset
from arm3dof.simulate import SimResult
from arm3dof.thesis import analytic as an
from arm3dof.viz.plots import plot_positions, plot_torques

_STEP_KEYS = ("rise_time", "settling_time", "overshoot", "undershoot")
#: The thesis's step figures (Tables 5.3–5.15): controller -> per joint (rise, settling,
#: overshoot, undershoot).
THESIS_STEP = {n: tuple(zip(*(r["metrics"][k] for k in _STEP_KEYS), strict=True))
               for n in CONTROLLERS if (r := get_preset("thesis").reported(n, "step"))}


# ----------------------------------------------------------------------------- 2. step table
def section_step_table(base: StepRuns, figs: dict[str, str]) -> list[str]:
    """Our step figures (scheme A) against Tables 5.3-5.15, and the PID joint-3 overshoot."""
    step, R, M, var_m = base.step, base.results, base.metrics, base.var_m
    runs3 = {LABEL[n]: R[n] for n in CTRLS}
    figs["step_pos"] = savefig(xlim(plot_positions(runs3), 0, 4), "step_positions.png")
    figs["step_tau"] = savefig(xlim(plot_torques(runs3), 0, 1.5), "step_torques.png")
    md: list[str] = []
    add = md.append
    # --- 2. step table
    add("## 2. Step response against Tables 5.3–5.15\n")
    add("Package default simulation (scheme A). Thesis values from `arm3dof.thesis."
        "THESIS_STEP` (Table 5.4's STSMC undershoot 3.7580 % is taken as the text's "
        "0.3758 %). Δ = ours − thesis.\n")
    rows = []
    for n in CTRLS:
        for j in range(3):
            ours = step4(M[n].step[j])
            th = THESIS_STEP[n][j]
            row = [LABEL[n] if j == 0 else "", str(j + 1)]
            for i in range(4):
                d = 2 if i >= 2 else 4
                row += [f(ours[i], d), f(th[i], d), fd(ours[i] - th[i], d)]
            rows.append(row)
    head = ["controller", "joint"]
    for lab in FIGS:
        head += [lab, "thesis", "Δ"]
    add(table(head, rows, left=2) + "\n")
    add(f"![step positions]({figs['step_pos']})\n")
    add(f"![step torques]({figs['step_tau']})\n")
    add("Step response, first 4 s (positions) and 1.5 s (torques); the rest is flat.\n")

    pid_j3 = M["pid"].step[2].overshoot
    pid_j3_d = var_m[("D", "pid")].step[2].overshoot
    th_j3 = THESIS_STEP["pid"][2][2]
    dq3 = abs(step.reference.targets[0][2] - step.q0[2])
    add(f"The thesis's PID joint-3 overshoot ({th_j3} %) is {f(th_j3 / pid_j3_d, 3)} × ours "
        f"in scheme D ({f(pid_j3_d, 4)} %; {f(pid_j3, 4)} % in scheme A), while the rise and "
        f"settling times of that joint match: consistent with the overshoot of that joint "
        f"having been divided by 1 rad instead of by its {dq3:g} rad step (an inference; the "
        f"thesis does not say how it computed it).\n")
    return md


# ----------------------------------------------------------------------------- 3. schemes
def section_schemes(base: StepRuns, hst: HStudy) -> list[str]:
    """The four evaluation schemes of the plant (SCHEMES) against the thesis."""
    step, R, var_m, inertia = base.step, base.results, base.var_m, hst.inertia
    # sanity: the closed-form plant evaluated per stage equals Pinocchio
    chk_a = simulate(AppendixPlant(step.friction),
                     get_controller("stsmc")(DYN, load_gains("thesis", "stsmc")),
                     step.reference, np.array(step.q0),
        duration=step.duration, h=step.h, friction=None, joint_names=JOINTS, backend="numpy")
    dev_analytic = float(np.nanmax(np.abs(chk_a.q - R["stsmc"].q)))
    md: list[str] = []
    add = md.append
    # --- 3. schemes
    add("## 3. How the plant is evaluated: the appendix scheme\n")
    add("In the appendix code, M⁻¹ (`MI`), C (`b11`…`b33`, with the sampled velocities), G "
        "and the friction `Fv` are computed once per control step and reach the state "
        "derivative `fun` as globals, so RK4 integrates with them frozen at the sample (only "
        "the velocity multiplying C changes inside the step). The SMC listing has no Coulomb "
        "term (`Fv = bv*x`); the PID and STSMC listings call `sgn`, which is not a base-MATLAB "
        "function. The package evaluates the model at every RK4 stage (the exact equations "
        "(3.63)). Four schemes:\n")
    for k, v in SCHEMES.items():
        add(f"- **{k}**: {v}")
    add("")
    add(f"Schemes B–D use the closed-form model of `arm3dof.thesis.analytic` in a plant class "
        f"local to this script; evaluated per stage it matches the Pinocchio plant to "
        f"{dev_analytic:.1e} rad over the STSMC step.\n")
    add("Largest |ours − thesis| over the three joints:\n")
    rows = []
    for n in CTRLS:
        for s in SCHEMES:
            d = max_abs_diff(var_m[(s, n)], n)
            rows.append([LABEL[n] if s == "A" else "", s, f(d[0], 4), f(d[1], 4), f(d[2], 3),
                         f(d[3], 3)])
    add(table(["controller", "scheme", "rise [s]", "settling [s]", "overshoot [pp]",
               "undershoot [pp]"], rows, left=2) + "\n")
    add("Step figures per scheme (" + CELL_LEGEND[7:-1].lower() + "):\n")
    rows = []
    for n in CTRLS:
        rows.append([LABEL[n], "thesis"] + [
            f"{f(THESIS_STEP[n][j][0], 3)} / {f(THESIS_STEP[n][j][1], 3)} / "
            f"{f(THESIS_STEP[n][j][2], 2)} / {f(THESIS_STEP[n][j][3], 2)}" for j in range(3)])
        for s in SCHEMES:
            rows.append(["", s] + [cell(var_m[(s, n)].step[j]) for j in range(3)])
    add(table(["controller", "scheme", "joint 1", "joint 2", "joint 3"], rows, left=2) + "\n")
    fs = float(np.max(step.friction.coulomb))
    m11min = inertia[("stsmc", 0.01)]["min_m11"]
    ba = max(max(abs(x - y) for x, y in zip(step4(var_m[("B", n)].step[j]),
                                             step4(var_m[("A", n)].step[j]), strict=True))
             for n in CTRLS for j in range(3))
    set_d = max(abs(var_m[("D", n)].step[j].settling_time - THESIS_STEP[n][j][1])
                for n in ("pid", "smc") for j in range(3))
    add(f"Friction: holding the friction over the step (B vs A) changes the figures by at "
        f"most {f(ba, 3)} (s or pp). The Coulomb term is small against torques of tens of "
        f"N·m, but not on joint 1 near the small-inertia configuration (section 4): "
        f"Fs / min m11 = {fs:g} / {f(m11min, 4)} ≈ {f(fs / m11min, 0)} rad/s². Dropping it "
        f"(C → D) is what brings the PID and SMC joint-1 settling times onto the thesis's. "
        f"The remaining PID/SMC settling differences in D (≤ {f(set_d, 4)} s) are about one "
        f"control period; MATLAB's `stepinfo` may place the settling instant differently "
        f"between samples.\n")
    add("STSMC gets *worse* in the appendix scheme (C, D), not better: the thesis's STSMC "
        "table is not explained by how the code integrates the plant, while its PID and SMC "
        "tables are.\n")
    return md


# ----------------------------------------------------------------------------- 4. h, substeps
@dataclass(frozen=True)
class HStudy:
    """The step against the control period h and the RK4 substeps, and the joint-1 inertia
    m11 along the step trajectory."""

    hs: tuple[float, ...]
    subs: tuple[int, ...]
    sweep: dict[tuple[float, int], Any]  # STSMC, scheme A: (h, substeps) -> metrics
    sweep_d: dict[float, Any]  # STSMC, scheme D: h -> metrics
    sweep_other: dict[tuple[str, float], Any]  # PID, SMC: (controller, h) -> metrics
    h_runs: dict[str, SimResult]  # STSMC per h, for the figure
    inertia: dict[tuple[str, float], dict[str, float]]  # (controller, h) -> m11 figures
    m11_q0: float


def run_h_study(base: StepRuns) -> HStudy:
    """The runs of section 4 (the summary and section 3 use some of them too)."""
    step, R = base.step, base.results
    # h x substeps for STSMC (scheme A), and h for scheme D
    hs, subs = (0.01, 0.005, 0.001), (1, 4, 10)
    sweep = {}
    for h in hs:
        for n_sub in subs:
            sc = step.with_options(h=h, substeps=n_sub)
            sweep[(h, n_sub)] = metrics("stsmc", run("stsmc", sc))
    sweep_d = {h: metrics("stsmc", run("stsmc", step.with_options(h=h), "D")) for h in hs}
    sweep_other = {(n, h): metrics(n, run(n, step.with_options(h=h))) for n in ("pid", "smc")
                   for h in (0.01, 0.001)}
    h_runs = {f"h = {h} s": run("stsmc", step.with_options(h=h)) for h in hs}
    inertia = {}
    target1 = float(step.reference.targets[0][0])
    near1 = step.q0[0] + 0.98 * (target1 - step.q0[0])
    for n in CTRLS:
        for h in (0.01, 0.001):
            res = R[n] if h == 0.01 else run(n, step.with_options(h=h))
            m11 = an.mass_matrix(res.q[0])[:, 0, 0]
            k = int(np.argmin(m11))
            # θ1 first within 2 % of its step from the target
            kc = int(np.flatnonzero(res.q[0, :, 0] >= near1)[0])
            inertia[(n, h)] = dict(
                min_m11=float(m11[k]), t_min=float(res.t[k]), v_min=float(res.v[0, k, 0]),
                t_cross=float(res.t[kc]), v_cross=float(res.v[0, kc - 1, 0]),
                m11_cross=float(m11[kc]), vmax=float(np.abs(res.v[0, :, 0]).max()))
    m11_q0 = float(an.mass_matrix(np.array(step.q0))[0, 0, 0])
    return HStudy(hs, subs, sweep, sweep_d, sweep_other, h_runs, inertia, m11_q0)


def fig_h_sensitivity(runs: dict[str, SimResult]) -> Figure:
    """STSMC joint 1 for several h: position, speed, and the joint-1 inertia m11."""
    fig = Figure(figsize=(12.0, 3.6), layout="constrained")
    FigureCanvasAgg(fig)
    axs = [fig.add_subplot(1, 3, k + 1) for k in range(3)]
    colors = ("#2ca02c", "#9467bd", "#d62728", "#7f7f7f")
    for (label, res), c in zip(runs.items(), colors, strict=False):
        m = res.t <= 1.0
        axs[0].plot(res.t[m], res.q[0, m, 0], color=c, label=label)
        axs[1].plot(res.t[m], res.v[0, m, 0], color=c, label=label)
        axs[2].semilogy(res.t[m], an.mass_matrix(res.q[0, m])[:, 0, 0], color=c, label=label)
    axs[0].axhline(6.0, color="black", ls="--", lw=1)
    axs[0].axhline(6.02, color="gray", ls=":", lw=1)
    axs[0].set_ylabel("θ1 [rad]")
    axs[1].set_ylabel("θ̇1 [rad/s]")
    axs[2].set_ylabel("m11(θ) [kg·m²]")
    for ax in axs:
        ax.set_xlabel("time [s]")
        ax.grid(True, alpha=0.3)
    axs[0].legend(fontsize=8)
    fig.suptitle("STSMC, step: joint 1 against the control period h (RK4, 1 substep)")
    return fig


def section_h_study(base: StepRuns, hst: HStudy, figs: dict[str, str]) -> list[str]:
    """STSMC's step figures against h and substeps, and why: the joint-1 inertia."""
    var_res, hs, subs, sweep = base.var_res, hst.hs, hst.subs, hst.sweep
    sweep_d, sweep_other, h_runs = hst.sweep_d, hst.sweep_other, hst.h_runs
    inertia, m11_q0 = hst.inertia, hst.m11_q0
    h_fig_runs = dict(h_runs)
    h_fig_runs["h = 0.01 s, scheme D"] = var_res[("D", "stsmc")]
    figs["h"] = savefig(fig_h_sensitivity(h_fig_runs), "stsmc_h_sensitivity.png")
    ist = inertia[("stsmc", 0.01)]
    md: list[str] = []
    add = md.append
    # --- 4. STSMC sensitivity
    add("## 4. STSMC against the control period h and the RK4 step\n")
    add("Scheme A, the plant integrated by RK4 with `substeps` steps per control period "
        "(RK4 step h / substeps). Cells: overshoot [%] / settling [s].\n")
    rows = []
    for h in hs:
        for n_sub in subs:
            m = sweep[(h, n_sub)]
            rows.append([f"{h}", str(n_sub), f"{h / n_sub:.4g}"]
                        + [f"{f(m.step[j].overshoot, 2)} / {f(m.step[j].settling_time, 3)}"
                           for j in range(3)]
                        + [f(m.step[1].undershoot, 2), f(m.cost, 4),
                           " / ".join(f(x, 1) for x in m.chattering)])
    rows.append(["thesis", "", ""] + [f"{THESIS_STEP['stsmc'][j][2]} / "
                                      f"{THESIS_STEP['stsmc'][j][1]}" for j in range(3)]
                + [f"{THESIS_STEP['stsmc'][1][3]}", "", ""])
    add(table(["h [s]", "substeps", "RK4 step [s]", "joint 1", "joint 2", "joint 3",
               "joint-2 undershoot [%]", f"J (w = {get_controller('stsmc').cost_weight})",
               "TV(u) [N·m/s]"],
              rows, left=3) + "\n")
    add("The same in the appendix scheme D (1 substep):\n")
    rows = [[f"{h}"] + [f"{f(sweep_d[h].step[j].overshoot, 2)} / "
                        f"{f(sweep_d[h].step[j].settling_time, 3)}" for j in range(3)]
            for h in hs]
    add(table(["h [s]", "joint 1", "joint 2", "joint 3"], rows) + "\n")
    add("PID and SMC for comparison (scheme A, 1 substep):\n")
    rows = []
    for n in ("pid", "smc"):
        for h in (0.01, 0.001):
            m = sweep_other[(n, h)]
            rows.append([LABEL[n] if h == 0.01 else "", f"{h}"] + [cell(m.step[j])
                                                                   for j in range(3)])
    add(table(["controller", "h [s]", "joint 1", "joint 2", "joint 3"], rows, left=2) + "\n")
    add(CELL_LEGEND + "\n")
    add("Joint-1 inertia on the step trajectory: its minimum, and the moment joint 1 first "
        "comes within 2 % of its target (θ1 ≥ 5.98 rad):\n")
    rows = []
    for n in CTRLS:
        for h in (0.01, 0.001):
            d = inertia[(n, h)]
            rows.append([LABEL[n] if h == 0.01 else "", f"{h}", f(d["min_m11"], 4),
                         f(d["t_min"], 2), f(d["t_cross"], 2), f(d["v_cross"], 2),
                         f(d["m11_cross"], 4), f(d["vmax"], 2)])
    add(table(["controller", "h [s]", "min m11 [kg·m²]", "at t [s]", "θ1 ≥ 5.98 at t [s]",
               "θ̇1 then [rad/s]", "m11 then [kg·m²]", "max |θ̇1| [rad/s]"], rows,
              left=2) + "\n")
    add(f"![STSMC against h]({figs['h']})\n")
    ip, i_s = inertia[("pid", 0.01)], inertia[("smc", 0.01)]
    add(f"m11 = m2 (l2 C2)² + m3 (l2 C2 + l3 C23)² (point masses) vanishes when link 2 is "
        f"vertical and the tool point is on the joint-1 axis; every run takes θ2 from 1 to "
        f"2 rad through π/2. "
        f"STSMC's joint 1 nears its target at {f(ist['v_cross'], 1)} rad/s while m11 is "
        f"{f(ist['m11_cross'], 4)} kg·m² ({f(m11_q0 / ist['m11_cross'], 0)}× less than at "
        f"the start); the torque, held for h, then over-corrects and the joint rings until "
        f"the inertia grows again. PID and SMC near their target at "
        f"{f(ip['v_cross'], 1)} and {f(i_s['v_cross'], 1)} rad/s with m11 = "
        f"{f(ip['m11_cross'], 4)} and {f(i_s['m11_cross'], 4)} kg·m². "
        f"With h = 0.001 s STSMC's joint 1 passes smoothly (max |θ̇1| "
        f"{f(inertia[('stsmc', 0.001)]['vmax'], 1)} rad/s). The grey curve is the appendix "
        f"scheme D at h = 0.01 s.\n")
    return md
