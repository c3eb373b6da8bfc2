"""Benchmark: the full thesis tuning run on the native closed loop, its threads, the CLI.

The full run is STSMC, swarm 50, 40 iterations, seed 0, the step scenario (10 s at
h = 0.01 s, RK4, friction): 2,000 closed-loop simulations, 8 million forward-dynamics
evaluations (4 RK4 stages x 1,000 periods x 2,000 runs). All in this one process:

* ``tune(...)`` on the native closed loop (``arm3dof.native.loop``: law + RK4 plant as
  generated C, one call per swarm) with the default threads (the cores this process may
  use) and with one thread, in turn, ``--repeat`` times: each run's times and ratio, and the
  medians; then on the NumPy path (Pinocchio's batched ABA per RK4 stage; ``--numpy-repeat``
  runs, or with ``--quick`` the first iteration only, scaled x40);
* the wall time per forward-dynamics evaluation of each (wall / 8e6: the law, the cost and
  the PSO bookkeeping are included, not only the dynamics);
* ``--load``: the same native runs again while ONE competing busy process (a pure-Python
  loop, pinned nowhere) runs; default threads / one thread under load (target <= 1.2x), and
  loaded / quiet for each;
* ``--commands``: whole CLI commands, each a fresh process (``--out`` in a temporary
  directory, ``--force``), one untimed warm-up each (the first call on a machine compiles
  the loops, about a second each), then ``--cmd-repeat`` timed runs, wall medians;
* the costs of the native run's 2,000 gain vectors against a plain per-particle loop
  (per-step ``pin.aba`` per RK4 stage, ``pin.rnea`` feed-forward; ``--quick``: the first
  iteration's 50);
* a Markdown block of the figures for the README's speed section.

    python scripts/bench_tune.py                      # about 3 minutes on 2 cores
    python scripts/bench_tune.py --quick              # NumPy and the reference: 1 iteration
    python scripts/bench_tune.py --load --commands    # + threads under load, + the CLI
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pinocchio as pin

from arm3dof import load_robot, load_scenario
from arm3dof.controllers.gains import tuning_bounds
from arm3dof.native.loop import cores
from arm3dof.studies.pso import Objective, TuneConfig, TuneResult, tune

#: the CLI commands timed by --commands: (label, arguments, target wall [s])
COMMANDS: tuple[tuple[str, tuple[str, ...], float | None], ...] = (
    ("arm3dof --help (start-up floor)", ("--help",), None),
    ("arm3dof tune stsmc", ("tune", "stsmc"), 1.5),
    ("arm3dof tune stsmc --robot panda", ("tune", "stsmc", "--robot", "panda"), 1.5),
    ("arm3dof tune stsmc --robust --samples 8",
     ("tune", "stsmc", "--robust", "--samples", "8"), 4.0),
    ("arm3dof sweep step --samples 1000 --controllers pid,smc,stsmc",
     ("sweep", "step", "--samples", "1000", "--controllers", "pid,smc,stsmc"), 3.0),
)
LOAD_TARGET = 1.2  # default threads / one thread, under one competing busy process


class RecordingObjective(Objective):
    """The package's batched objective, remembering every swarm it was asked to cost."""

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self.swarms: list[np.ndarray] = []
        self.costs: list[np.ndarray] = []

    def __call__(self, x: np.ndarray) -> np.ndarray:
        cost = super().__call__(x)
        self.swarms.append(np.array(x))
        self.costs.append(np.array(cost))
        return cost


