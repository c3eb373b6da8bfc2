"""What every section of scripts/reproduce.py shares: formatting, the two local plant
variants, the runs (always on simulate's NumPy RK4 loop), and the step scenario's runs in
the four evaluation schemes, which most sections compare against."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure

from arm3dof import load_gains, load_robot, load_scenario, simulate
from arm3dof.analysis.metrics import run_metrics
from arm3dof.controllers import CONTROLLERS, OpenLoop, get_controller
from arm3dof.model.dynamics import Dynamics
from arm3dof.model.perturbations import Friction
from arm3dof.presets import get_preset
from arm3dof.scenarios import Scenario
from arm3dof.simulate import SimResult
from arm3dof.thesis import analytic as an
from arm3dof.viz.plots import save_figure

_STEP_KEYS = ("rise_time", "settling_time", "overshoot", "undershoot")
#: The thesis's step figures (Tables 5.3–5.15): controller -> per joint (rise, settling,
#: overshoot, undershoot).
THESIS_STEP = {n: tuple(zip(*(r["metrics"][k] for k in _STEP_KEYS), strict=True))
               for n in CONTROLLERS if (r := get_preset("thesis").reported(n, "step"))}

ROOT = Path(__file__).resolve().parents[1]
DOC = ROOT / "docs" / "reproduction.md"
FIGDIR = ROOT / "docs" / "figures"

CTRLS = ("pid", "smc", "stsmc")
LABEL = {"pid": "PID", "smc": "SMC", "stsmc": "STSMC"}
FIGS = ("rise [s]", "settling [s]", "overshoot [%]", "undershoot [%]")


# ----------------------------------------------------------------------------- formatting
def f(x: float, d: int = 4) -> str:
    return "—" if x is None or not np.isfinite(x) else f"{x:.{d}f}"


def fd(x: float, d: int = 4) -> str:
    """A signed difference."""
    return "—" if not np.isfinite(x) else f"{x:+.{d}f}"


def table(head: Sequence[str], rows: Sequence[Sequence[str]], left: int = 1) -> str:
    """A Markdown table; the first ``left`` columns left-aligned, the rest right-aligned."""
    def esc(c: str) -> str:
        return c.replace("|", "\\|")

    out = ["| " + " | ".join(map(esc, head)) + " |",
           "|" + "|".join(":---" if i < left else "---:" for i in range(len(head))) + "|"]
    out += ["| " + " | ".join(map(esc, r)) + " |" for r in rows]
    return "\n".join(out)


def step4(st) -> tuple[float, float, float, float]:
    return (st.rise_time, st.settling_time, st.overshoot, st.undershoot)


def cell(st) -> str:
    """One joint's step figures in one cell: rise / settling / overshoot / undershoot."""
    r, s, o, u = step4(st)
    return f"{f(r, 3)} / {f(s, 3)} / {f(o, 2)} / {f(u, 2)}"


CELL_LEGEND = "Cells: rise [s] / settling [s] / overshoot [%] / undershoot [%]."


# ----------------------------------------------------------------------------- plants
class AppendixPlant:
    """The closed-form point-mass plant with the appendix code's evaluation options.

    freeze_model: M, C(q, v) and G evaluated at the sample instant and held over the RK4
        step (C is then multiplied by the stage velocity, as ``B*x(4:6)`` in ``fun``).
    freeze_friction: the friction torque evaluated at the sample instant and held.
    printed_g: the thesis's printed G (3.57) instead of the gradient of the potential.
    Pass ``friction=None`` to :func:`simulate`; this plant applies ``friction`` itself.
    """

    def __init__(self, friction: Friction | None, *, freeze_model: bool = False,
                 freeze_friction: bool = False, printed_g: bool = False,
                 substeps: int = 1) -> None:
        self.nq = self.nv = 3
        self.friction = friction
        self.freeze_model, self.freeze_friction = freeze_model, freeze_friction
        self.gravity = an.thesis_gravity_as_printed if printed_g else an.gravity
        self.per_step = 4 * substeps  # RK4 stages per control step
        self.calls = 0

    def _fric(self, v: np.ndarray) -> np.ndarray | float:
        return 0.0 if self.friction is None else self.friction.torque(v)

    def aba_kernel(self, batch: int) -> Callable[..., None]:
        def kernel(q_t, v_t, tau_t, out_t) -> None:
            q, v, tau = q_t.T, v_t.T, tau_t.T
            if self.calls % self.per_step == 0:  # first stage: the sampled state
                self.f0 = self._fric(v.copy())
                self.m0, self.c0, self.g0 = (an.mass_matrix(q), an.coriolis_matrix(q, v),
                                             self.gravity(q))
            self.calls += 1
            fr = self.f0 if self.freeze_friction else self._fric(v)
            if self.freeze_model:
                m, c, g = self.m0, self.c0, self.g0
            else:
                m, c, g = an.mass_matrix(q), an.coriolis_matrix(q, v), self.gravity(q)
            rhs = tau - fr - np.einsum("bij,bj->bi", c, v) - g
            out_t.T[:] = np.linalg.solve(m, rhs[..., None])[..., 0]
        return kernel


class PrintedGModel:
    """The controller's model with G replaced by the thesis's printed (3.57)."""

    def __init__(self, inner: Dynamics) -> None:
        self.inner, self.nq, self.nv = inner, inner.nq, inner.nv

    def rnea(self, q, v, a, out=None):
        return (self.inner.rnea(q, v, a) - an.gravity(q) + an.thesis_gravity_as_printed(q))

    def coriolis_times(self, q, v, w):
        return self.inner.coriolis_times(q, v, w)


