"""``arm3dof run`` and ``arm3dof compare``: simulate a scenario with controllers, print the
metrics, write the run directory (:func:`arm3dof.studies.experiment.write_run`)."""

from __future__ import annotations

import argparse
import atexit
import gc
import sys
import time
from pathlib import Path
from typing import TYPE_CHECKING

from ..controllers import CONTROLLERS, DEFAULT_CONTROLLER
from .common import (
    add_backend_option,
    add_controller_options,
    add_mismatch_arguments,
    add_model_argument,
    add_robot_arguments,
    add_time_options,
    controller_classes,
    controller_list,
    controller_options,
    describe_model,
    load_model_from,
    load_robot_from,
    load_scenario_from,
    plant_overrides,
    playback_speed,
    reported_controllers,
    seed,
    warn_unused_options,
)

if TYPE_CHECKING:
    from ..studies.experiment import Experiment

__all__ = ["add_parsers"]


_FREEZE_REGISTERED = False


def _freeze_at_exit() -> None:
    """At the interpreter's exit, the garbage collector's passes over every object left
    (the modules, the run's results and scene) cost about 0.07 s of CPU: frozen by an
    exit handler (:func:`gc.freeze`), they are left to the process's end. Nothing is lost:
    the run's files are closed when written, the streams flushed at exit as before."""
    global _FREEZE_REGISTERED
    if not _FREEZE_REGISTERED:
        atexit.register(gc.freeze)
        _FREEZE_REGISTERED = True


def _run(args: argparse.Namespace, compare: bool) -> int:
    _freeze_at_exit()
    # the library's heavy parts load when a command runs, not when its parser is built
    from ..controllers.gains import gains_origin
    from ..outputs.rundir import claim_out_dir
    from ..scenarios import resolve_scenario
    from ..studies import experiment
    from .tables import metrics_table, oscillation_table, reported_comparison

    robot = load_robot_from(args)
    model = load_model_from(args, robot)
    scenario = load_scenario_from(args, args.scenario)
    classes = controller_classes(args.controllers)
    warn_unused_options(args, classes)
    setup = resolve_scenario(robot, scenario, plant_overrides(args))
    sc = setup.scenario
    names = [sc.name, *([] if sc.open_loop else [c.name for c in classes])]
    out, lock = claim_out_dir(args.out, "-".join(names), args.force)
    with lock:  # a second command writing the same --out is refused before it simulates
        t0 = time.perf_counter()
        exp = experiment.run_experiment(
            robot, setup, classes, gains=args.gains, threads=args.threads,
            on_divergence="mark", backend=args.backend, sil=args.sil,
            model=model, **controller_options(args))
        elapsed = time.perf_counter() - t0
        files = experiment.write_run(exp, out, kind="compare" if compare else "run",
                                     scene=args.viz in ("html", "live"), report=args.report,
                                     command=["arm3dof", *args.argv], speed=args.speed)
    print(f"{sc.name}: {setup.describe()}")
    print(f"robot {robot.name} ({robot.nv} joints) · h = {sc.h:g} s, RK4 × {sc.substeps} · "
          f"simulated in {elapsed:.2f} s")
    if (line := describe_model(robot, model)) is not None:
        print(line)
    if not sc.open_loop:
        origins = {name: gains_origin(cls, robot, args.gains)
                   for name, cls in exp.controllers.items()}
        print("gains: " + "; ".join(f"{exp.controllers[n].display_name()} {o}"
                                    for n, o in origins.items()))
        if any(o.startswith("defaults") for o in origins.values()):
            print("  (defaults are starting points: `arm3dof tune CONTROLLER` finds better "
                  "ones)")
    if not sc.open_loop and _multi_step(exp):
        print("step figures: the last set-point change (times from its start)")
    print()
    print(metrics_table(exp))
    osc = oscillation_table(exp)
    if osc is not None:
        print()
        print(osc)
    preset = setup.reported_by
    reported = {n: r["metrics"] for n in exp.controllers
                if preset is not None and (r := preset.reported(n, sc.name)) is not None}
    if preset is not None and reported:
        if compare:
            print()
            print(f"beside the {preset.label}'s reported figures:")
            print(reported_comparison(exp, reported, preset.label))
        else:
            parts = [f"{exp.controllers[n].display_name()} " + " / ".join(
                f"{x:.4f}" for x in r["settling_time"]) for n, r in reported.items()]
            print(f"the {preset.label} reports settling times [s]: {'; '.join(parts)} "
                  f"(`arm3dof compare {sc.name}` sets all figures side by side; "
                  "docs/reproduction.md explains the differences)")
    out = files[0].parent
    print()
    print(f"wrote {out}/")
    print("  " + ", ".join(p.name for p in files))
    if args.report:
        print(f"open the report: {(out / 'report.html').resolve().as_uri()}")
    elif args.viz in ("html", "live"):
        print(f"open the 3-D animation: {(out / 'scene.html').resolve().as_uri()}")
    diverged = {n: float(r.diverged_at[0]) for n, r in exp.results.items() if r.diverged[0]}
    if args.viz == "live":
        _serve_live(exp, args.speed, args.host)
    if diverged:
        which = ", ".join(f"{exp.controllers[n].display_name()} diverged at t = {t:g} s"
                          for n, t in diverged.items())
        causes = [c for n in diverged if (c := exp.results[n].divergence_cause)]
        hint = ("; ".join(causes) if causes else
                f"try smaller gains, a smaller --h (now {sc.h:g} s) or more --substeps (now "
                f"{sc.substeps})")
        print(f"arm3dof: error: {which} (non-finite state or |v| > 1000 rad/s; what was "
              f"simulated until then is in {out}, NaN after it); {hint}", file=sys.stderr)
        return 4
    return 0


