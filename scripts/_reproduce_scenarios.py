"""Sections 7-9 of docs/reproduction.md: disturbance rejection, the set-point change, and
sine and ramp tracking."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from _reproduce_common import (
    CELL_LEGEND,
    CTRLS,
    LABEL,
    Runs,
    StepRuns,
    cell,
    experiment,
    f,
    metrics,
    run,
    savefig,
    table,
)

from arm3dof import load_gains, load_scenario
from arm3dof.analysis.metrics import chattering, step_info
from arm3dof.scenarios import Scenario
from arm3dof.thesis import analytic as an
from arm3dof.viz.plots import plot_overview, plot_positions


# ----------------------------------------------------------------------------- 7. disturbance
@dataclass(frozen=True)
class DisturbanceRuns:
    """The disturbance scenario, and per controller: the deviation from the undisturbed
    step, the recovery, the late RMS error, and the static balance against the pulse."""

    dist: Scenario
    exp_d: Runs
    rows: dict[str, tuple[np.ndarray, list[float], np.ndarray]]  # (dev, back, rms)
    gains: dict[str, dict[str, Any]]
    static: dict[str, float]

    @property
    def peak(self) -> dict[str, float]:
        """Joint 1's peak deviation from the undisturbed step, per controller."""
        return {n: float(self.rows[n][0][0]) for n in CTRLS}

    @property
    def worst(self) -> str:
        """The controller whose joint 1 the pulse pushes furthest."""
        pk = self.peak
        return max(CTRLS, key=lambda n: pk[n])


def disturbance_runs(base: StepRuns) -> DisturbanceRuns:
    """Run the disturbance scenario; measure it against the undisturbed step (``base``)."""
    R = base.results
    dist = load_scenario("disturbance")
    exp_d = experiment(dist)
    # disturbance: deviation from the undisturbed step run, recovery, static balance
    pulse = dist.disturbance.pulses[0]
    dist_rows = {}
    for n in CTRLS:
        res = exp_d.results[n]
        t = res.t
        late = t >= pulse.start
        dev = np.abs(res.q[0] - R[n].q[0])[late].max(axis=0)
        back = []
        for j in range(3):
            si = step_info(t[late], res.q[0, late, j], float(res.q_ref[-1, j]),
                           y0=float(dist.q0[j]))
            back.append(si.settling_time if si.settling_time > pulse.start + 1e-9
                        else float("-inf"))
        rms = np.sqrt((res.e[0][t >= 5.0] ** 2).mean(axis=0)) * 1e3
        dist_rows[n] = (dev, back, rms)
    gains = {n: load_gains("thesis", n) for n in CTRLS}

    def solve(fun: Callable[[float], float], hi: float = 100.0) -> float:
        lo = 0.0
        for _ in range(200):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if fun(mid) < 0 else (lo, mid)
        return 0.5 * (lo + hi)

    amp = pulse.amplitude
    g_p, g_s, g_t = gains["pid"], gains["smc"], gains["stsmc"]
    static = {
        "pid": amp / g_p["kp"],
        "smc": solve(lambda x: g_s["k"][0] * x + g_s["eta"][0] * np.tanh(x / 0.9) - amp)
        / g_s["c"][0],
        "stsmc": solve(lambda x: g_t["k1"][0] * np.sqrt(x) * np.tanh(x / 0.6) - amp)
        / g_t["c"][0],
    }
    return DisturbanceRuns(dist, exp_d, dist_rows, gains, static)


