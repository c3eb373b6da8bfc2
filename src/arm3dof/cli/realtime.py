"""``arm3dof realtime``: rehearse an exported controller in a fixed-rate real-time loop
against the simulated plant (:mod:`arm3dof.export.realtime`) and write a run directory with
the trajectory and the timing."""

from __future__ import annotations

import argparse
from pathlib import Path

from .common import add_robot_arguments, load_robot_from, nonneg_float

__all__ = ["add_parser"]


def _write(out: Path, rec, t, q_ref, names, meta) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    from ..outputs.atomic import atomic_write_json, write_csv

    n = q_ref.shape[1]
    header = ["t", *(f"q_{j}" for j in names), *(f"v_{j}" for j in names),
              *(f"u_{j}" for j in names), *(f"q_ref_{j}" for j in names), "wake_ns",
              "compute_ns", "plant_ns"]
    rows = ([float(t[k]), *rec.q[k], *rec.v[k], *rec.u[k], *q_ref[k], rec.wake_ns[k],
             rec.compute_ns[k], rec.plant_ns[k]] for k in range(t.size))
    files = [write_csv(out / "trajectory.csv", header, rows),
             atomic_write_json(out / "timing.json", rec.timing.as_dict()),
             atomic_write_json(out / "manifest.json", meta)]
    period = rec.timing.period_ns
    jitter = np.abs(np.diff(rec.wake_ns) - period) / 1e3 if t.size > 1 else np.zeros(1)
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.6))
    axes[0].hist(jitter, bins=60, color="tab:blue")
    axes[0].set_xlabel("|period − nominal| [µs]")
    axes[0].set_ylabel("periods")
    axes[0].set_yscale("log")
    axes[0].set_title(f"period jitter ({period / 1e6:g} ms period)")
    axes[1].hist(rec.compute_ns / 1e3, bins=60, color="tab:orange")
    axes[1].set_xlabel("arm3dof_step [µs]")
    axes[1].set_yscale("log")
    axes[1].set_title(f"compute per step ({n} joints)")
    fig.tight_layout()
    fig.savefig(out / "timing.png", dpi=110)
    plt.close(fig)
    files.append(out / "timing.png")
    return files


def _realtime(args: argparse.Namespace) -> int:
    import numpy as np

    from ..export.files import read_manifest
    from ..export.law import ExportError
    from ..export.realtime import inputs, rehearse
    from ..outputs.rundir import claim_out_dir
    from ..scenarios import load_scenario, resolve_scenario
    from ..version import __version__

    meta = read_manifest(args.dir)
    if args.urdf is None and args.robot == "arm3dof":
        args.robot = meta["robot"]["name"]
    robot = load_robot_from(args)
    h = float(meta["h"])
    setup = resolve_scenario(robot, load_scenario(args.scenario).with_options(
        h=h, duration=args.duration), None)
    sc, t, kw = inputs(args.dir, setup)
    q_ref, steps = kw["q_ref"], t.size - 1
    rate = args.rate if args.rate is not None else 1.0 / h
    if not rate > 0:
        raise ExportError(f"--rate must be > 0 Hz, got {rate:g}")
    out, lock = claim_out_dir(args.out, f"realtime-{meta['controller']}-{sc.name}", args.force)
    print(f"rehearsing {meta['controller']} on {robot.name} in real time: {sc.name}, "
          f"{steps + 1} periods at {rate:g} Hz ({(steps + 1) / rate:.1f} s)", flush=True)
    with lock:
        rec = rehearse(args.dir, period_s=1.0 / rate, **kw)
        info = {"kind": "realtime", "arm3dof_version": __version__, "export": str(args.dir),
                "controller": meta["controller"], "robot": robot.name, "scenario": sc.name,
                "rate_hz": rate, "h": h, "periods": steps + 1,
                "command": ["arm3dof", *getattr(args, "argv", [])]}
        files = _write(out, rec, t, q_ref, robot.joint_names, info)
    tm = rec.timing
    print(f"period jitter p50 / p99 / max: {tm.jitter_p50 / 1e3:.1f} / {tm.jitter_p99 / 1e3:.1f}"
          f" / {tm.jitter_max / 1e3:.1f} µs · wake-up late p99 {tm.late_p99 / 1e3:.1f} µs")
    print(f"arm3dof_step p50 / p99 / max: {tm.compute_p50:.0f} / {tm.compute_p99:.0f} / "
          f"{tm.compute_max:.0f} ns · plant step p50 {tm.plant_p50 / 1e3:.1f} µs · missed "
          f"deadlines {tm.missed} of {tm.steps}")
    err = np.abs(rec.q[-1] - q_ref[-1]).max()
    print(f"final |e| max {err:.3g} rad")
    print(f"wrote {out}/")
    print("  " + ", ".join(p.name for p in files))
    return 0


def add_parser(sub: argparse._SubParsersAction) -> None:
    """Add ``realtime`` to the command's subparsers."""
    from ..scenarios import available_scenarios

    p = sub.add_parser(
        "realtime", help="rehearse an exported controller in a fixed-rate real-time loop",
        description="Run the controller exported in DIR against the simulated plant in a "
                    "fixed-rate loop in C (absolute deadlines), in real time, and write the "
                    "trajectory and the timing (period jitter, compute per step, missed "
                    "deadlines, timing.png). It is the loop a robot's driver replaces "
                    "(docs/export.md).",
        epilog="example:\n  arm3dof export stsmc --out ctrl && arm3dof realtime ctrl step",
        formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("dir", type=Path, help="an export directory (arm3dof export)")
    p.add_argument("scenario", nargs="?", default="step",
                   help=f"{', '.join(available_scenarios())}, or a TOML file (default step)")
    add_robot_arguments(p)
    p.add_argument("--rate", type=float, metavar="HZ",
                   help="loop rate [Hz] (default 1/ARM3DOF_H); the plant advances ARM3DOF_H "
                        "per period")
    p.add_argument("--duration", type=nonneg_float, metavar="S",
                   help="simulated (and wall) time [s] (default the scenario's)")
    p.add_argument("--out", type=Path, help="output directory (default: a new runs/...)")
    p.add_argument("--force", action="store_true", help="write into an existing --out")
    p.set_defaults(func=_realtime)
