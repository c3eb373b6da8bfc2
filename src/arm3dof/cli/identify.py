"""``arm3dof identify`` (the model from data, :mod:`arm3dof.identify`) and ``arm3dof excite``
(an excitation scenario to record that data)."""

from __future__ import annotations

import argparse
from pathlib import Path

from .common import add_robot_arguments, load_robot_from, positive_int, seed

__all__ = ["add_parser", "add_parsers"]


def _float(text: str) -> float:
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None


def cmd_identify(args: argparse.Namespace) -> int:
    from ..identify.run import identify, write_identification
    from ..outputs.rundir import Staging, choose_out_dir

    robot = load_robot_from(args)
    out = choose_out_dir(args.out, f"identify-{robot.name}")
    res = identify(robot, args.data, validate=args.validate, cutoff=args.cutoff,
                   velocity=args.velocity, min_speed=args.min_speed,
                   controller=args.controller)
    with Staging(out) as stage:
        files = [p.name for p in write_identification(res, stage.dir)]
        final = stage.commit()
    n = res.data.t.size
    print(f"identified {robot.name} from {n} samples ({res.data.source}): "
          f"{res.base.rank} base parameters, condition number {res.condition:.4g}, "
          f"{res.seconds:.2f} s")
    width = max(len(j) for j in robot.joint_names)
    fv, fs = res.friction
    head = f"{'joint':<{width}}  rel. RMS torque error"
    if res.validation_rel_rms is not None:
        head += "  on validation"
    print(head + "  Fv [N·m·s/rad]  Fs [N·m]")
    for j, name in enumerate(robot.joint_names):
        line = f"{name:<{width}}  {res.rel_rms[j]:>21.2%}"
        if res.validation_rel_rms is not None:
            line += f"  {res.validation_rel_rms[j]:>13.2%}"
        print(line + f"  {fv[j]:>14.4g}  {fs[j]:>8.4g}")
    print(f"\nwrote {final}/\n  " + ", ".join(files))
    return 0


def cmd_excite(args: argparse.Namespace) -> int:
    from ..exceptions import ConfigError
    from ..identify.excitation import design_excitation, excitation_scenario
    from ..identify.report import toml_text
    from ..outputs.atomic import atomic_write_text

    out = Path(args.out)
    if out.suffix != ".toml":
        raise ConfigError(f"--out {out} must be a .toml file (the scenario)")
    if out.exists() and not args.force:
        raise ConfigError(f"--out {out} exists; use --force to replace it")
    if out.exists() and not out.is_file():
        raise ConfigError(f"--out {out} is not a file")
    robot = load_robot_from(args)
    exc = design_excitation(robot, harmonics=args.harmonics, period=args.duration,
                            seed=args.seed, acceleration=args.acceleration)
    table = excitation_scenario(robot, exc, h=args.h)
    comment = (f"Identification excitation for {robot.name} (arm3dof excite --seed "
               f"{args.seed}): per joint a finite Fourier series\n(Swevers et al., IEEE "
               "T-RA 1997), coefficients [rad] optimised for the condition number of the "
               "base regressor.\nTrack it with `arm3dof run FILE.toml --controller ctc`, "
               "identify with `arm3dof identify RUN_DIR`.")
    atomic_write_text(out, toml_text(table, comment))
    print(f"condition number {exc.condition:.4g} ({robot.name}, {args.harmonics} harmonics, "
          f"period {args.duration:g} s, seed {args.seed})")
    print(f"wrote {out}")
    return 0


def add_parser(sub: argparse._SubParsersAction) -> None:
    """Both commands: ``identify`` and ``excite``."""
    from ..identify.data import DEFAULT_CUTOFF
    from ..identify.excitation import DEFAULT_ACCELERATION
    from ..identify.run import DEFAULT_MIN_SPEED

    p = sub.add_parser(
        "identify", help="identify the arm's dynamic model from a run or a recorded CSV",
        description="Fit the arm's inertial parameters and joint friction to torque data: "
                    "the regressor from Pinocchio, base parameters (QR with pivoting), "
                    "weighted least squares, then a physically consistent model. Writes "
                    "DIR/model.urdf, DIR/identified.toml and DIR/torque_fit.png.",
        epilog="DATA: a run directory (its trajectory.csv) or a CSV with columns t [s], "
               "q_<joint> [rad], v_<joint> [rad/s], u_<joint> [N·m], uniform in time.\n"
               "examples:\n  arm3dof run excite --controller ctc --out runs/excite\n"
               "  arm3dof identify runs/excite --out runs/identified",
        formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("data", metavar="DATA", help="run directory or CSV file")
    add_robot_arguments(p)
    p.add_argument("--out", metavar="DIR", help="output directory (new or empty)")
    p.add_argument("--validate", metavar="RUN_DIR", help="a second run to check the model on")
    p.add_argument("--cutoff", type=_float, default=DEFAULT_CUTOFF, metavar="HZ",
                   help=f"low-pass cut-off [Hz] (default {DEFAULT_CUTOFF:g})")
    p.add_argument("--velocity", choices=["measured", "differentiate"], default="measured",
                   help="joint speeds from the v_* columns (default) or differentiated")
    p.add_argument("--min-speed", type=_float, default=DEFAULT_MIN_SPEED, metavar="RAD_S",
                   help="leave out a joint's samples slower than this (default "
                        f"{DEFAULT_MIN_SPEED:g} rad/s: friction at low speed)")
    p.add_argument("--controller", help="which controller's rows of a trajectory.csv")
    p.set_defaults(func=cmd_identify)

    e = sub.add_parser(
        "excite", help="write an excitation scenario for identification",
        description="Optimise a per-joint Fourier series inside the joint position, speed "
                    "and acceleration limits for the condition number of the base "
                    "regressor; write it as a scenario and print the condition number.",
        epilog="example:\n  arm3dof excite --robot ur5 --out ur5-excite.toml\n"
               "  arm3dof run ur5-excite.toml --robot ur5 --controller ctc",
        formatter_class=argparse.RawDescriptionHelpFormatter)
    add_robot_arguments(e)
    e.add_argument("--out", required=True, metavar="FILE.toml", help="scenario file to write")
    e.add_argument("--seed", type=seed, default=0, help="seed of the search (default 0)")
    e.add_argument("--duration", type=_float, default=10.0, metavar="S",
                   help="period of the series and duration of the run [s] (default 10)")
    e.add_argument("--harmonics", type=positive_int, default=5,
                   help="harmonics per joint, 2 to 20 (default 5)")
    e.add_argument("--acceleration", type=_float, default=DEFAULT_ACCELERATION,
                   metavar="RAD_S2", help="bound on the joint accelerations [rad/s²] "
                                          f"(default {DEFAULT_ACCELERATION:g})")
    e.add_argument("--h", type=_float, default=0.01, help="control period [s] (default 0.01)")
    e.add_argument("--force", action="store_true", help="replace an existing --out")
    e.set_defaults(func=cmd_excite)


add_parsers = add_parser
