"""The computations behind docs/controllers.md (scripts/controllers.py writes it).

Every law on the thesis arm: PSO tuning of each at each control period (one swarm size,
iteration count and seed for all), then the step, the disturbance and a payload sweep with
the thesis's gains (or a law's defaults where the thesis has none) and with the tuned gains,
plus the h-sensitivity of joint 1 and the defaults on every listed arm. Each job is a
self-contained function of its arguments, so the results do not depend on how the jobs are
spread over worker processes.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Iterable, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from typing import Any

import numpy as np

from arm3dof import available_robots, load_robot, load_scenario, run_experiment
from arm3dof.controllers import ISTSMC, get_controller
from arm3dof.model.dynamics import Dynamics
from arm3dof.studies.pso import tune
from arm3dof.studies.tuning import plan_tuning

CTRLS = ("pid", "smc", "stsmc", "ctc", "asta", "istsmc")
THESIS_LAWS = ("pid", "smc", "stsmc")
HS = (0.01, 0.005, 0.001)
H_SCAN = (0.05, 0.02, 0.01, 0.005, 0.002, 0.001)
PAYLOADS = (0.0, 1.0, 2.0, 3.0, 4.0, 5.0)
SCENARIOS = ("step", "disturbance")
GAINSETS = ("preset", "tuned")
SWARM, ITERS, SEED = 30, 25, 0
ROBOT = "arm3dof"
#: the control period the any-arm misses are run again at [s]
FINE_H = 0.002
#: the settling time [s] every law's defaults are asked for on every listed arm
TARGET = 5.0


def label(name: str) -> str:
    return get_controller(name).display_name()


@dataclass(frozen=True)
class Row:
    """One run's figures, aggregated over the joints (the worst joint, or the sum).

    rise, settle: the slowest joint's rise and settling times [s] (NaN: not settled);
    overshoot: the largest joint overshoot [%]; over_j1: joint 1's [%]; steady: the largest
    |e(T)| [rad]; iae: Σ ∫|e| dt [rad·s]; tv: Σ total variation of u per second [N·m/s];
    peak: the largest |u| [N·m]; cost: J (4.25) with the law's w; settle_j: per joint [s].
    """

    rise: float
    settle: float
    overshoot: float
    over_j1: float
    steady: float
    iae: float
    tv: float
    peak: float
    cost: float
    diverged: bool
    settle_j: tuple[float, ...]


NAN_ROW = Row(*(math.nan,) * 9, True, (math.nan,) * 3)


def row_of(exp: Any, name: str) -> Row:
    res, m = exp.results[name], exp.metrics[name]
    if res.diverged[0]:
        return NAN_ROW
    st = [s.settling_time for s in m.step]
    return Row(
        rise=max(s.rise_time for s in m.step),
        settle=math.nan if any(math.isnan(x) for x in st) else max(st),
        overshoot=max(s.overshoot for s in m.step),
        over_j1=m.step[0].overshoot,
        steady=float(np.abs(res.e[0, -1]).max()),
        iae=float(sum(m.iae)), tv=float(sum(m.chattering)), peak=float(max(m.peak_torque)),
        cost=float(m.cost), diverged=False, settle_j=tuple(st))


# ----------------------------------------------------------------------------- jobs
@dataclass(frozen=True)
class Tuned:
    name: str
    h: float
    gains: dict[str, list[float]]
    cost: float
    history: tuple[float, ...]
    bounds: tuple[tuple[float, ...], tuple[float, ...]]
    elapsed: float


def tune_job(args: tuple[str, float, int, int, int]) -> Tuned:
    """PSO on the thesis's step at period ``h`` (the thesis's bounds where it has them)."""
    name, h, swarm, iters, seed = args
    robot = load_robot(ROBOT)
    plan = plan_tuning(robot, load_scenario("step").with_options(h=h), name, swarm=swarm,
                       iters=iters, seed=seed, backend="numpy")
    t0 = time.perf_counter()
    result = tune(plan.objective(), plan.config)
    return Tuned(name, h, result.gains, float(result.cost), tuple(result.history),
                 (plan.config.lower, plan.config.upper), time.perf_counter() - t0)


def eval_job(args: tuple[str, float, str, dict | None, str, float]) -> Row:
    """One run: ``scenario`` at ``h`` with ``gains`` (None: preset/defaults), ``payload``."""
    name, h, _set, gains, scenario, payload = args
    robot = load_robot(ROBOT)
    sc = load_scenario(scenario).with_options(h=h)
    exp = run_experiment(robot, sc, [name], gains=None if gains is None else {name: gains},
                         plant={"payload": payload} if payload else None,
                         on_divergence="mark")
    return row_of(exp, name)


#: a listed arm's URDF loaded by path, as a user would (no SRDF: the start pose is the middle
#: of the joint limits; the Panda's fingers are not locked)
BY_PATH = "panda (URDF by path)"


def load_arm(arm: str) -> Any:
    if arm == BY_PATH:
        from arm3dof.robots.catalog import erd_robots_dir

        root = erd_robots_dir()
        return load_robot(urdf=root / "panda_description/urdf/panda.urdf",
                          package_dirs=[root])
    return load_robot(arm)


def arms() -> list[str]:
    return [*available_robots(), BY_PATH]


def any_arm_job(args: tuple[str, str, float]) -> tuple[bool, float, bool]:
    """A law's defaults on the any-arm step of ``arm`` at period ``h``: (settled, slowest
    settling [s], diverged)."""
    arm, name, h = args
    robot = load_arm(arm)
    exp = run_experiment(robot, load_scenario("step").for_robot(robot).with_options(h=h),
                         [name], on_divergence="mark")
    st = [s.settling_time for s in exp.metrics[name].step]
    ok = all(np.isfinite(st))
    return ok, (max(st) if ok else math.nan), bool(exp.results[name].diverged[0])


def run_jobs(fn: Callable[[Any], Any], jobs: Sequence[Any], workers: int) -> list[Any]:
    """``[fn(j) for j in jobs]``, in ``workers`` processes when more than one."""
    if workers <= 1:
        return [fn(j) for j in jobs]
    with ProcessPoolExecutor(max_workers=workers) as pool:
        return list(pool.map(fn, jobs, chunksize=1))


class _NoDrift(ISTSMC):
    """ISTSMC whose prediction leaves out the drift ``d`` (for the document's 'why')."""

    def prediction(self, ops, g, q, v, ed):  # type: ignore[override]
        _, b = super().prediction(ops, g, q, v, ed)
        return 0.0 * b, b


def h_facts() -> dict[str, float]:
    """Joint 1's inertia dip along the step, and ISTSMC without the drift, at h = 0.01 s."""
    robot = load_robot("arm3dof")
    sc = load_scenario("step")
    res = run_experiment(robot, sc.with_options(h=0.001), ["stsmc"]).results["stsmc"]
    minv = np.linalg.inv(Dynamics(robot).mass_matrix(res.q[0]))
    m1 = 1.0 / minv[:, 0, 0]
    nodrift = run_experiment(robot, sc, [_NoDrift]).metrics["istsmc"].step[0].overshoot
    return {"dip": float(m1[0] / m1.min()), "nodrift": float(nodrift)}


# ----------------------------------------------------------------------------- the study
@dataclass
class Study:
    """Everything the document reports."""

    tuned: dict[tuple[str, float], Tuned]
    runs: dict[tuple[str, float, str, str, float], Row]  # (law, h, gainset, scenario, kg)
    h_scan: dict[tuple[str, float], Row]  # thesis's STSMC gains, explicit and implicit
    any_arm: dict[tuple[str, str], tuple[bool, float, bool]]  # (arm, law), h = 0.01 s
    any_arm_fine: dict[tuple[str, str], tuple[bool, float, bool]]  # the slow ones at FINE_H
    swarm: int
    iters: int
    seed: int
    elapsed: float

    def row(self, name: str, h: float, gainset: str, scenario: str = "step",
            payload: float = 0.0) -> Row:
        return self.runs[(name, h, gainset, scenario, payload)]


def _eval_keys() -> Iterable[tuple[str, float, str, str, float]]:
    for h in HS:
        for gs in GAINSETS:
            for name in CTRLS:
                yield name, h, gs, "disturbance", 0.0
                for kg in PAYLOADS:
                    yield name, h, gs, "step", kg


def run_study(workers: int = 2, swarm: int = SWARM, iters: int = ITERS,
              seed: int = SEED, log: Callable[[str], None] = print) -> Study:
    t0 = time.perf_counter()
    # the longest jobs first, so the workers finish together
    jobs = [(n, h, swarm, iters, seed) for h in sorted(HS) for n in CTRLS[::-1]]
    log(f"tuning {len(jobs)} laws × periods (swarm {swarm}, {iters} iterations) ...")
    tuned = {(t.name, t.h): t for t in run_jobs(tune_job, jobs, workers)}
    keys = sorted(_eval_keys(), key=lambda k: (k[1], k[0], k[2], k[3], k[4]))
    log(f"{len(keys)} evaluation runs ...")
    ev = [(n, h, gs, tuned[(n, h)].gains if gs == "tuned" else None, sc, kg)
          for n, h, gs, sc, kg in keys]
    runs = dict(zip(keys, run_jobs(eval_job, ev, workers), strict=True))
    scan_keys = [(n, h) for h in sorted(H_SCAN) for n in ("stsmc", "istsmc")]
    scan = run_jobs(eval_job, [(n, h, "preset", None, "step", 0.0) for n, h in scan_keys],
                    workers)
    pairs = [(arm, n) for arm in arms() for n in CTRLS]
    log(f"defaults on {len(arms())} arms ...")
    any_arm = dict(zip(pairs, run_jobs(any_arm_job, [(a, n, 0.01) for a, n in pairs],
                                       workers), strict=True))
    misses = [k for k, v in any_arm.items() if not v[0] or v[1] > TARGET]
    fine = dict(zip(misses, run_jobs(any_arm_job, [(a, n, FINE_H) for a, n in misses],
                                     workers), strict=True))
    return Study(tuned, runs, dict(zip(scan_keys, scan, strict=True)), any_arm, fine, swarm,
                 iters, seed, time.perf_counter() - t0)