def section_disturbance(dr: DisturbanceRuns, figs: dict[str, str]) -> list[str]:
    """The pulse and the noise against each controller (the thesis shows only STSMC)."""
    exp_d, dist_rows, static, worst = dr.exp_d, dr.rows, dr.static, dr.worst
    pulse, noise = dr.dist.disturbance.pulses[0], dr.dist.disturbance.noise
    g_p, g_t = dr.gains["pid"], dr.gains["stsmc"]
    figs["dist"] = savefig(plot_overview({LABEL[n]: exp_d.results[n] for n in CTRLS}),
                           "disturbance.png")
    md: list[str] = []
    add = md.append
    # --- 7. disturbance
    add("## 7. Disturbance rejection (section 5.3)\n")
    add(f"Scenario `disturbance`: the step, plus a {pulse.amplitude:g} N·m {pulse.shape} "
        f"pulse on every joint from {pulse.start:g} s to {pulse.end:g} s, plus white noise "
        f"uniform in [−{noise.amplitude:g}, {noise.amplitude:g}] N·m per joint and control "
        f"period (seed {noise.seed}); the thesis gives neither the pulse per joint nor the "
        f"noise law. The deviation is measured against the undisturbed step run of the same "
        f"controller; the band is 2 % of the original step; \"static balance\" is the joint-1 "
        f"error at which the law's non-integral part alone produces {pulse.amplitude:g} N·m "
        f"with ė = 0 (PID: A/Kp; SMC: k s + η tanh(s/0.9) = A; STSMC: "
        f"k1 |s|^½ tanh(s/0.6) = A; e = s/c).\n")
    rows = []
    for n in CTRLS:
        dev, back, rms = dist_rows[n]
        m = exp_d.metrics[n]
        rows.append([LABEL[n], " / ".join(f(x, 3) for x in dev),
                     " / ".join("never left" if x == float("-inf") else f(x, 2)
                                for x in back),
                     " / ".join(f(x, 2) for x in rms),
                     " / ".join(f(x, 1) for x in m.chattering), f(m.cost, 4),
                     f(static[n], 3)])
    add(table(["controller", "peak |θ − θ undisturbed|, t ≥ 2 s [rad]",
               "back in the 2 % band for good at t [s]", "RMS e, 5–10 s [mrad]",
               "TV(u) [N·m/s]", "J", "joint-1 static balance [rad]"], rows) + "\n")
    add("Values per joint 1 / 2 / 3. Step figures over the whole run (settling includes the "
        "pulse):\n")
    rows = [[LABEL[n]] + [cell(exp_d.metrics[n].step[j]) for j in range(3)] for n in CTRLS]
    add(table(["controller", "joint 1", "joint 2", "joint 3"], rows) + "\n")
    add(f"![disturbance]({figs['dist']})\n")
    slowest = max(CTRLS, key=lambda n: dist_rows[n][1][0])
    add(f"The thesis shows only STSMC under disturbance (Figs 5.53–5.61) and reports no "
        f"numbers. Here joint 1 is pushed furthest under {LABEL[worst]} and recovers last "
        f"under {LABEL[slowest]}. The peak deflections follow the static balance column: "
        f"within the {pulse.end - pulse.start:g} s pulse, the integral terms (Ki = {g_p['ki']:g}, "
        f"k21 = {g_t['k2'][0]:g}) contribute little, and STSMC's k1∘|s|^½ grows only with "
        f"the square root of the surface.\n")
    return md


# ----------------------------------------------------------------------------- 8. set-point
def section_setpoint(figs: dict[str, str]) -> list[str]:
    """Both steps of the set-point change, and joint 1's inertia at each target."""
    setp = load_scenario("setpoint")
    exp_s = experiment(setp)
    figs["setp"] = savefig(plot_overview({LABEL[n]: exp_s.results[n] for n in CTRLS}),
                           "setpoint.png")
    md: list[str] = []
    add = md.append
    # --- 8. set-point
    add("## 8. Set-point change (Figs 5.62–5.67)\n")
    add("θr = [6, 2, 3] rad until 5 s, then [7, 2.5, 3.5] rad. First step: 0–5 s from θ(0); "
        "second step: from 5 s, times measured from 5 s, step from θ(5 s). "
        + CELL_LEGEND + "\n")
    rows = []
    for n in CTRLS:
        res = exp_s.results[n]
        t, q, qr = res.t, res.q[0], res.q_ref
        k5 = int(np.flatnonzero(np.any(qr != qr[0], axis=1))[0])
        s1 = [step_info(t[:k5], q[:k5, j], float(qr[0, j])) for j in range(3)]
        s2 = [step_info(t[k5:] - t[k5], q[k5:, j], float(qr[-1, j])) for j in range(3)]
        rows.append([LABEL[n], "1st (0 s)"] + [cell(x) for x in s1])
        rows.append(["", "2nd (5 s)"] + [cell(x) for x in s2])
    add(table(["controller", "step", "joint 1", "joint 2", "joint 3"], rows, left=2) + "\n")
    t1, t2 = np.array(setp.reference.targets[0]), np.array(setp.reference.targets[1])
    m11s = [float(an.mass_matrix(q)[0, 0, 0]) for q in (np.array(setp.q0), t1, t2)]
    add(f"The second step ({', '.join(f'{x:g}' for x in t2 - t1)} rad) starts from another "
        f"configuration and θ2 = {t1[1]:g} → {t2[1]:g} rad does not pass π/2. Joint 1's "
        f"inertia m11 is {f(m11s[1], 3)} kg·m² at the first target and {f(m11s[2], 3)} at "
        f"the second (θ(0): {f(m11s[0], 3)}); the larger joint-1 overshoot of all three "
        f"controllers on the second step is consistent with the same gains acting on a "
        f"heavier joint.\n")
    add(f"![set-point]({figs['setp']})\n")
    return md


