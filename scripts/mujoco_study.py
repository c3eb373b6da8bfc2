#!/usr/bin/env python
"""Regenerate docs/mujoco.md: every controller on the MuJoCo plant, as the plant gains what
the rigid-body model leaves out.

    python scripts/mujoco_study.py                 # the study (a few minutes)
    python scripts/mujoco_study.py --quick         # tiny swarms, 2 s runs (a smoke test)

For the thesis arm and UR5, each registered controller runs the ``step`` scenario (10 s,
h = 0.01 s) with its default gains (the thesis's preset on the thesis arm where the law has
one, else the law's defaults from the arm's mass matrix) and, for PID, SMC and STSMC,
with gains tuned briefly by PSO on the Pinocchio plant (small swarms: see the document).
Each runs on the Pinocchio plant and on the MuJoCo plant (``engine = "mujoco"``) ideal, with
rotor armature 0.05, 0.2 and 0.5 kg·m², with joint damping and with dry friction
(``frictionloss``). Then the speed of the MuJoCo plant against the native loop, per run and
for a sweep of 100 samples, with the machine's load average. Timings change from run to
run; every other figure is computed by this run and is reproducible.
"""

from __future__ import annotations

import argparse
import functools
import math
import os
import statistics
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from arm3dof import load_robot, load_scenario
from arm3dof.cli import main as cli_main
from arm3dof.controllers import CONTROLLERS, get_controller
from arm3dof.controllers.gains import resolve_gains
from arm3dof.controllers.options import options_for
from arm3dof.model.dynamics import Dynamics
from arm3dof.outputs import atomic_write_text
from arm3dof.scenarios import resolve_scenario
from arm3dof.simulate import simulate
from arm3dof.studies.experiment import run_experiment

ROOT = Path(__file__).resolve().parent.parent
ROBOTS = ("arm3dof", "ur5")
TUNED = ("pid", "smc", "stsmc")
#: (label, [plant] overrides): the plants every controller meets.
PLANTS: tuple[tuple[str, dict | None], ...] = (
    ("Pinocchio", None),
    ("MuJoCo", {"engine": "mujoco"}),
    ("MuJoCo, Coulomb per stage", {"engine": "mujoco", "coulomb": "stage"}),
    ("armature 0.05", {"engine": "mujoco", "armature": 0.05}),
    ("armature 0.2", {"engine": "mujoco", "armature": 0.2}),
    ("armature 0.5", {"engine": "mujoco", "armature": 0.5}),
    ("damping 1", {"engine": "mujoco", "damping": 1.0}),
    ("dry friction 0.5", {"engine": "mujoco", "frictionloss": 0.5}),
)
#: A steady torque oscillation above this [N·m] (√2 RMS after settling) counts as chatter.
CHATTER = 0.1
GIVEN = {"law": "thesis", "switching": "tanh", "eps": None, "torque_limit": None,
         "anti_windup": True}


def verdict(m) -> str:
    """settles (and chatters) / does not settle / diverges, from a run's metrics."""
    if m.diverged:
        return "diverges"
    if not all(math.isfinite(s.settling_time) for s in m.step):
        return "does not settle"  # the window would hold the transient: no chatter figure
    osc = m.oscillation
    amp = max((a for a in (osc.amplitude_u if osc else ()) if math.isfinite(a)), default=0.0)
    return "settles" + (f", chatters ({amp:.2g} N·m)" if amp > CHATTER else "")


def tune_gains(robot: str, law: str, swarm: int, iters: int, tmp: Path) -> Path:
    """PSO on the Pinocchio plant (``arm3dof tune``); the gains file it writes."""
    out = tmp / f"tune-{robot}-{law}"
    code = cli_main(["tune", law, "--robot", robot, "--swarm", str(swarm), "--iters",
                     str(iters), "--out", str(out)])
    if code != 0:
        raise SystemExit(f"tuning {law} on {robot} failed ({code})")
    return out / "gains.toml"


def table(head: list[str], rows: list[list[str]]) -> list[str]:
    out = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    out += ["| " + " | ".join(r) + " |" for r in rows]
    return out


