"""``arm3dof sweep``: a Monte-Carlo robustness sweep (:mod:`arm3dof.studies.sweep`)."""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

from ..controllers import CONTROLLERS
from ..exceptions import ConfigError
from ..outputs.rundir import claim_out_dir
from ..studies import sweep as sweep_study
from .common import (
    Progress,
    add_controller_options,
    add_engine_arguments,
    add_model_argument,
    add_robot_arguments,
    add_time_options,
    controller_classes,
    controller_list,
    controller_options,
    load_model_from,
    load_robot_from,
    load_scenario_from,
    nonneg_float,
    positive_int,
    reported_controllers,
    seed,
    warn_unused_options,
    with_engine,
)
from .tables import sweep_table

__all__ = ["add_parser", "cmd_sweep"]


def _range(text: str) -> tuple[float, float]:
    try:
        lo, hi = (float(x) for x in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected LOW,HIGH, got {text!r}") from None
    if not (math.isfinite(lo) and math.isfinite(hi) and 0 < lo <= hi):
        raise argparse.ArgumentTypeError(f"expected 0 < LOW <= HIGH, got {text!r}")
    return lo, hi


def add_parser(sub: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Add ``arm3dof sweep`` to the command's subparsers."""
    from ..scenarios import closed_loop_scenarios

    closed_loop = closed_loop_scenarios()
    p = sub.add_parser(
        "sweep", help="Monte-Carlo robustness sweep: uncertain plants, every controller",
        description="Draw N uncertain plants (payload at the tool, link-mass scale, friction "
                    "scale, disturbance seed), simulate each with every controller on its "
                    "nominal model, and report the distribution of settling time, overshoot "
                    "and J and the failure rate (not settled, or diverged). Writes "
                    "samples.csv (every sample), summary.json, boxplots.png and the finished "
                    "chunks (an interrupted sweep resumes with --resume DIR).",
        epilog="examples:\n  arm3dof sweep step --samples 1000\n"
               "  arm3dof sweep disturbance --controllers smc,stsmc --workers 2\n"
               "  arm3dof sweep step --robot ur5 --payload-max 5",
        formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("scenario", help=f"{', '.join(closed_loop)}, or a TOML file")
    add_robot_arguments(p)
    p.add_argument("--samples", type=positive_int, default=256,
                   help="number of samples N (default 256)")
    default = reported_controllers()
    p.add_argument("--controllers", "--controller", dest="controllers", type=controller_list,
                   default=None, metavar="A,B",
                   help=f"controllers, comma-separated: {', '.join(CONTROLLERS)}, all, or "
                        f"FILE.py:ClassName (default {','.join(default)}); with --resume, "
                        "the sweep's plug-ins you allow to run")
    p.add_argument("--seed", type=seed, default=0,
                   help="seed of the draws: sample i depends on (seed, i) only (default 0)")
    p.add_argument("--gains", action="append", default=None, metavar="FILE|DIR|thesis",
                   help="gains TOML, a tune directory or 'thesis'; repeatable: each "
                        "controller takes the first with a table for it, the others their "
                        "default (the thesis's preset on its arm, else the law's defaults)")
    where = p.add_mutually_exclusive_group()
    where.add_argument("--out", type=Path, help="output directory (default: a new runs/...)")
    where.add_argument("--resume", type=Path, metavar="DIR",
                       help="finish the interrupted sweep in DIR with the settings stored "
                            "there (only --workers/--dask are taken from the command line); "
                            "a plug-in it names runs only if you name it again with "
                            "--controllers FILE.py:Class, or with --trust-plugins")
    p.add_argument("--trust-plugins", action="store_true",
                   help="with --resume: execute the plug-in files DIR/sweep.json names "
                        "(only while their SHA-256 is the one recorded at the start)")
    p.add_argument("--force", action="store_true", help="replace what is in --out")
    ex = p.add_mutually_exclusive_group()
    ex.add_argument("--workers", type=positive_int, metavar="N",
                    help="run the chunks on N local processes (default: in this process)")
    ex.add_argument("--dask", metavar="ADDRESS",
                    help="run the chunks on the Dask cluster whose scheduler is at ADDRESS "
                         "(e.g. tcp://10.0.0.5:8786); needs dask[distributed]")
    p.add_argument("--chunk", type=positive_int, default=64, metavar="N",
                   help="samples per task, simulated as one batch (default 64)")
    p.add_argument("--payload-max", type=nonneg_float, default=2.0, metavar="KG",
                   help="payload ~ Uniform[0, KG] at the tool (default 2)")
    p.add_argument("--mass-range", type=_range, default=(0.8, 1.2), metavar="LO,HI",
                   help="link-mass scale ~ Uniform[LO, HI] (default 0.8,1.2)")
    p.add_argument("--friction-range", type=_range, default=(0.5, 2.0), metavar="LO,HI",
                   help="friction scale ~ LogUniform[LO, HI] (default 0.5,2)")
    add_time_options(p)
    add_controller_options(p)
    add_engine_arguments(p)
    add_model_argument(p)
    p.add_argument("--sil", type=Path, metavar="DIR",
                   help="software in the loop: the controller exported in DIR (arm3dof "
                        "export) runs in place of the law, with its gains (one controller)")
    p.set_defaults(func=cmd_sweep)
    return p


def cmd_sweep(args: argparse.Namespace) -> int:
    """Run ``arm3dof sweep``; 0 on success, 130 when interrupted (chunks kept)."""
    executor = "dask" if args.dask else "processes" if args.workers else "inprocess"
    sweep_study.keep_freed_memory()  # a command's process: no page faults between chunks
    if args.trust_plugins and args.resume is None:
        raise ConfigError("--trust-plugins goes with --resume DIR (a new sweep runs the "
                          "plug-ins --controllers names)")
    if args.resume is not None:  # everything but where it runs comes from the directory
        plan = sweep_study.plan_from_directory(
            args.resume, executor=executor, workers=args.workers, dask_address=args.dask,
            controllers=args.controllers, trust_plugins=args.trust_plugins)
        args.samples, args.chunk, args.seed = (plan.samples, plan.chunk_size, plan.seed)
        print(f"resuming the sweep in {args.resume} with its own settings (sweep.json)",
              file=sys.stderr)
        out, lock = claim_out_dir(args.resume, "", resume=True)
    else:
        robot = load_robot_from(args)
        scenario = with_engine(load_scenario_from(args, args.scenario), args)
        classes = controller_classes(args.controllers or reported_controllers())
        warn_unused_options(args, classes)
        dist = sweep_study.Distributions(payload_max=args.payload_max,
                                         mass_scale=tuple(args.mass_range),
                                         friction_scale=tuple(args.friction_range))
        plan = sweep_study.plan_sweep(  # every bound checked before anything is created
            robot, scenario, classes, args.samples, args.seed,
            executor=executor, workers=args.workers, dask_address=args.dask,  # type: ignore[arg-type]
            chunk_size=args.chunk, distributions=dist, gains=args.gains,
            controller_options=controller_options(args), model=load_model_from(args, robot),
            sil=args.sil)
        out, lock = claim_out_dir(args.out, f"sweep-{scenario.name}", args.force)
    with lock:
        return _sweep(args, plan, out)


def _sweep(args: argparse.Namespace, plan: sweep_study.SweepPlan, out: Path) -> int:
    robot, scenario, dist = plan.robot, plan.setup.scenario, plan.distributions
    classes = plan.classes
    where = {"inprocess": "in this process", "processes": f"{args.workers} processes",
             "dask": f"the Dask cluster at {args.dask}"}[plan.executor]
    print(f"sweep {scenario.name} on {robot.name}: {args.samples} samples × "
          f"{len(classes)} controllers, seed {args.seed}, chunks of {args.chunk}, "
          f"{where} -> {out}/", file=sys.stderr)
    chunks = plan.chunks
    bar = Progress(chunks, "chunks")
    size = plan.chunk_size
    fresh = {"chunks": 0, "samples": 0}  # computed by this call (not found on disk)

    def progress(done: int, total: int, chunk: int) -> None:
        fresh["chunks"] += 1
        fresh["samples"] += min(plan.samples, (chunk + 1) * size) - chunk * size
        # the rate of SweepSummary.throughput: this call's samples over the time since
        # execute_sweep started (started=bar.t0), so the last line and the summary agree
        rate = fresh["samples"] / max(1e-9, time.perf_counter() - bar.t0)
        have = min(plan.samples, (done - fresh["chunks"]) * size + fresh["samples"])
        bar.update(done, note=f"{have}/{plan.samples} samples · {rate:.1f} samples/s")

    try:
        summary = sweep_study.execute_sweep(plan, out, resume=args.resume is not None,
                                            overwrite=args.force, progress=progress,
                                            started=bar.t0)
    except KeyboardInterrupt:
        bar.close()
        kept = len(list((out / "chunks").glob("chunk-*.csv"))) if (out / "chunks").is_dir() \
            else 0
        print(f"arm3dof: interrupted; {kept} of {chunks} chunks are kept in "
              f"{out / 'chunks'}; finish with the same command and --resume {out}",
              file=sys.stderr)
        return 130
    bar.close()
    d = dist
    print(f"{scenario.name}: {plan.setup.describe()}")
    print(f"robot {robot.name} · {summary.samples} samples (seed {args.seed}) · payload ~ "
          f"U[0, {d.payload_max:g}] kg at the tool · link masses × U[{d.mass_scale[0]:g}, "
          f"{d.mass_scale[1]:g}] · friction × logU[{d.friction_scale[0]:g}, "
          f"{d.friction_scale[1]:g}] · controllers on the nominal model")
    if summary.computed:
        print(f"simulated {summary.computed_samples} samples in {summary.simulated:.1f} s "
              f"({summary.throughput:.1f} samples/s, {plan.executor}; summary and plots "
              f"{summary.elapsed - summary.simulated:.1f} s)"
              + (f"; {summary.chunks - summary.computed} chunks were on disk"
                 if summary.computed < summary.chunks else ""))
    print()
    print(sweep_table(summary.stats, {c.name: c.display_name() for c in classes}))
    print("failed = diverged, or a joint not within 2 % of its step by the end")
    print()
    print(f"wrote {out}/")
    print("  samples.csv, summary.json, boxplots.png, sweep.json, chunks/")
    return 0
