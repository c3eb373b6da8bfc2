"""Benchmark: simulation speed and a tuning run's wall time on any arm (default: the Panda).

Prints, for the ``step`` scenario adapted to the robot (10 s at h = 0.01 s, RK4):

* closed-loop control steps per second for one run and for a batch of 50, on the NumPy path
  and on the native closed loop (``arm3dof.native.loop``; medians of ``--repeat`` runs, after
  one untimed call that builds the loop);
* the wall time of one STSMC tuning run with per-joint gains (``--swarm`` x ``--iters``).

    python scripts/bench_arm.py                 # Panda, 7 joints
    python scripts/bench_arm.py --robot ur5
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from arm3dof import load_robot, load_scenario
from arm3dof.controllers.gains import tuning_bounds
from arm3dof.exceptions import ConfigError
from arm3dof.native.loop import cores
from arm3dof.studies.pso import Objective, TuneConfig, tune


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--robot", default="panda")
    ap.add_argument("--threads", type=int, default=None,
                    help="threads (default: the cores this process may use)")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--swarm", type=int, default=50)
    ap.add_argument("--iters", type=int, default=40)
    args = ap.parse_args()

    robot = load_robot(args.robot)
    sc = load_scenario("step").for_robot(robot)
    q0 = np.array(sc.q0)
    lower, upper = tuning_bounds("stsmc", robot, q0)
    steps = round(sc.duration / sc.h)
    rng = np.random.default_rng(0)
    try:  # builds the native loop now if it is not cached (untimed)
        Objective(robot, sc, "stsmc", 0.05, threads=args.threads, backend="native")(
            lower + (upper - lower) * rng.random((2, lower.size)))
        backends = ["numpy", "native"]
    except ConfigError as exc:
        print(f"native closed loop not available: {exc}")
        backends = ["numpy"]
    threads = cores() if args.threads is None else args.threads
    print(f"{robot.name}: {robot.nv} joints, {steps} control steps of {sc.h} s, RK4 x "
          f"{sc.substeps}, threads {threads}")
    for backend in backends:
        for batch in (1, 50):
            x = lower + (upper - lower) * rng.random((batch, lower.size))
            obj = Objective(robot, sc, "stsmc", 0.05, threads=args.threads, backend=backend)
            times = []
            for _ in range(args.repeat):
                t0 = time.perf_counter()
                obj(x)
                times.append(time.perf_counter() - t0)
            t = statistics.median(times)
            print(f"  {backend:<6} batch {batch:>2}: {steps * batch / t:>10,.0f} run-steps/s "
                  f"({t * 1e3:.0f} ms per batch, median of {args.repeat})")
    cfg = TuneConfig("stsmc", sc.name, args.swarm, args.iters, 0, tuple(lower), tuple(upper),
                     0.05)
    obj = Objective(robot, sc, "stsmc", 0.05, threads=args.threads,
                    backend=backends[-1])
    t0 = time.perf_counter()
    result = tune(obj, cfg)
    wall = time.perf_counter() - t0
    print(f"  tuning STSMC ({backends[-1]}): swarm {args.swarm} x {args.iters} iterations = "
          f"{args.swarm * args.iters} simulations in {wall:.1f} s; best J = {result.cost:.4f}")


if __name__ == "__main__":
    main()