def median_time(fn: Callable[[], object], repeat: int) -> float:
    fn()  # untimed: builds the native loop and the caches
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def speed(quick: bool, tmp: Path) -> list[str]:
    """Per-run and 100-sample sweep timings, native loop against MuJoCo."""
    repeat = 3 if quick else 5
    lines = []
    load0 = os.getloadavg()
    rows = []
    for robot_name, law in (("arm3dof", "stsmc"), ("ur5", "pid")):
        robot = load_robot(robot_name)
        setup = resolve_scenario(robot, load_scenario("step"))
        sc = setup.scenario
        dyn = Dynamics(robot)
        cls = get_controller(law)
        base = resolve_gains(cls, robot, setup.q0, None, h=sc.h)
        for batch in (1, 100):
            scale = np.random.default_rng(0).uniform(0.7, 1.3, (batch, 1))
            gains = {g: np.asarray(v, dtype=float).reshape(1, -1) * scale
                     for g, v in base.items()}
            ctrl = cls(dyn, gains, **options_for(cls, robot, GIVEN))
            run = functools.partial(
                simulate, dyn, ctrl, sc.reference, setup.q0, duration=sc.duration, h=sc.h,
                substeps=sc.substeps, friction=setup.friction, disturbance=sc.disturbance,
                wrap=robot.wrap_mask(), on_divergence="mark")
            native = median_time(functools.partial(run, backend="native"), repeat)
            numpy_ = median_time(functools.partial(run, backend="numpy"),
                                 1 if batch > 1 else repeat)
            mj = median_time(functools.partial(run, engine="mujoco"), repeat)
            rows.append([f"{robot_name}, {law.upper()}", str(batch), f"{native * 1e3:.1f}",
                         f"{numpy_ * 1e3:.0f}", f"{mj * 1e3:.0f}", f"{mj / native:.0f}×"])
    lines += table(["arm, law", "runs", "native [ms]", "NumPy [ms]", "MuJoCo [ms]",
                    "MuJoCo / native"], rows)
    lines.append("")
    samples = 20 if quick else 100
    sweep_rows = []
    for label, extra in (("native loop, 1 process", []),
                         ("MuJoCo, 1 process", ["--plant", "mujoco"]),
                         ("MuJoCo, 2 worker processes",
                          ["--plant", "mujoco", "--workers", "2", "--chunk",
                           str(samples // 2)])):
        times = []
        for i in range(2 if quick else 3):
            out = tmp / f"sweep-{len(sweep_rows)}-{i}"
            start = time.perf_counter()
            code = cli_main(["sweep", "step", "--samples", str(samples), "--controllers",
                             "stsmc", "--out", str(out), *extra])
            times.append(time.perf_counter() - start)
            if code != 0:
                raise SystemExit(f"sweep {label} failed ({code})")
        sweep_rows.append([label, f"{statistics.median(times):.1f}",
                           ", ".join(f"{t:.1f}" for t in times)])
    load1 = os.getloadavg()
    lines += table([f"`arm3dof sweep step --samples {samples} --controllers stsmc`",
                    "median [s]", "runs [s]"], sweep_rows)
    lines.append("")
    lines.append(f"Measured on {os.cpu_count()} cores shared with other jobs: load average "
                 f"{load0[0]:.1f} / {load0[1]:.1f} / {load0[2]:.1f} (1, 5, 15 min) before "
                 f"the timings and {load1[0]:.1f} / {load1[1]:.1f} / {load1[2]:.1f} after. "
                 f"Per run: the median of {repeat} calls after an untimed one (the NumPy "
                 "path of 100 runs: one call); the sweep: the whole command in process "
                 "(plots included), median of the runs listed.")
    return lines


def study(quick: bool, swarm: int, iters: int, tmp: Path) -> tuple[list[str], dict]:
    duration = 2.0 if quick else 10.0
    sc = load_scenario("step").with_options(duration=duration)
    lines: list[str] = []
    gaps: dict = {}
    for robot_name in ROBOTS:
        robot = load_robot(robot_name)
        sources: list[tuple[str, str, object]] = [(law, "default", None)
                                                  for law in CONTROLLERS]
        for law in TUNED:
            sources.append((law, "tuned", tune_gains(robot_name, law, swarm, iters, tmp)))
        rows = []
        js = []
        verdicts: list[tuple[str, list[str]]] = []
        for law, origin, gains in sources:
            cells = [f"{law.upper()} ({origin})"]
            jrow = []
            for _label, plant in PLANTS:
                exp = run_experiment(robot, sc, [law], gains=gains, plant=plant,
                                     on_divergence="mark")
                m = exp.metrics[law]
                tv = float(np.nansum(m.chattering))
                cells.append(f"{verdict(m)}; J {m.cost:.3g}, TV {tv:.0f}")
                jrow.append(m.cost)
            rows.append(cells)
            js.append((law, origin, jrow))
            verdicts.append((f"{law.upper()} ({origin})", [c.split(";")[0] for c in cells[1:]]))
        gaps[robot_name] = js
        lines.append(f"### {robot.name}")
        lines.append("")
        lines += table(["law (gains)", *(p[0] for p in PLANTS)], rows)
        lines.append("")
        lines += summary(verdicts)
        lines.append("")
    return lines, gaps


def summary(verdicts: list[tuple[str, list[str]]]) -> list[str]:
    """Which laws settle on every plant, which do not settle, chatter or diverge where."""
    labels = [p[0] for p in PLANTS]

    def where(pred) -> list[str]:
        out = []
        for name, vs in verdicts:
            hit = [lab for lab, v in zip(labels, vs, strict=True) if pred(v)]
            if hit:
                out.append(f"{name} ({', '.join(hit)})")
        return out

    always = [name for name, vs in verdicts if all(v == "settles" for v in vs)]
    unsettled = where(lambda v: v == "does not settle")
    chatter = where(lambda v: "chatters" in v)
    diverged = where(lambda v: v == "diverges")
    return [f"- Settle without chatter on every plant: {', '.join(always) or 'none'}.",
            f"- Do not settle: {'; '.join(unsettled) or 'none'}.",
            f"- Chatter once settled: {'; '.join(chatter) or 'none'}.",
            f"- Diverge: {'; '.join(diverged) or 'none'}."]


def gap_lines(gaps: dict) -> list[str]:
    rows = []
    for robot_name, js in gaps.items():
        for law, origin, j in js:
            if law not in TUNED:
                continue
            pin_j, mj_j, stage, arm = j[0], j[1], j[2], j[5]
            rows.append([robot_name, law.upper(), origin, f"{pin_j:.4g}", f"{mj_j:.4g}",
                         f"{(mj_j - pin_j) / pin_j * 100:+.3f} %",
                         f"{(stage - pin_j) / pin_j * 100:+.2g} %",
                         f"{arm:.4g}", f"{(arm - pin_j) / pin_j * 100:+.1f} %"])
    return table(["arm", "law", "gains", "J Pinocchio", "J MuJoCo", "gap",
                  "gap, Coulomb per stage", "J armature 0.5", "gap"], rows)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="tiny swarms and 2 s runs")
    ap.add_argument("--out", type=Path, default=ROOT / "docs" / "mujoco.md")
    args = ap.parse_args(argv)
    swarm, iters = (4, 2) if args.quick else (10, 8)
    start = time.perf_counter()
    load = os.getloadavg()
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        runs, gaps = study(args.quick, swarm, iters, tmp)
        fast = speed(args.quick, tmp)
    took = time.perf_counter() - start
    text = HEAD.replace("{swarm}", str(swarm)).replace("{iters}", str(iters)).splitlines()
    text += ["", "## Which laws keep settling", "",
             *STUDY_TEXT.replace("{chatter}", f"{CHATTER:g}").splitlines(), "", *runs,
             "## The sim-to-sim gap", "", *GAP_TEXT.splitlines(), "", *gap_lines(gaps), "",
             "## Speed", "", *SPEED_TEXT.splitlines(), "", *fast, "",
             f"The whole study took {took:.0f} s (load average {load[0]:.1f} when it "
             f"started{', --quick' if args.quick else ''}).", ""]
    atomic_write_text(args.out, "\n".join(text))
    print(f"wrote {args.out} in {took:.0f} s", file=sys.stderr)
    return 0


HEAD = """# The plant on MuJoCo

Generated by `python scripts/mujoco_study.py`; the figures come from that run.

Every controller here is designed and checked on the same rigid-body model. A second
engine, MuJoCo, integrates the same robot (built from the Pinocchio model through
`mujoco.MjSpec`: bodies, joints, axes, inertials, limits; no meshes) with what the ideal
plant leaves out. The controllers keep their model; only the plant changes.

```sh
pip install "arm3dof[mujoco]"
arm3dof run step --plant mujoco                       # the ideal MuJoCo plant
arm3dof run step --plant mujoco --armature 0.2 --damping 0.5 --motor-lag 0.005
arm3dof compare step --robot ur5 --plant mujoco --frictionloss 0.3 --joint-limits
arm3dof tune stsmc --plant mujoco --armature 0.1     # PSO on the MuJoCo plant
arm3dof sweep step --plant mujoco --workers 2        # uses the cores through processes
arm3dof certify stsmc --plant mujoco
```

or in a scenario's `[plant]` table (refused with the Pinocchio engine, in one line):

```toml
[plant]
engine = "mujoco"
armature = 0.05          # reflected rotor inertia [kg·m²], one number or one per joint
damping = 0.1            # joint viscous damping [N·m·s/rad]
frictionloss = 0.2       # MuJoCo's dry friction [N·m] (a constraint, not sgn(θ̇))
limits = true            # the URDF's joint limits as constraints
motor_lag = 0.005        # first-order motor lag [s]: τa dτ/dt = u − τ
coulomb = "stage"        # the scenario's Coulomb friction at every RK4 stage
```

From Python: `run_experiment(robot, "step", ["stsmc"], plant={"engine": "mujoco",
"armature": 0.1})`, or `simulate(..., engine="mujoco", mujoco=MujocoOptions(...))`. The
manifest's `plant` records the engine and its options; `SimResult.backend` is `"mujoco"`.
In a sweep the draws replace the `[plant]` table's payload, masses and friction; its engine
and MuJoCo keys stay.

**When each force is evaluated.** MuJoCo's classic RK4 (`opt.integrator = RK4`) takes
`substeps` steps per control period. The controller's torque and the scenario's
disturbance `τd(t_k)` are evaluated once per control period and held over all its substeps
and RK4 stages (as on the Pinocchio plant). Viscous friction (and `damping`) is MuJoCo's
`dof_damping`, evaluated at every RK4 stage. The scenario's Coulomb friction `Fs sgn(θ̇)`
is, by default, evaluated at the start of every substep and held over its four stages
(`qfrc_applied` is constant within one `mj_step`), where the Pinocchio plant evaluates it at
every stage: that is the only difference between the two plants (5e-4 rad over the thesis's
step with STSMC); `coulomb = "stage"` evaluates it at every stage through MuJoCo's
passive-force callback and closes the gap to 1e-10 rad. Without friction the two plants
agree to 1e-11 rad over the 10 s step (tests/test_mujoco_loop.py). `frictionloss` and the
joint limits are MuJoCo's soft constraints, solved at every stage; the motor lag is MuJoCo's
actuator activation (`dyntype = filter`), integrated by RK4 with the state.

What the MuJoCo plant cannot take: the native loop or `--backend numpy` (it has its own
loop), software in the loop (`--sil`), an actuator rate limit. `tune` on MuJoCo computes J
from the recorded runs (there is no cost-only path). `certify` runs MuJoCo's trajectories
but evaluates the perturbation `φ` and the input gain `b` from the rigid-body model along
them.

Gains: *default* is the thesis's preset on the thesis arm where the law has one, else the
law's defaults from the arm's mass matrix; *tuned* is a brief PSO on the Pinocchio plant
(`arm3dof tune LAW --swarm {swarm} --iters {iters}`: small swarms, to keep the study
affordable; a real tuning uses 50 particles), then run unchanged on every plant."""

STUDY_TEXT = """Each cell: whether the step settles (every joint within 2 % of its step
and staying there), and if it does, whether it chatters (a steady torque oscillation,
√2 RMS after settling, above {chatter} N·m on some joint, from
`arm3dof.analysis.oscillation`), or diverges; then the cost J (4.25) and the torque's total
variation TV(u) = Σ|Δu| / T summed over the joints [N·m/s]. Armature adds reflected rotor
inertia to the diagonal of the plant's M(q); the laws keep the nominal model, so a law
that cancels the dynamics with it (CTC, the sliding-mode laws' equivalent control) sees a
heavier arm than it models. Where the MuJoCo column differs from the Pinocchio column and
the "Coulomb per stage" column does not, the difference is the Coulomb friction's hold over
a substep (see above), not the engine. Dry friction (`frictionloss`) holds a joint still
below its torque: a law without integral action, or whose integral is slow, stops short of
the 2 % band (does not settle) rather than chattering around it."""

GAP_TEXT = """J of the same gains on the Pinocchio plant and on the ideal MuJoCo plant
(the sim-to-sim gap: on the thesis arm it is the Coulomb friction's evaluation, see above,
and it closes when MuJoCo evaluates it at every RK4 stage, `coulomb = "stage"`; UR5's
any-arm step has no friction), and on MuJoCo with 0.5 kg·m² of armature."""

SPEED_TEXT = """The thesis's step (10 s, 1000 periods, RK4 × 1), one run and a batch of 100
runs (gains × U[0.7, 1.3]), `simulate` on the native loop (generated C), on the NumPy path
and on MuJoCo (one thread: MuJoCo releases the GIL, but the law runs in NumPy between its
steps; a sweep uses the cores through worker processes instead). Each worker process
starts Python, Pinocchio and MuJoCo before its first chunk (seconds on a loaded machine):
where the 2-worker row below is slower than one process, that start-up outweighs 100
samples' work; workers pay off on sweeps that take longer than their start-up."""


if __name__ == "__main__":
    raise SystemExit(main())