def baseline_cost(model, data, gains: np.ndarray, sc, w: float) -> float:
    """J of one STSMC particle, simulated the straightforward way (one state at a time)."""
    k1, k2, c_gain = gains[0:3], gains[3:6], gains[6:9]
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
        return pin.aba(model, data, qq, vv, (u - np.sign(vv) * fs) - vv * fv, pin.Convention.WORLD)

    c, w4 = (0.5 * h, 0.5 * h, h), (h / 6, h / 3, h / 3, h / 6)
    for i in range(steps + 1):
        e = q - target
        s = c_gain * e + v
        sw = np.tanh(s / eps)
        term = -k2 * sw
        wint = wint + 0.5 * h * (term + prev)
        prev = term
        u = pin.rnea(model, data, q, zero, zero) - k1 * np.sqrt(np.abs(s)) * sw + wint
        es.append(e)
        us.append(u)
        if i == steps:
            break
        # classic RK4, in the same operation order as arm3dof.simulate
        kq, kv = v, f(q, v, u)
        aq, av = kq * w4[0], kv * w4[0]
        for ci, wi in zip(c, w4[1:], strict=True):
            sq, sv = q + kq * ci, v + kv * ci
            kq, kv = sv, f(sq, sv, u)
            aq, av = aq + kq * wi, av + kv * wi
        q, v = q + aq, v + av
        if not (np.all(np.isfinite(q)) and np.all(np.isfinite(v)) and np.abs(v).max() <= 1e3):
            return float("inf")
    e_arr, u_arr = np.array(es), np.array(us)
    g = np.abs(e_arr).sum(1) + w * np.abs(u_arr - u_arr[-1]).sum(1)
    return float(h * (g.sum() - 0.5 * (g[0] + g[-1])))


def agreement(ours: np.ndarray, ref: np.ndarray) -> str:
    """How many costs agree with the reference within 1e-9 relative, and the largest gap."""
    both_inf = np.isinf(ours) & np.isinf(ref)
    finite = np.isfinite(ours) & np.isfinite(ref)
    close = both_inf.copy()
    diff = np.abs(ours[finite] - ref[finite])
    rel = diff / np.abs(ref[finite])
    close[finite] = rel <= 1e-9
    flips = int((np.isinf(ours) != np.isinf(ref)).sum())
    if not rel.size:
        return f"{close.sum()}/{ref.size} within 1e-9 (no finite pair)"
    return (f"{close.sum()}/{ref.size} within 1e-9 relative; max relative difference "
            f"{rel.max():.1e} (absolute {diff.max():.1e}), median {np.median(rel):.1e}; "
            f"diverged-or-not differs for {flips}")


class Others:
    """How many cores processes other than this one (and its waited-for children) kept busy
    on average since construction (Linux ``/proc/stat``; None elsewhere): a "quiet" figure
    measured beside someone's test run is not quiet."""

    def __init__(self) -> None:
        self.t0, self.busy0, self.own0 = time.perf_counter(), self._busy(), self._own()

    @staticmethod
    def _busy() -> float | None:
        try:
            with open("/proc/stat") as f:
                fields = [int(x) for x in f.readline().split()[1:]]
        except (OSError, ValueError):
            return None
        idle = fields[3] + (fields[4] if len(fields) > 4 else 0)  # idle + iowait
        return (sum(fields[:8]) - idle) / os.sysconf("SC_CLK_TCK")

    @staticmethod
    def _own() -> float:
        t = os.times()
        return t.user + t.system + t.children_user + t.children_system

    def cores(self) -> float | None:
        busy = self._busy()
        if busy is None or self.busy0 is None:
            return None
        wall = time.perf_counter() - self.t0
        return max(0.0, (busy - self.busy0 - (self._own() - self.own0)) / wall)

    def note(self) -> str:
        c = self.cores()
        return "" if c is None else f"other processes kept {c:.2f} cores busy meanwhile"


def fmt(ts: list[float]) -> str:
    return ", ".join(f"{t:.2f}" for t in ts)


