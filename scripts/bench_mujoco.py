"""Benchmark: the MuJoCo plant against the Pinocchio plant (native loop and NumPy path).

For the ``step`` scenario on each robot (10 s at h = 0.01 s, RK4, the scenario's friction)
and a batch of 1 and of ``--batch`` runs (gains scaled by factors in [0.7, 1.3], as a sweep),
prints the median wall time of ``--repeat`` calls of ``simulate(backend="native")``,
``simulate(backend="numpy")`` and ``simulate_mujoco`` with 1 and 2 threads and with
Coulomb friction at every RK4 stage (``coulomb="stage"``, 1 thread; the same as 1 thread
on an arm without friction), and the batch halved across two warm worker processes (as a
sweep's chunks run), after one untimed call each (which builds the native loop if
needed), and the ratios to the native loop.

    python scripts/bench_mujoco.py                       # arm3dof with STSMC, UR5 with PID
    python scripts/bench_mujoco.py --robot ur5:pid --batch 100 --repeat 5
"""

from __future__ import annotations

import argparse
import functools
import statistics
import time
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor

import numpy as np

from arm3dof import load_robot, load_scenario
from arm3dof.controllers import get_controller
from arm3dof.controllers.gains import resolve_gains
from arm3dof.controllers.options import options_for
from arm3dof.model.dynamics import Dynamics
from arm3dof.scenarios import resolve_scenario
from arm3dof.simulate import simulate
from arm3dof.simulate.mujoco import simulate_mujoco

GIVEN = {"law": "thesis", "switching": "tanh", "eps": None, "torque_limit": None,
         "anti_windup": True}


@functools.lru_cache(maxsize=4)
def _setup(robot_name: str, law: str):
    """``(robot, resolved step scenario, Dynamics, law class, gains table)``, once a process."""
    robot = load_robot(robot_name)
    res = resolve_scenario(robot, load_scenario("step"))
    cls = get_controller(law)
    table = resolve_gains(cls, robot, res.q0, None, h=res.scenario.h)
    return robot, res, Dynamics(robot), cls, table


def _mujoco_rows(robot_name: str, law: str, scale: np.ndarray) -> int:
    """One worker process's share of the batch on the MuJoCo plant (the runs it did)."""
    robot, res, dyn, cls, table = _setup(robot_name, law)
    sc = res.scenario
    gains = {g: np.asarray(a, dtype=float) * scale for g, a in table.items()}
    ctrl = cls(dyn, gains, **options_for(cls, robot, GIVEN))
    simulate_mujoco(dyn, ctrl, sc.reference, res.q0, duration=sc.duration, h=sc.h,
                    substeps=sc.substeps, friction=res.friction, disturbance=sc.disturbance,
                    wrap=robot.wrap_mask(), on_divergence="mark", threads=1)
    return int(scale.shape[0])


def median_time(fn: Callable[[], object], repeat: int) -> float:
    fn()  # untimed: builds the native loop, warms the caches
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def bench(robot_name: str, law: str, batch: int, repeat: int,
          pool: ProcessPoolExecutor) -> None:
    robot = load_robot(robot_name)
    res = resolve_scenario(robot, load_scenario("step"))
    sc = res.scenario
    dyn = Dynamics(robot)
    cls = get_controller(law)
    table = resolve_gains(cls, robot, res.q0, None, h=sc.h)
    scale = np.random.default_rng(0).uniform(0.7, 1.3, (batch, 1))

    def controller():
        gains = {g: np.asarray(a, dtype=float) * (scale if batch > 1 else 1.0)
                 for g, a in table.items()}
        return cls(dyn, gains, **options_for(cls, robot, GIVEN))

    kw = {"duration": sc.duration, "h": sc.h, "substeps": sc.substeps,
          "friction": res.friction, "disturbance": sc.disturbance,
          "wrap": robot.wrap_mask(), "on_divergence": "mark"}
    runs = {
        "native": lambda: simulate(dyn, controller(), sc.reference, res.q0, backend="native",
                                   threads=1, **kw),
        "numpy": lambda: simulate(dyn, controller(), sc.reference, res.q0, backend="numpy",
                                  **kw),
        "mujoco 1 thread": lambda: simulate_mujoco(dyn, controller(), sc.reference, res.q0,
                                                   threads=1, **kw),
        "mujoco 2 threads": lambda: simulate_mujoco(dyn, controller(), sc.reference, res.q0,
                                                    threads=2, **kw),
        "mujoco stage": lambda: simulate_mujoco(dyn, controller(), sc.reference, res.q0,
                                                threads=1, coulomb="stage", **kw),
    }
    if batch == 1:
        runs.pop("mujoco 2 threads")
    else:  # the batch halved across two warm worker processes, as a sweep's chunks
        halves = np.array_split(scale, 2)
        runs["mujoco 2 processes"] = lambda: sum(pool.map(
            _mujoco_rows, [robot_name] * 2, [law] * 2, halves))
    times = {name: median_time(fn, repeat) for name, fn in runs.items()}
    steps = round(sc.duration / sc.h)
    print(f"{robot_name} ({robot.nv} joints), {law}, batch {batch}, {steps} control steps "
          f"x RK4 {sc.substeps}:")
    for name, t in times.items():
        per_step = t / steps / batch * 1e6
        print(f"  {name:18s} {t * 1e3:9.1f} ms   {per_step:7.2f} µs per run-step   "
              f"{t / times['native']:7.1f} x native")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--robot", action="append", default=None,
                    help="ROBOT:LAW, repeatable (default: arm3dof:stsmc and ur5:pid)")
    ap.add_argument("--batch", type=int, default=100)
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    with ProcessPoolExecutor(2) as pool:
        for spec in args.robot or ["arm3dof:stsmc", "ur5:pid"]:
            robot, _, law = spec.partition(":")
            for batch in (1, args.batch):
                bench(robot, law or "pid", batch, args.repeat, pool)


if __name__ == "__main__":
    main()