def _serve_live(exp: Experiment, speed: float | None,
                host: str = "127.0.0.1") -> None:
    """Play the run on meshcat's own server until Ctrl-C (the run directory is written)."""
    from ..studies import experiment
    from ..viz.scene.controls import DEFAULT_SPEED
    from ..viz.scene.live import serve_scene

    first = next(iter(exp.results.values()))
    live = serve_scene(exp.robot, first.t, experiment.scene_tracks(exp), q_ref=first.q_ref,
                       title=experiment.scene_title(exp),
                       speed=DEFAULT_SPEED if speed is None else speed, host=host)
    print(f"live 3-D scene at {live.url} (meshcat's viewer, looping); Ctrl-C stops it")
    sys.stdout.flush()
    print(f"live scene stopped ({live.wait()})")


def _multi_step(exp: Experiment) -> bool:
    res = next(iter(exp.results.values()))
    return bool((res.v_ref == 0).all() and (res.q_ref != res.q_ref[0]).any())


def _add_run_options(p: argparse.ArgumentParser) -> None:
    from ..scenarios import available_scenarios

    p.add_argument("scenario", help=f"{', '.join(available_scenarios())}, or a TOML file")
    add_robot_arguments(p)
    p.add_argument("--gains", action="append", default=None, metavar="FILE|DIR|thesis",
                   help="gains TOML, a tune directory (its gains.toml) or the preset "
                        "'thesis'; repeatable: each controller takes the first that has a "
                        "table for it, the others their default (the thesis's preset on its "
                        "arm where a law has one, else the law's defaults from the mass "
                        "matrix)")
    p.add_argument("--out", type=Path, help="output directory (default: a new runs/...)")
    p.add_argument("--force", action="store_true", help="write into an existing --out")
    p.add_argument("--viz", choices=("html", "live", "none"), default="none",
                   help="html: write scene.html, the 3-D animation; live: that, and play it on "
                        "meshcat's own server until Ctrl-C (default none)")
    p.add_argument("--speed", type=playback_speed, default=None, metavar="S",
                   help="initial playback speed of the 3-D scene, in (0, 10], 1 = real time "
                        "(default 0.25: slow enough to follow a transient)")
    p.add_argument("--host", default="127.0.0.1", metavar="ADDR",
                   help="address the --viz live viewer listens on (default 127.0.0.1: this "
                        "machine only; 0.0.0.0: every interface, with a warning)")
    add_time_options(p)
    p.add_argument("--seed", type=seed, default=0, help="seed of the disturbance noise")
    add_controller_options(p)
    p.add_argument("--threads", type=int, default=1,
                   help="Pinocchio threads of the NumPy path (default 1)")
    add_backend_option(p)
    add_model_argument(p)
    p.add_argument("--sil", type=Path, metavar="DIR",
                   help="software in the loop: the controller exported in DIR (arm3dof "
                        "export) runs in place of the law")
    p.add_argument("--report", action="store_true",
                   help="also write report.html (tables, plots, configuration; the 3-D scene "
                        "with --viz html)")
    add_mismatch_arguments(p)


def _controllers_help(default: str) -> str:
    return (f"controllers, comma-separated: {', '.join(CONTROLLERS)}, all, or "
            f"FILE.py:ClassName for your own (default {default})")


def add_parsers(sub: argparse._SubParsersAction) -> None:
    """Add ``run`` and ``compare`` to the command's subparsers."""
    p = sub.add_parser(
        "run", help="simulate a scenario and write its results",
        description="Simulate a scenario with one or more controllers, print the metrics and "
                    "write trajectory.csv, metrics.json, manifest.json and the plots (and "
                    "scene.html, report.html on request) into a new run directory.",
        epilog="examples:\n  arm3dof run step --viz html\n"
               "  arm3dof run disturbance --controller all --robot ur5\n"
               "  arm3dof run step --controller examples/controllers/pd_gravity.py:PDGravity",
        formatter_class=argparse.RawDescriptionHelpFormatter)
    _add_run_options(p)
    p.add_argument("--controller", "--controllers", dest="controllers", type=controller_list,
                   default=[DEFAULT_CONTROLLER], metavar="NAME[,NAME]",
                   help=_controllers_help(DEFAULT_CONTROLLER))
    p.set_defaults(func=lambda args: _run(args, compare=False))

    reported = ",".join(reported_controllers())
    p = sub.add_parser(
        "compare", help="run several controllers side by side, beside the thesis's figures",
        description="Run controllers on one scenario side by side; on the thesis's step on "
                    "its arm, the thesis's Tables 5.3–5.15 are printed beside the results.",
        epilog="examples:\n  arm3dof compare step\n  arm3dof compare step --controllers all\n"
               "  arm3dof compare disturbance --robot panda --report",
        formatter_class=argparse.RawDescriptionHelpFormatter)
    _add_run_options(p)
    p.add_argument("--controllers", "--controller", dest="controllers", type=controller_list,
                   default=reported_controllers(), metavar="NAME[,NAME]",
                   help=_controllers_help(reported))
    p.set_defaults(func=lambda args: _run(args, compare=True))