def busy_process() -> subprocess.Popen:
    """ONE competing CPU-bound process (pure Python, pinned nowhere)."""
    proc = subprocess.Popen([sys.executable, "-c", "while True: pass"],
                            stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    time.sleep(0.3)  # let it get going before anything is timed
    if proc.poll() is not None:
        raise SystemExit("the competing busy process did not start")
    return proc


def stop(proc: subprocess.Popen | None) -> None:
    if proc is not None and proc.poll() is None:
        proc.kill()
        proc.wait()


def arm3dof_command() -> list[str]:
    """The arm3dof command of this interpreter's environment."""
    exe = Path(sys.executable).with_name("arm3dof")
    if exe.exists():
        return [str(exe)]
    found = shutil.which("arm3dof")
    return [found] if found else [sys.executable, "-m", "arm3dof"]


_INNER = (re.compile(r"simulations in ([0-9.]+) s"), re.compile(r"samples in ([0-9.]+) s"))


class CommandFailed(Exception):
    pass


def time_command(argv: list[str], out: Path | None) -> tuple[float, float | None]:
    """Wall time of one fresh process running ``argv`` (``--out out --force`` appended),
    and the time it reports itself (tune: its PSO iterations; sweep: its chunks).

    Raises:
        CommandFailed: it exited with a non-zero status (the message has its last lines).
    """
    full = argv + ([] if out is None else ["--out", str(out), "--force"])
    t0 = time.perf_counter()
    proc = subprocess.run(full, capture_output=True, text=True, check=False)
    wall = time.perf_counter() - t0
    if proc.returncode != 0:
        tail = (proc.stderr or proc.stdout).strip().splitlines()[-2:]
        raise CommandFailed(f"exit {proc.returncode}: {' / '.join(x.strip() for x in tail)}")
    inner = None
    for pat in _INNER:
        m = pat.search(proc.stdout)
        if m:
            inner = float(m.group(1))
    return wall, inner


def source_state() -> str:
    """The commit of the package's checkout and whether its sources differ from it."""
    root = Path(__file__).resolve().parent.parent
    try:
        head = subprocess.run(["git", "-C", str(root), "rev-parse", "--short", "HEAD"],
                              capture_output=True, text=True, check=True).stdout.strip()
        dirty = subprocess.run(["git", "-C", str(root), "status", "--porcelain", "--", "src"],
                               capture_output=True, text=True, check=True).stdout.split("\n")
    except (OSError, subprocess.CalledProcessError):
        return "not a git checkout"
    changed = [line[3:] for line in dirty if line.strip()]
    return f"commit {head}" + (f", {len(changed)} source file(s) changed since" if changed
                               else ", sources as committed")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5,
                    help="timed native runs of each thread setting (median quoted; default 5)")
    ap.add_argument("--numpy-repeat", type=int, default=1,
                    help="timed NumPy-path runs (default 1; each about 15-20 s)")
    ap.add_argument("--quick", action="store_true",
                    help="NumPy path and per-particle reference on the first iteration only "
                         "(NumPy time scaled x40)")
    ap.add_argument("--load", action="store_true",
                    help="also time the native runs under one competing busy process")
    ap.add_argument("--commands", action="store_true",
                    help="also time whole CLI commands (fresh process each)")
    ap.add_argument("--cmd-repeat", type=int, default=5,
                    help="timed runs of each CLI command (default 5, after one warm-up)")
    args = ap.parse_args()

    robot, sc = load_robot("arm3dof"), load_scenario("step")
    lo, hi = tuning_bounds("stsmc", robot)
    cfg = TuneConfig("stsmc", "step", 50, 40, 0, tuple(lo), tuple(hi), 0.05)
    sims = cfg.swarm * cfg.iters
    evals = sims * round(sc.duration / sc.h) * 4 * sc.substeps
    ncores = cores()

    def run(threads: int | None, backend: str = "native",
            config: TuneConfig = cfg) -> tuple[float, TuneResult, RecordingObjective]:
        obj = RecordingObjective(robot, sc, "stsmc", cfg.w, threads=threads, backend=backend)
        t0 = time.perf_counter()
        result = tune(obj, config)
        return time.perf_counter() - t0, result, obj

    def ns(t: float) -> float:
        return t / evals * 1e9

    print(f"machine: {os.cpu_count()} cores, {ncores} usable by this process "
          f"(sched_getaffinity); Python {sys.version.split()[0]}; NumPy {np.__version__}; "
          f"Pinocchio {pin.__version__}; {source_state()}")
    print(f"work: {sims:,} simulations (swarm {cfg.swarm} x {cfg.iters} iterations), "
          f"{evals:,} forward-dynamics evaluations (4 RK4 stages x "
          f"{round(sc.duration / sc.h):,} periods x {sims:,} runs)")

    # warm-up: trace the law, generate the C, load (or, on a fresh machine, compile) the loop
    t0 = time.perf_counter()
    run(None, config=TuneConfig("stsmc", "step", 50, 1, 0, tuple(lo), tuple(hi), 0.05))
    print(f"warm-up (1 iteration, untimed below): {time.perf_counter() - t0:.2f} s (law "
          "traced, C generated, loop loaded or compiled: once per process / per machine)")

    def native_pairs(label: str) -> tuple[list[float], list[float], RecordingObjective,
                                           TuneResult]:
        print(f"\nnative closed loop, {label}: default threads ({ncores}) and 1 thread in turn")
        t_def, t_one = [], []
        rec, res = None, None
        others = Others()
        for i in range(args.repeat):
            a, res, rec = run(None)
            b, res1, _ = run(1)
            if res1.cost != res.cost:
                print(f"  note: best J differs between thread settings ({res.cost!r} vs "
                      f"{res1.cost!r})")
            t_def.append(a)
            t_one.append(b)
            print(f"  run {i + 1}: default {a:.3f} s, 1 thread {b:.3f} s, "
                  f"default/1-thread {a / b:.2f}x, 1-thread/default {b / a:.2f}x")
        assert rec is not None and res is not None
        md, m1 = statistics.median(t_def), statistics.median(t_one)
        ratios = [a / b for a, b in zip(t_def, t_one, strict=True)]
        print(f"  median over {args.repeat}: default {md:.3f} s ({ns(md):.0f} ns per "
              f"evaluation), 1 thread {m1:.3f} s ({ns(m1):.0f} ns); median of the paired "
              f"default/1-thread ratios {statistics.median(ratios):.2f}x "
              f"(speed-up {statistics.median([1 / r for r in ratios]):.2f}x)")
        print(f"  ({others.note()})")
        return t_def, t_one, rec, res

    t_def, t_one, rec, result = native_pairs("quiet")
    med_def, med_one = statistics.median(t_def), statistics.median(t_one)
    print(f"  best J = {result.cost:.9f}; {result.evaluations} simulations")

    # the NumPy path (reference): fewer runs, or the first iteration scaled
    numpy_iters = 1 if args.quick else cfg.iters
    ncfg = TuneConfig("stsmc", "step", 50, numpy_iters, 0, tuple(lo), tuple(hi), 0.05)
    scale = cfg.iters / numpy_iters
    t_np, np_rec = [], None
    others = Others()
    for _ in range(max(1, args.numpy_repeat)):
        t, _, np_rec = run(None, "numpy", ncfg)
        t_np.append(t * scale)
    assert np_rec is not None
    med_np = statistics.median(t_np)
    how = ("first iteration, scaled x40" if args.quick
           else f"{len(t_np)} full run{'s' if len(t_np) > 1 else ''}")
    print(f"\nNumPy path (Pinocchio abaInParallel per RK4 stage, 1 thread by default; {how}): "
          f"{med_np:.2f} s ({fmt(t_np)}; {others.note()})")

    print("\nper forward-dynamics evaluation (wall / 8e6; includes the law, J and the PSO "
          "bookkeeping, not only the dynamics):")
    print(f"  native, {ncores} threads: {ns(med_def):.0f} ns; native, 1 thread: "
          f"{ns(med_one):.0f} ns; NumPy path: {ns(med_np):.0f} ns")
    print(f"  NumPy / native: {med_np / med_def:.1f}x ({ncores} threads), "
          f"{med_np / med_one:.1f}x (1 thread)")

    loaded: tuple[list[float], list[float]] | None = None
    cmd_loaded: list[float] = []
    busy = None
    try:
        if args.load:
            busy = busy_process()
            print(f"\nunder load: one competing busy process (pid {busy.pid}, "
                  "`python -c 'while True: pass'`, pinned nowhere)")
            l_def, l_one, _, _ = native_pairs("under one busy process")
            loaded = (l_def, l_one)
            if args.commands:  # the thesis tune command under the same load
                exe = arm3dof_command()
                try:
                    with tempfile.TemporaryDirectory(prefix="bench-tune-") as tmp:
                        time_command(exe + ["tune", "stsmc"], Path(tmp) / "warm")
                        for _ in range(args.cmd_repeat):
                            cmd_loaded.append(time_command(exe + ["tune", "stsmc"],
                                                           Path(tmp) / "run")[0])
                    print(f"  arm3dof tune stsmc under load (after a warm-up call): wall "
                          f"median {statistics.median(cmd_loaded):.2f} s ({fmt(cmd_loaded)})")
                except CommandFailed as exc:
                    cmd_loaded = []
                    print(f"  arm3dof tune stsmc under load: FAILED ({exc})")
    finally:
        stop(busy)
    if busy is not None:
        print(f"  (busy process {busy.pid} stopped: exit {busy.returncode})")
    if loaded is not None:
        l_def, l_one = loaded
        ld, l1 = statistics.median(l_def), statistics.median(l_one)
        verdict = "within" if ld / l1 <= LOAD_TARGET else "OVER"
        print(f"  under load: default/1-thread = {ld / l1:.2f}x (target <= {LOAD_TARGET}x: "
              f"{verdict}); median of paired ratios "
              f"{statistics.median([a / b for a, b in zip(l_def, l_one, strict=True)]):.2f}x")
        print(f"  loaded / quiet: default threads {ld:.3f} / {med_def:.3f} s = "
              f"{ld / med_def:.2f}x; 1 thread {l1:.3f} / {med_one:.3f} s = {l1 / med_one:.2f}x")

    cmd_rows: list[tuple[str, float | None, float | None, float | None, list[float]]] = []
    if args.commands:
        exe = arm3dof_command()
        if os.environ.get("PYTHONDONTWRITEBYTECODE"):
            print("\nnote: PYTHONDONTWRITEBYTECODE is set, so every fresh process compiles the "
                  "sources it imports that have no cached bytecode (start-up is slower than "
                  "for an installed package)")
        print(f"\nCLI commands ({' '.join(exe)}), each a fresh process, --out in a temporary "
              f"directory with --force; one untimed warm-up call each (compiles a loop the "
              f"first time on a machine), then {args.cmd_repeat} timed run(s); wall medians "
              "(in brackets: the time the command reports itself: tune its PSO loop, sweep its "
              "chunks with their metrics)")
        with tempfile.TemporaryDirectory(prefix="bench-tune-") as tmp:
            for k, (label, cmd_args, target) in enumerate(COMMANDS):
                out = None if cmd_args == ("--help",) else Path(tmp) / f"c{k}"
                argv = exe + list(cmd_args)
                walls, inners = [], []
                try:
                    warm, _ = time_command(argv, out)
                    others = Others()
                    for _ in range(args.cmd_repeat):
                        wall, inner = time_command(argv, out)
                        walls.append(wall)
                        if inner is not None:
                            inners.append(inner)
                except CommandFailed as exc:
                    print(f"  {label}: FAILED ({exc})")
                    cmd_rows.append((label, None, None, target, []))
                    continue
                med = statistics.median(walls)
                inner_med = statistics.median(inners) if inners else None
                cmd_rows.append((label, med, inner_med, target, walls))
                inner_txt = "" if inner_med is None else f" [reported {inner_med:.2f} s]"
                tgt = "" if target is None else (
                    f"; target <= {target:g} s: {'within' if med <= target else 'OVER'}")
                print(f"  {label}: {med:.2f} s{inner_txt} ({fmt(walls)}; warm-up "
                      f"{warm:.2f} s){tgt}; {others.note()}")

    # the costs against the plain per-particle loop
    n_check = 1 if args.quick else len(rec.swarms)
    swarms = rec.swarms[:n_check]
    model = robot.model
    data = model.createData()
    others = Others()
    t0 = time.perf_counter()
    ref = np.concatenate([np.array([baseline_cost(model, data, x, sc, cfg.w) for x in X])
                          for X in swarms])
    t_ref = (time.perf_counter() - t0) * len(rec.swarms) / n_check
    np_costs = []
    np_obj = None
    for i, X in enumerate(swarms):  # the NumPy run's own costs where it saw the same swarm
        if i < len(np_rec.swarms) and np.array_equal(np_rec.swarms[i], X):
            np_costs.append(np_rec.costs[i])
        else:
            np_obj = np_obj or Objective(robot, sc, "stsmc", cfg.w, backend="numpy")
            np_costs.append(np_obj(X))
    native_costs = np.concatenate(rec.costs[:n_check])
    nat_txt = agreement(native_costs, ref)
    np_txt = agreement(np.concatenate(np_costs), ref)
    label = "the first iteration's 50" if args.quick else f"all {ref.size:,}"
    print(f"\ncosts of the native run's gain vectors vs a plain per-particle loop "
          f"({label}; per-step pin.aba / pin.rnea):")
    print(f"  native closed loop: {nat_txt}")
    print(f"  NumPy path:         {np_txt}")
    print(f"  per-particle loop: {t_ref:.1f} s for 2,000"
          f"{' (scaled from 50)' if args.quick else ''} = {ns(t_ref):.0f} ns per evaluation; "
          f"native ({ncores} threads) is {t_ref / med_def:.0f}x faster ({others.note()})")
    print("  (the generated C rounds differently from Pinocchio's ABA at 1e-16; sign-law "
          "Coulomb friction at rest and near-unstable particles amplify that)")

    # Markdown for the README
    n_ok = nat_txt.split()[0].split("/")[0]
    max_rel = re.search(r"max relative difference (\S+)", nat_txt)
    print("\n--- Markdown for the README's speed section ---\n")
    print(f"Full thesis tuning run (STSMC, swarm 50 x 40 iterations, step scenario: 2,000 "
          f"simulations, 8 million forward-dynamics evaluations), in-process `tune(...)`, "
          f"medians of {args.repeat} runs on {ncores} cores "
          f"(`python scripts/bench_tune.py{' --load' if args.load else ''}"
          f"{' --commands' if args.commands else ''}`):\n")
    print("| path | wall | per evaluation¹ |")
    print("|---|---:|---:|")
    print(f"| native closed loop, {ncores} threads (default) | {med_def:.2f} s | "
          f"{ns(med_def):.0f} ns |")
    print(f"| native closed loop, 1 thread | {med_one:.2f} s | {ns(med_one):.0f} ns |")
    print(f"| NumPy path (Pinocchio batched ABA){' ²' if args.quick else ''} | {med_np:.1f} s | "
          f"{ns(med_np):.0f} ns |")
    print(f"| per-particle Pinocchio loop{' ²' if args.quick else ''} | {t_ref:.0f} s | "
          f"{ns(t_ref):.0f} ns |")
    print("\n¹ wall / 8e6, the law, J and the PSO bookkeeping included."
          + ("  ² first iteration, scaled x40." if args.quick else ""))
    if loaded is not None:
        ld, l1 = (statistics.median(x) for x in loaded)
        print(f"\nUnder one competing busy process: default threads {ld:.2f} s, 1 thread "
              f"{l1:.2f} s (default / 1 thread = {ld / l1:.2f}x; loaded / quiet "
              f"{ld / med_def:.2f}x and {l1 / med_one:.2f}x).")
    if cmd_rows:
        print(f"\nWhole commands (fresh process, after one warm-up call; wall medians of "
              f"{args.cmd_repeat}):\n")
        print("| command | wall | of which PSO loop / sweep chunks | target |")
        print("|---|---:|---:|---:|")
        for label, med, inner_med, target, _ in cmd_rows:
            inner_txt = "" if inner_med is None else f"{inner_med:.2f} s"
            med_txt = "failed" if med is None else f"{med:.2f} s"
            print(f"| `{label.split(' (')[0]}` | {med_txt} | {inner_txt} | "
                  f"{'' if target is None else f'{target:g} s'} |")
        if cmd_loaded:
            print(f"\n`arm3dof tune stsmc` under one busy process: "
                  f"{statistics.median(cmd_loaded):.2f} s.")
    print(f"\nCosts: {n_ok} of the {ref.size:,} native costs agree with a plain per-particle "
          f"Pinocchio loop within 1e-9 relative (max {max_rel.group(1) if max_rel else 'n/a'}).")


if __name__ == "__main__":
    main()