# ----------------------------------------------------------------------------- running

ROBOT = load_robot("arm3dof")
DYN = Dynamics(ROBOT)
JOINTS = tuple(ROBOT.joint_names)

# Evaluation schemes of the plant (see the document's section 3).
SCHEMES = {
    "A": "package default: M, C, G and F(θ̇) at every RK4 stage, Fs = 0.04",
    "B": "as A, friction evaluated once per control step and held",
    "C": "appendix code: M, C, G and F evaluated once per control step, Fs = 0.04",
    "D": "as C with Fs = 0 (viscous friction only)",
}


def run(name: str, sc: Scenario, scheme: str = "A", *, printed_g: str = "",
        **opts) -> SimResult:
    """One run of controller ``name`` (or ``openloop``) on scenario ``sc``.

    printed_g: "" (true G everywhere), "both" (plant and controller use the printed G)
        or "controller" (only the controller does: a model mismatch).
    """
    fr = sc.friction
    if scheme == "A" and printed_g != "both":
        plant, friction = DYN, fr
    else:
        if scheme == "D":
            fr = Friction(viscous=fr.viscous, coulomb=0.0)
        plant = AppendixPlant(fr, freeze_model=scheme in "CD", freeze_friction=scheme in "BCD",
                              printed_g=printed_g == "both", substeps=sc.substeps)
        friction = None
    model = PrintedGModel(DYN) if printed_g else DYN
    if name == "openloop":
        ctrl = OpenLoop(DYN)
    else:
        if name == "pid":
            opts = {k: v for k, v in opts.items() if k == "torque_limit"}
        ctrl = get_controller(name)(model, load_gains("thesis", name), **opts)
    return simulate(plant, ctrl, sc.reference, np.array(sc.q0), np.array(sc.v0),
                    duration=sc.duration, h=sc.h, substeps=sc.substeps, friction=friction,
                    disturbance=sc.disturbance, scenario=sc.name, joint_names=JOINTS,
                    backend="numpy")  # the local plant classes need the NumPy RK4


def metrics(name: str, res: SimResult):
    return run_metrics(res, w=get_controller(name).cost_weight)


@dataclass(frozen=True)
class Runs:
    results: dict[str, SimResult]
    metrics: dict[str, Any]


def experiment(sc: Scenario, scheme: str = "A") -> Runs:
    """What ``arm3dof.run_experiment`` computes (same controllers, gains and metrics), but
    always on simulate's NumPy loop, so that the document does not depend on whether the
    optional native backend happens to be built (it agrees to ~1e-15 rad except where the
    dynamics amplify rounding: the chaotic open loop, SMC's chattering on the sine)."""
    res = {n: run(n, sc, scheme) for n in CTRLS}
    return Runs(res, {n: metrics(n, r) for n, r in res.items()})


def cost_appendix(res: SimResult, w: float = 0.1) -> float:
    """J as the appendix code computes it: its buffer row k holds x_k but u_{k-1}, e_{k-1}
    (row 0: u = 0, e = e_0), trapezoid with uniform h, w = 0.1 for every controller."""
    e, u, h = res.e[0], res.u[0], float(res.t[1] - res.t[0])
    eb = np.vstack([e[:1], e[:-1]])
    ub = np.vstack([np.zeros((1, u.shape[1])), u[:-1]])
    ae = np.abs(eb).sum(1) + w * np.abs(ub - ub[-1]).sum(1)
    return float(0.5 * h * (ae[0] + 2 * ae[1:-1].sum() + ae[-1]))


def max_abs_diff(m, name: str) -> tuple[float, ...]:
    """Largest |ours − thesis| over the joints, per figure (rise, settling, os, us)."""
    out = []
    for i in range(4):
        out.append(max(abs(step4(m.step[j])[i] - THESIS_STEP[name][j][i]) for j in range(3)))
    return tuple(out)


# ----------------------------------------------------------------------------- the step
@dataclass(frozen=True)
class StepRuns:
    """The step scenario run by every controller in every evaluation scheme (SCHEMES)."""

    step: Scenario
    results: dict[str, SimResult]  # scheme A, per controller
    metrics: dict[str, Any]
    var_res: dict[tuple[str, str], SimResult]  # (scheme, controller)
    var_m: dict[tuple[str, str], Any]


def step_runs() -> StepRuns:
    """The step scenario, every controller, in the four schemes of SCHEMES."""
    step = load_scenario("step")
    exp = experiment(step)
    R = exp.results
    M = exp.metrics

    # scheme variants of the step
    var_res = {(s, n): (R[n] if s == "A" else run(n, step, s)) for s in SCHEMES for n in CTRLS}
    var_m = {k: metrics(k[1], r) for k, r in var_res.items()}
    return StepRuns(step, R, M, var_res, var_m)


# ----------------------------------------------------------------------------- figures
def savefig(fig: Figure, name: str) -> str:
    save_figure(fig, FIGDIR / name, dpi=90)
    return f"figures/{name}"


def xlim(fig: Figure, lo: float, hi: float) -> Figure:
    for ax in fig.axes:
        ax.set_xlim(lo, hi)
        ax.relim()
        ax.autoscale_view(scalex=False)
    return fig

