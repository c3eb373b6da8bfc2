"""Sections 5 and 6 of docs/reproduction.md: erratum G (the printed gravity vector (3.57), in
open and closed loop), the cost J and the thesis's claim, and the switching function and
law of the sliding-mode controllers."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from _reproduce_common import (
    CELL_LEGEND,
    CTRLS,
    DYN,
    LABEL,
    StepRuns,
    cell,
    cost_appendix,
    f,
    metrics,
    run,
    savefig,
    step4,
    table,
)

from arm3dof import load_scenario
from arm3dof.analysis.metrics import cost_j
from arm3dof.exceptions import Diverged
from arm3dof.model.perturbations import Friction
from arm3dof.scenarios import Scenario
from arm3dof.simulate import SimResult
from arm3dof.thesis import analytic as an
from arm3dof.viz.plots import plot_positions


# ----------------------------------------------------------------------------- 5. erratum G
@dataclass(frozen=True)
class PrintedG:
    """G at two configurations, and the step with the printed G in plant and/or controller."""

    g_rows: list[tuple[str, np.ndarray, np.ndarray, np.ndarray]]  # Pinocchio, closed form, printed
    g_cases: dict[tuple[str, str], Any]  # (controller, case) -> metrics or "diverged at …"
    g_cases_d: dict[str, Any]  # printed G in both, scheme D
    g_shift: dict[str, tuple[float, str, int, str]]  # largest change of a step figure


def printed_g_runs(base: StepRuns) -> PrintedG:
    """G at θ(0) and θr; the step with the printed G shared, or in the controller only."""
    step, M = base.step, base.metrics
    # erratum G
    q0 = np.array(step.q0)
    qf = np.array(step.reference.targets[0])
    g_rows = []
    for lab, q in (("θ(0) = [5, 1, 1]", q0), ("θr = [6, 2, 3]", qf)):
        gp = DYN.gravity(q)[0]
        ga = an.gravity(q)[0]
        gt = an.thesis_gravity_as_printed(q)[0]
        g_rows.append((lab, gp, ga, gt))
    g_cases = {}
    for n in CTRLS:
        g_cases[(n, "true G in plant and controller")] = M[n]
        g_cases[(n, "printed G in plant and controller")] = metrics(
            n, run(n, step, printed_g="both"))
        try:
            g_cases[(n, "printed G in the controller only")] = metrics(
                n, run(n, step, printed_g="controller"))
        except Diverged as exc:
            g_cases[(n, "printed G in the controller only")] = f"diverged at {exc.time:.2f} s"
    g_cases_d = {n: metrics(n, run(n, step, "D", printed_g="both")) for n in CTRLS}
    units = ("s", "s", "pp", "pp")
    names4 = ("rise time", "settling time", "overshoot", "undershoot")
    g_shift = {}
    for n in CTRLS:
        best = (-1.0, "", 0, "")
        for j in range(3):
            new_ = step4(g_cases[(n, "printed G in plant and controller")].step[j])
            for i, (x, y) in enumerate(zip(new_, step4(M[n].step[j]), strict=True)):
                if abs(x - y) > best[0]:
                    best = (abs(x - y), names4[i], j + 1, units[i])
        g_shift[n] = best
    return PrintedG(g_rows, g_cases, g_cases_d, g_shift)


@dataclass(frozen=True)
class OpenLoopRuns:
    """τ = 0 from θ(0): true G, printed G, and true G without Coulomb friction."""

    ol: Scenario
    ol_true: SimResult
    ol_printed: SimResult
    ol_nc: SimResult
    a0_true: np.ndarray  # θ̈(0)
    a0_printed: np.ndarray


def open_loop_runs(step: Scenario, figs: dict[str, str]) -> OpenLoopRuns:
    """The open-loop runs and θ̈(0); writes the open-loop figure."""
    q0 = np.array(step.q0)
    ol = load_scenario("openloop")
    ol_true = run("openloop", ol)
    ol_printed = run("openloop", ol, "A", printed_g="both")
    from dataclasses import replace as _replace
    ol_nc = run("openloop", _replace(ol, friction=Friction(viscous=ol.friction.viscous,
                                                          coulomb=0.0)))
    a0_true = DYN.aba(q0, np.zeros(3), np.zeros(3))[0]
    a0_printed = np.linalg.solve(an.mass_matrix(q0)[0], -an.thesis_gravity_as_printed(q0)[0])
    figs["ol"] = savefig(plot_positions({"true G (Pinocchio)": ol_true,
                                         "printed G (3.57)": ol_printed}), "openloop.png")
    return OpenLoopRuns(ol, ol_true, ol_printed, ol_nc, a0_true, a0_printed)


def section_erratum_g(base: StepRuns,
                      figs: dict[str, str]) -> tuple[list[str], dict[str, tuple]]:
    """The printed G against the true one; returns the lines and the largest step shifts."""
    pg, olr = printed_g_runs(base), open_loop_runs(base.step, figs)
    var_m = base.var_m
    g_rows, g_cases, g_cases_d, g_shift = pg.g_rows, pg.g_cases, pg.g_cases_d, pg.g_shift
    ol, ol_true, ol_printed, ol_nc = olr.ol, olr.ol_true, olr.ol_printed, olr.ol_nc
    a0_true, a0_printed = olr.a0_true, olr.a0_printed
    fs = float(np.max(base.step.friction.coulomb))
    md: list[str] = []
    add = md.append
    # --- 5. erratum G
    add("## 5. Erratum G (printed gravity vector)\n")
    rows = []
    for lab, gp, ga, gt in g_rows:
        rows.append([lab, " / ".join(f(x, 3) for x in gp), " / ".join(f(x, 3) for x in ga),
                     " / ".join(f(x, 3) for x in gt)])
    add(table(["configuration", "Pinocchio G [N·m]", "closed-form G [N·m]",
               "printed G (3.57) [N·m]"], rows) + "\n")
    k1s = int(np.flatnonzero(ol_true.t >= 1.0)[0])
    add(f"At θ(0) the open-loop acceleration is θ̈(0) = "
        f"[{', '.join(f(x, 2) for x in a0_true)}] rad/s² with the true G and "
        f"[{', '.join(f(x, 2) for x in a0_printed)}] rad/s² with the printed one. Open loop "
        f"(τ = 0, friction on) the two plants fall differently: θ(1 s) = "
        f"[{', '.join(f(x, 2) for x in ol_true.q[0, k1s])}] rad (true) vs "
        f"[{', '.join(f(x, 2) for x in ol_printed.q[0, k1s])}] rad (printed). The falling "
        f"arm is a chaotic double pendulum, so late values (θ(10 s)) depend on rounding; "
        f"compare the first seconds.\n")
    add(f"![open loop]({figs['ol']})\n")
    add("Closed loop, step, scheme A (" + CELL_LEGEND[7:-1].lower() + "):\n")
    rows = []
    for n in CTRLS:
        for k, lab in enumerate(("true G in plant and controller",
                                 "printed G in plant and controller",
                                 "printed G in the controller only")):
            m = g_cases[(n, lab)]
            if isinstance(m, str):
                rows.append([LABEL[n] if k == 0 else "", lab, m, "", ""])
            else:
                rows.append([LABEL[n] if k == 0 else "", lab]
                            + [cell(m.step[j]) for j in range(3)])
    add(table(["controller", "G", "joint 1", "joint 2", "joint 3"], rows, left=2) + "\n")
    same_d = all(
        max(abs(x - y) for x, y in zip(step4(g_cases_d[n].step[j]),
                                       step4(var_m[("D", n)].step[j]), strict=True)) < 1e-9
        for n in CTRLS for j in range(3))
    add("Shared by plant and controller, the printed G acts only through its variation "
        "inside a control step (scheme A). Largest change of a step figure: "
        + "; ".join(f"{LABEL[n]} {g_shift[n][1]} of joint {g_shift[n][2]} by "
                    f"{f(g_shift[n][0], 3)} {g_shift[n][3]}" for n in CTRLS)
        + f". In the appendix "
        f"scheme, where G is frozen at the sample on both sides, it cancels exactly (scheme D "
        f"results identical: {'yes' if same_d else 'no'}). A controller cancelling the "
        f"printed G on a plant with the true one (a mismatch of tens of N·m) fails, as the "
        f"last rows show.\n")
    drift = float(np.abs(ol_true.q[0, :, 0] - ol.q0[0]).max())
    drift_nc = float(np.abs(ol_nc.q[0, :, 0] - ol.q0[0]).max())
    add(f"Open loop, joint 1 should stay at rest (G1 = 0 and every term of its equation "
        f"carries θ̇1). In the Pinocchio run it drifts by {drift * 1e3:.1f} mrad: the "
        f"sign-law Coulomb term turns a velocity that is zero up to rounding into "
        f"±{fs:g} N·m on a joint whose inertia nearly vanishes. With Fs = 0 the drift is "
        f"{drift_nc:.1e} rad. The dashed line in the figure is the step target, for scale "
        f"only.\n")
    return md, g_shift


# ----------------------------------------------------------------------------- 6. cost, claim
def section_cost(base: StepRuns) -> list[str]:
    """J three ways, torque variation, and the settling/TV rankings behind the claim."""
    R, M, var_res = base.results, base.metrics, base.var_res
    md: list[str] = []
    add = md.append
    # --- 6. cost and the claim
    add("## 6. Cost J and the thesis's claim\n")
    rows = []
    for n in CTRLS:
        m = M[n]
        rows.append([LABEL[n], f(m.cost, 4) + f" (w = {m.w:g})",
                     f(float(cost_j(R[n], 0.1)[0]), 4), f(cost_appendix(R[n]), 4),
                     f(cost_appendix(var_res[('D', n)]), 4),
                     " / ".join(f(x, 1) for x in m.chattering),
                     " / ".join(f(x, 1) for x in m.peak_torque)])
    add(table(["controller", "J, text's w", "J, w = 0.1", "J as the appendix computes it",
               "appendix J, scheme D", "TV(u) per joint [N·m/s]", "peak |u| [N·m]"], rows) + "\n")
    add("J (4.25) is the trapezoid of Σ|e| + w Σ|u − u(T)| over 10 s. \"As the appendix "
        "computes it\" uses the code's buffer, whose row k holds θ(t_k) but u and e from "
        "t_{k−1} (row 0: u = 0), and w = 0.1. The thesis reports no J values to compare "
        "with. TV(u) is the total variation of the torque per second.\n")
    rows = []
    for j in range(3):
        order = sorted(CTRLS, key=lambda n: M[n].step[j].settling_time)
        tv = sorted(CTRLS, key=lambda n: M[n].chattering[j])
        rows.append([str(j + 1), " < ".join(f"{LABEL[n]} {f(M[n].step[j].settling_time, 3)}"
                                            for n in order),
                     " < ".join(f"{LABEL[n]} {f(M[n].chattering[j], 1)}" for n in tv)])
    add(table(["joint", "settling time [s], fastest first", "TV(u) [N·m/s], smallest first"],
              rows) + "\n")
    return md


def section_switching(step: Scenario) -> list[str]:
    """Sign, sat and tanh switching, thesis and full law (the end of section 6)."""
    # switching function and law
    sw_cases = [("stsmc", "tanh(s/0.6), thesis law (default)", {}),
                ("stsmc", "sign(s), thesis law", {"switching": "sign"}),
                ("stsmc", "sat(s/0.6), thesis law", {"switching": "sat"}),
                ("stsmc", "tanh(s/0.6), full law (− M c∘ė)", {"law": "full"}),
                ("smc", "tanh(s/0.9), thesis law (default)", {}),
                ("smc", "sign(s), thesis law (Figs 5.20–5.22)", {"switching": "sign"}),
                ("smc", "tanh(s/0.9), full law (− M c∘ė)", {"law": "full"})]
    sw_res = [(n, lab, run(n, step, **o)) for n, lab, o in sw_cases]
    sw_res_d = {lab: run(n, step, "D", **o) for n, lab, o in sw_cases}
    md: list[str] = []
    add = md.append
    add("Switching function and law, step, h = 0.01 s (" + CELL_LEGEND[7:-1].lower()
        + "; TV per joint [N·m/s]):\n")
    rows = []
    for n, lab, res in sw_res:
        m = metrics(n, res)
        md_ = metrics(n, sw_res_d[lab])
        rows.append([LABEL[n], lab] + [cell(m.step[j]) for j in range(3)]
                    + [" / ".join(f(x, 0) for x in m.chattering), f(m.cost, 3),
                       f"{f(md_.step[0].overshoot, 2)} / {f(md_.step[1].overshoot, 2)}"])
    add(table(["controller", "variant", "joint 1", "joint 2", "joint 3", "TV(u)", "J",
               "scheme D: overshoot j1 / j2 [%]"], rows, left=2) + "\n")
    tv_sign = {n: max(metrics(n, r).chattering) for n, lab, r in sw_res if "sign" in lab}
    tv_tanh = {n: max(metrics(n, r).chattering) for n, lab, r in sw_res if "default" in lab}
    add(f"With sign(s) both sliding-mode controllers chatter (largest TV(u) "
        f"{f(tv_sign['smc'], 0)} N·m/s for SMC, {f(tv_sign['stsmc'], 0)} N·m/s for STSMC, "
        f"against {f(tv_tanh['smc'], 0)} and {f(tv_tanh['stsmc'], 0)} with tanh): at "
        f"h = 0.01 s the super-twisting structure does not remove it, the tanh boundary "
        f"layer does. The full law (with −M c∘ė) is the only variant that removes STSMC's "
        f"joint-1 overshoot, with a slower rise.\n")
    return md