# ----------------------------------------------------------------------------- 9. tracking
def section_tracking(figs: dict[str, str]) -> list[str]:
    """Errors on the sine and the ramp, and why SMC chatters on the sine at h = 0.01 s."""
    sine = experiment(load_scenario("sine"))
    ramp = experiment(load_scenario("ramp"))
    sine_fine = metrics("smc", run("smc", load_scenario("sine").with_options(h=0.001)))
    figs["sine"] = savefig(plot_positions({"STSMC": sine.results["stsmc"]}), "sine_stsmc.png")
    figs["ramp"] = savefig(plot_positions({"STSMC": ramp.results["stsmc"]}), "ramp_stsmc.png")
    g_s = load_gains("thesis", "smc")
    md: list[str] = []
    add = md.append
    # --- 9. tracking
    add("## 9. Sine and ramp tracking (Figs 5.48, 5.49)\n")
    ssc, rsc = load_scenario("sine"), load_scenario("ramp")
    add(f"The thesis gives no amplitude, frequency or slope. Defaults: sine "
        f"{ssc.reference.amplitude[0]:g} rad at {ssc.reference.frequency[0]:g} Hz about θ(0); "
        f"ramp {rsc.reference.slope[0]:g} rad/s from θ(0); friction on, no disturbance. "
        f"Errors after the first second, per joint 1 / 2 / 3:\n")
    rows = []
    for lab, ex in (("sine", sine), ("ramp", ramp)):
        for n in CTRLS:
            res = ex.results[n]
            m = res.t >= 1.0
            e = res.e[0][m]
            rows.append([lab if n == "pid" else "", LABEL[n],
                         " / ".join(f(x, 2) for x in np.sqrt((e**2).mean(axis=0)) * 1e3),
                         " / ".join(f(x, 2) for x in np.abs(e).max(axis=0) * 1e3),
                         " / ".join(f(x, 1) for x in chattering(res)[0])])
    add(table(["reference", "controller", "RMS e [mrad]", "max |e| [mrad]", "TV(u) [N·m/s]"],
              rows, left=2) + "\n")
    add(f"![sine]({figs['sine']})\n")
    add(f"![ramp]({figs['ramp']})\n")
    from arm3dof.controllers import SMC as _SMC
    loop_g = g_s["k"][2] + g_s["eta"][2] / _SMC.default_eps
    meff = {q3: 1.0 / np.linalg.inv(an.mass_matrix(np.array([5.0, q3, q3]))[0])[2, 2]
            for q3 in (0.5, 1.0)}
    tv_sine = chattering(sine.results["smc"])[0]
    add(f"STSMC tracks both with errors of a few mrad. SMC's torque on the sine has a large "
        f"TV(u) ({f(tv_sine[1], 0)} / {f(tv_sine[2], 0)} N·m/s on joints 2 / 3): it "
        f"chatters while θ3 is near 0.5 rad, a sampling effect that disappears at "
        f"h = 0.001 s (TV {f(sine_fine.chattering[1], 1)} / {f(sine_fine.chattering[2], 1)} "
        f"N·m/s). Its joint-3 gain near s = 0 is k3 + η3/0.9 = {f(loop_g, 1)} N·m·s/rad "
        f"against an effective joint-3 inertia 1/(M⁻¹)33 of {f(meff[1.0], 3)} kg·m² at "
        f"θ3 = 1 and {f(meff[0.5], 3)} at θ3 = 0.5, so the sampled loop factor "
        f"g·h/m = {f(loop_g * 0.01 / meff[1.0], 2)} → {f(loop_g * 0.01 / meff[0.5], 2)} "
        f"crosses 2, the stability limit of a sampled first-order loop (indicative: coupling "
        f"and c∘e are ignored).\n")
    return md
