"""``arm3dof export``: write a configured controller as a self-contained C99 library
(:mod:`arm3dof.export`, docs/export.md), optionally timing one call."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from .common import (
    add_controller_options,
    add_model_argument,
    add_robot_arguments,
    controller_options,
    controller_spec,
    load_model_from,
    load_robot_from,
    warn_unused_options,
)

__all__ = ["add_parser", "build_controller"]


def build_controller(args: argparse.Namespace):
    """``(robot, controller, h, q0)`` of the arguments: the gains resolved as ``run``
    resolves them for ``--scenario`` (its start and period), the options the law takes."""
    from ..controllers import get_controller
    from ..controllers.gains import resolve_gains
    from ..controllers.options import options_for
    from ..model.dynamics import Dynamics
    from ..scenarios import load_scenario, resolve_scenario

    robot = load_robot_from(args)
    model = load_model_from(args, robot)  # the controller's model: --model, or the robot
    cls = get_controller(args.controller)
    warn_unused_options(args, [cls])
    sc = load_scenario(args.scenario).with_options(h=args.h)
    setup = resolve_scenario(robot, sc, None)
    h = setup.scenario.h
    table = resolve_gains(cls, robot, setup.q0, args.gains, h=h,
                          design=None if model is robot else model, passes=setup.passes)
    ctrl = cls(Dynamics(model), table, **options_for(cls, robot, controller_options(args)))
    return robot, ctrl, h, setup.q0


def _export(args: argparse.Namespace) -> int:
    from ..export.bench import bench
    from ..export.files import write_export
    from ..export.law import export_law
    from ..outputs.rundir import claim_out_dir

    robot, ctrl, h, q0 = build_controller(args)
    law = export_law(ctrl, robot, h, q0)  # refused (does not trace) before anything is made
    out, lock = claim_out_dir(args.out, f"export-{ctrl.name}", args.force)
    with lock:
        files = write_export(out, law, robot, ctrl, " ".join(["arm3dof", *args.argv]))
    print(f"{ctrl.display_name()} on {robot.name} ({law.nv} joints) · h = {h:g} s · "
          f"{law.instructions:,} operations · state {law.nx}")
    print("gains: " + "; ".join(f"{g} = {', '.join(f'{x:.6g}' for x in v)}"
                                for g, v in law.gains.items()))
    print(f"wrote {out}/")
    print("  " + ", ".join(p.name for p in files))
    if args.bench:
        r = bench(out)
        print(f"arm3dof_step: {r.median_ns:.0f} ns per call (median of {r.repeats} × "
              f"{r.calls:,} calls; fastest {r.min_ns:.0f} ns)")
    sys.stdout.flush()
    return 0


def add_parser(sub: argparse._SubParsersAction) -> None:
    """Add ``export`` to the command's subparsers."""
    from ..scenarios import available_scenarios

    p = sub.add_parser(
        "export", help="export a controller as a self-contained C99 library",
        description="Write a controller, its gains and options baked in, as C99 "
                    "(arm3dof_controller.h/.c, libm only, no allocation, reentrant) with a "
                    "CMakeLists.txt, README.md and manifest.json (docs/export.md).",
        epilog="examples:\n  arm3dof export stsmc --out ctrl/\n"
               "  arm3dof export pid --robot panda --gains tune-dir/ --out pid-panda --bench\n"
               "  arm3dof run step --controller stsmc --sil ctrl/",
        formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("controller", type=controller_spec,
                   help="a registered controller or FILE.py:ClassName")
    add_robot_arguments(p)
    add_model_argument(p)
    p.add_argument("--gains", action="append", default=None, metavar="FILE|DIR|thesis",
                   help="gains TOML, a tune directory or the preset 'thesis' (repeatable; "
                        "default as for `arm3dof run`)")
    p.add_argument("--scenario", default="step",
                   help=f"the scenario whose start and period set default gains: "
                        f"{', '.join(available_scenarios())} (default step)")
    p.add_argument("--h", type=float, metavar="S",
                   help="control period [s] the law is exported for (the scenario's, 0.01)")
    add_controller_options(p)
    p.add_argument("--out", type=Path, required=True, help="the directory to write")
    p.add_argument("--force", action="store_true", help="write into an existing --out")
    p.add_argument("--bench", action="store_true",
                   help="time one arm3dof_step with a harness compiled against the header")
    p.set_defaults(func=_export)
