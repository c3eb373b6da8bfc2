"""Benchmark: one full thesis tuning run against a straightforward per-particle loop.

The full run is STSMC, swarm 50, 40 iterations, the step scenario (10 s at h = 0.01 s, RK4,
friction): 2,000 closed-loop simulations, 8 million forward-dynamics evaluations. It is
timed ``--repeat`` times (median quoted). The baseline simulates the *same* 2,000 gain
vectors one particle at a time with per-step Pinocchio calls (``pin.aba`` per RK4 stage,
``pin.rnea`` for the feed-forward), written plainly below; the script checks that both give
the same costs and prints the ratio and the cost per forward-dynamics evaluation.

    python scripts/bench_tune.py            # full baseline (about a minute)
    python scripts/bench_tune.py --quick    # baseline on the first iteration only, scaled
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

import numpy as np
import pinocchio as pin

from arm3dof import load_robot, load_scenario
from arm3dof.tuning import Objective, TuneConfig, default_bounds, tune


class RecordingObjective(Objective):
    """The package's batched objective, remembering every swarm it was asked to cost."""

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self.swarms: list[np.ndarray] = []
        self.costs: list[np.ndarray] = []

    def __call__(self, x: np.ndarray) -> np.ndarray:
        cost = super().__call__(x)
        self.swarms.append(np.array(x))
        self.costs.append(cost)
        return cost


def baseline_cost(model, data, gains: np.ndarray, sc, w: float) -> float:
    """J of one STSMC particle, simulated the straightforward way (one state at a time)."""
    k1, k2, c = gains[0:3], gains[3:6], gains[6:9]
    eps, h = 0.6, sc.h
    fv = np.asarray(sc.friction.viscous)
    fs = np.asarray(sc.friction.coulomb)
    q = np.array(sc.q0, dtype=float)
    v = np.zeros(3)
    target = np.array(sc.reference.sample(np.array([0.0]))[0][0])
    steps = round(sc.duration / h)
    zero = np.zeros(3)
    wint, prev = np.zeros(3), np.zeros(3)
    es, us = [], []

    def f(qq, vv, u):
        return pin.aba(model, data, qq, vv, u - fv * vv - fs * np.sign(vv))

    for i in range(steps + 1):
        e = q - target
        s = c * e + v
        sw = np.tanh(s / eps)
        term = -k2 * sw
        wint = wint + 0.5 * h * (term + prev)
        prev = term
        u = pin.rnea(model, data, q, zero, zero) - k1 * np.sqrt(np.abs(s)) * sw + wint
        es.append(e)
        us.append(u)
        if i == steps:
            break
        a1 = f(q, v, u)
        a2 = f(q + 0.5 * h * v, v + 0.5 * h * a1, u)
        v2 = v + 0.5 * h * a1
        a3 = f(q + 0.5 * h * v2, v + 0.5 * h * a2, u)
        v3 = v + 0.5 * h * a2
        a4 = f(q + h * v3, v + h * a3, u)
        v4 = v + h * a3
        q = q + h / 6 * (v + 2 * v2 + 2 * v3 + v4)
        v = v + h / 6 * (a1 + 2 * a2 + 2 * a3 + a4)
        if not (np.all(np.isfinite(v)) and np.abs(v).max() <= 1e3):
            return float("inf")
    e_arr, u_arr = np.array(es), np.array(us)
    g = np.abs(e_arr).sum(1) + w * np.abs(u_arr - u_arr[-1]).sum(1)
    return float(h * (g.sum() - 0.5 * (g[0] + g[-1])))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--repeat", type=int, default=3, help="timed full runs (median quoted)")
    ap.add_argument("--quick", action="store_true",
                    help="baseline on the first iteration's swarm only, scaled to 40")
    args = ap.parse_args()

    robot, sc = load_robot("arm3dof"), load_scenario("step")
    lo, hi = default_bounds("stsmc", robot)
    cfg = TuneConfig("stsmc", "step", 50, 40, 0, tuple(lo), tuple(hi), 0.05)
    evals = cfg.swarm * cfg.iters * round(sc.duration / sc.h) * 4 * sc.substeps

    times, rec = [], None
    for _ in range(args.repeat):
        rec = RecordingObjective(robot, sc, "stsmc", cfg.w, threads=args.threads)
        t0 = time.perf_counter()
        result = tune(rec, cfg)
        times.append(time.perf_counter() - t0)
    assert rec is not None
    t_batch = statistics.median(times)

    swarms = rec.swarms[:1] if args.quick else rec.swarms
    model = robot.model
    data = model.createData()
    t0 = time.perf_counter()
    base = [np.array([baseline_cost(model, data, x, sc, cfg.w) for x in X]) for X in swarms]
    t_base = time.perf_counter() - t0
    scale = len(rec.swarms) / len(swarms)
    t_base_full = t_base * scale

    ours = np.concatenate(rec.costs[: len(swarms)])
    theirs = np.concatenate(base)
    finite = np.isfinite(ours) & np.isfinite(theirs)
    rel = np.abs(ours[finite] - theirs[finite]) / np.abs(theirs[finite])
    same_inf = np.array_equal(np.isinf(ours), np.isinf(theirs))

    print(f"machine: {os.cpu_count()} cores; Pinocchio {pin.__version__}; threads {args.threads}")
    print(f"work: {cfg.swarm * cfg.iters} simulations, {evals:,} forward-dynamics evaluations")
    print(f"batched tuner, full run: median {t_batch:.2f} s over {args.repeat} "
          f"(runs: {', '.join(f'{t:.2f}' for t in times)}); best J = {result.cost:.6f}")
    label = "first iteration, scaled x40" if args.quick else "full run"
    print(f"per-particle loop ({label}): {t_base_full:.2f} s")
    print(f"speed-up: {t_base_full / t_batch:.1f}x")
    print(f"per forward-dynamics evaluation: batched {t_batch / evals * 1e9:.0f} ns, "
          f"per-particle {t_base_full / evals * 1e9:.0f} ns")
    print(f"costs: {finite.sum()} finite compared, max relative difference {rel.max():.2e}; "
          f"diverged particles agree: {same_inf}")


if __name__ == "__main__":
    main()
