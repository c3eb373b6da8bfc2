"""Whole commands as a user runs them: a fresh process each, medians, against the targets.

    python scripts/bench_commands.py [--repeat 5] [--load] [--only NAME,...]

Each command runs once to warm the caches (the native loops compile, Python writes its
bytecode: ``PYTHONDONTWRITEBYTECODE`` is removed from the children's environment), then
``--repeat`` times; the table gives the minimum, median and maximum wall time, the target
of issue 20 and the ratio median / target. ``--load`` repeats every command beside one
competing busy process (a pure-Python spin loop), the machine a user's laptop often is. The
start-up line compares ``arm3dof --help`` with a bare ``python -c pass``.
"""

from __future__ import annotations

import argparse
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

#: (name, arguments of ``arm3dof``, target wall time [s] or None)
COMMANDS: tuple[tuple[str, tuple[str, ...], float | None], ...] = (
    ("python -c pass", (), None),
    ("arm3dof --help", ("--help",), None),
    ("arm3dof --version", ("--version",), None),
    ("arm3dof run step --viz html", ("run", "step", "--viz", "html"), 1.5),
    ("arm3dof tune stsmc", ("tune", "stsmc"), 1.0),
    ("arm3dof tune stsmc --robot panda", ("tune", "stsmc", "--robot", "panda"), 1.5),
    ("arm3dof sweep step --samples 1000 --controllers pid,smc,stsmc",
     ("sweep", "step", "--samples", "1000", "--controllers", "pid,smc,stsmc"), 2.0),
)
#: commands that write a directory get ``--out DIR --force``
WRITES = {"run", "tune", "sweep"}


def _env() -> dict[str, str]:
    env = dict(os.environ)
    env.pop("PYTHONDONTWRITEBYTECODE", None)
    return env


def _argv(args: tuple[str, ...], out: Path) -> list[str]:
    if not args:
        return [sys.executable, "-c", "pass"]
    exe = shutil.which("arm3dof")
    head = [exe] if exe else [sys.executable, "-m", "arm3dof"]
    tail = ["--out", str(out), "--force"] if args[0] in WRITES else []
    return head + list(args) + tail


def time_once(argv: list[str]) -> float:
    """Wall time [s] of one fresh process; raises if it fails."""
    t0 = time.perf_counter()
    proc = subprocess.run(argv, env=_env(), stdout=subprocess.DEVNULL,
                          stderr=subprocess.PIPE, text=True)
    wall = time.perf_counter() - t0
    if proc.returncode != 0:
        raise SystemExit(f"{' '.join(argv)} failed ({proc.returncode}): {proc.stderr[-400:]}")
    return wall


def busy() -> subprocess.Popen:
    """One competing process that keeps a core busy until it is killed."""
    return subprocess.Popen([sys.executable, "-c", "while True: pass"])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--load", action="store_true", help="also beside one busy process")
    ap.add_argument("--only", default="", help="comma-separated substrings of command names")
    args = ap.parse_args()
    only = [s for s in args.only.split(",") if s]
    chosen = [c for c in COMMANDS if not only or any(s in c[0] for s in only)]
    print(f"{os.cpu_count()} cores; {args.repeat} runs per command after one warm-up; "
          "wall time [s]")
    with tempfile.TemporaryDirectory() as tmp:
        for loaded in ([False, True] if args.load else [False]):
            spin = busy() if loaded else None
            try:
                print(f"\n{'beside one busy process' if loaded else 'quiet'}:")
                print("| command | min | median | max | target | median / target |")
                print("|---|---:|---:|---:|---:|---:|")
                medians = {}
                for k, (name, cmd, target) in enumerate(chosen):
                    argv = _argv(cmd, Path(tmp) / f"c{k}")
                    time_once(argv)
                    ts = [time_once(argv) for _ in range(args.repeat)]
                    med = statistics.median(ts)
                    medians[name] = med
                    ratio = f"{med / target:.2f}" if target else ""
                    print(f"| `{name}` | {min(ts):.2f} | {med:.2f} | {max(ts):.2f} | "
                          f"{'' if target is None else f'{target:.1f}'} | {ratio} |",
                          flush=True)
                if "python -c pass" in medians and "arm3dof --help" in medians:
                    gap = medians["arm3dof --help"] - medians["python -c pass"]
                    print(f"start-up: `arm3dof --help` is {gap:.2f} s after a bare "
                          "`python -c pass` (target: within 0.15 s)")
            finally:
                if spin is not None:
                    spin.kill()
                    spin.wait()


if __name__ == "__main__":
    main()
