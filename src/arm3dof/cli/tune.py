"""``arm3dof tune``: PSO over a controller's gains (:mod:`arm3dof.studies.tuning`)."""

from __future__ import annotations

import argparse
import shlex
import sys
from pathlib import Path

from ..controllers import CONTROLLERS, get_controller
from ..outputs.rundir import claim_out_dir
from ..studies import tuning
from .common import (
    BACKENDS,
    Progress,
    add_backend_option,
    add_controller_options,
    add_mismatch_arguments,
    add_model_argument,
    add_robot_arguments,
    add_time_options,
    controller_options,
    controller_spec,
    describe_model,
    load_model_from,
    load_robot_from,
    load_scenario_from,
    nonneg_float,
    plant_overrides,
    positive_int,
    seed,
    warn_unused_options,
)
from .tables import metrics_table

__all__ = ["add_parser"]


def _statistic(text: str) -> str | float:
    if text == "mean":
        return text
    try:
        q = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected 'mean' or a quantile in [0, 1], got {text!r}") from None
    if not 0.0 <= q <= 1.0:
        raise argparse.ArgumentTypeError(f"expected 'mean' or a quantile in [0, 1], got {q}")
    return q


def _objectives(text: str) -> tuple[str, ...]:
    from ..studies.objectives import OBJECTIVES

    names = tuple(x.strip() for x in text.split(",") if x.strip())
    lookup = {k.lower(): k for k in OBJECTIVES}
    out = tuple(lookup.get(n.lower(), n) for n in names)
    bad = [n for n in out if n not in OBJECTIVES]
    if bad or "J" not in out or len(set(out)) != len(out):
        raise argparse.ArgumentTypeError(
            f"expected J and any of {', '.join(k for k in OBJECTIVES if k != 'J')}, "
            f"comma-separated, each once; got {text!r}")
    return out


def cmd_tune(args: argparse.Namespace) -> int:
    robot = load_robot_from(args)
    scenario = load_scenario_from(args, args.scenario)
    cls = get_controller(args.controller)
    warn_unused_options(args, [cls])
    # robust plants are drawn by plan_tuning once the work is bounded (one check)
    plan = tuning.plan_tuning(
        robot, scenario, cls, swarm=args.swarm, iters=args.iters, seed=args.seed,
        bounds=args.bounds, w=args.w, threads=args.threads, backend=args.backend,
        samples=args.samples if args.robust else 0, statistic=args.statistic,
        plant=plant_overrides(args),
        objectives=args.objectives, certified=args.certified,
        model=load_model_from(args, robot), **controller_options(args))
    if args.resume is not None:
        tuning.check_resume(plan, Path(args.resume))
        out, lock = claim_out_dir(args.resume, "", resume=True)
    else:
        out, lock = claim_out_dir(args.out, f"tune-{cls.name}-{plan.setup.scenario.name}",
                                  args.force)
    with lock:
        return _tune(args, plan, out)


def _tune(args: argparse.Namespace, plan: tuning.TuningPlan, out: Path) -> int:
    cls = plan.cls
    cfg = plan.config
    sc = plan.setup
    print(f"tuning {cls.display_name()} on {sc.scenario.name}: {sc.describe()}",
          file=sys.stderr)
    if args.robust:
        print(f"robust: each particle on {args.samples} sampled plants (arm3dof.studies."
              f"sweep's distributions), cost = {args.statistic} of their J", file=sys.stderr)
    print(f"swarm {cfg.swarm}, {cfg.iters} iterations, seed {cfg.seed}, w = {cfg.w:g}: "
          f"{plan.evaluations} simulations ({BACKENDS[plan.backend]}) -> {out}/",
          file=sys.stderr)
    if plan.model is not None:
        print(describe_model(sc.robot, plan.model), file=sys.stderr)
    plan.prepare()  # the native loop's compile (once per machine) before the first estimate
    bar = Progress(cfg.iters)
    try:
        run = tuning.run_tuning(plan, out, resume=args.resume is not None,
                                on_iteration=bar.update, command=["arm3dof", *args.argv],
                                report=args.report, plots=args.plots)
    except KeyboardInterrupt:
        bar.close()
        if (out / "gains.toml").exists():
            print(f"arm3dof: interrupted; best gains so far in {out / 'gains.toml'}; "
                  f"resume with --resume {out}", file=sys.stderr)
        else:
            print("arm3dof: interrupted before the first iteration finished", file=sys.stderr)
        return 130
    bar.close()
    result = run.result
    best = f"best J = {result.cost:.6g}" if not cfg.certified else (
        f"best penalised J = {result.cost:.6g}")
    print(f"\n{best} after {result.iterations} iterations "
          f"({result.evaluations} simulations in {result.elapsed:.2f} s)")
    if run.front is not None:
        f = run.front
        knee = ", ".join(f"{n} = {v:.6g}" for n, v in zip(f.names, f.values[f.knee],
                                                          strict=True))
        print(f"Pareto front of {' / '.join(f.names)}: {f.values.shape[0]} non-dominated of "
              f"{f.evaluated.shape[0]} evaluated points (pareto.csv, pareto.png); gains.toml "
              f"is the knee, point {f.knee + 1} of {f.values.shape[0]} by J: {knee}")
    if run.violation is not None:
        print("certified: the gains are inside the necessary and sufficient super-twisting "
              "region at every joint, for the perturbations their own run produced"
              if run.violation == 0 else
              f"arm3dof: warning: no particle was certified; these gains are the least "
              f"outside the region (violation {run.violation:.3g})", file=sys.stdout)
    print("gains:")
    for g, v in result.gains.items():
        print(f"  {g:<4} = [{', '.join(f'{x:.4f}' for x in v)}]")
    if run.on_bounds:
        where = ", ".join(tuning.bound_words(plan, run.on_bounds))
        print(f"arm3dof: warning: the gains written sit on the search box: {where}; the optimum "
              "may lie outside it (widen it with --bounds FILE)", file=sys.stderr)
    print("\ntuned:")
    print(metrics_table(run.tuned))
    if run.published is not None:
        print(f"\nwith the {run.preset_label}'s gains:")
        print(metrics_table(run.published))
    elif run.default_cost is not None:
        print(f"\ndefault gains: J = {run.default_cost:.6g} (w = {cfg.w:g}), tuned: "
              f"{best} (no published preset for {cls.name} on {sc.robot.name})")
    again = " ".join(shlex.quote(str(a)) for a in (
        args.scenario, "--controller", cls.source, *_robot_argv(args.argv), "--gains",
        out / "gains.toml"))
    print(f"\nwrote {out}/\n  gains.toml (use: arm3dof run {again}), "
          + ", ".join(run.files[1:]))
    if not (args.plots or args.report):
        over = (f"the {run.preset_label} gains'" if run.published is not None
                else "the default gains'"
                if run.default_cost is not None else "")
        print("  (--plots also draws the convergence" + (
            f" and the tuned response over {over})" if over else " and the tuned response)"))
    return 0


#: the options that choose the robot and the time grid, repeated in the suggested ``run``
_ROBOT_OPTIONS = ("--robot", "--urdf", "--joints", "--package-dir", "--lock-joints", "--h",
                  "--duration", "--substeps")


def _robot_argv(argv: list[str]) -> list[str]:
    """The robot and time options of ``argv`` (``--robot ur5``, ``--h=0.005``, ...), in
    order."""
    out: list[str] = []
    for i, a in enumerate(argv):
        if a in _ROBOT_OPTIONS and i + 1 < len(argv):
            out += [a, argv[i + 1]]
        elif a.startswith(tuple(f"{o}=" for o in _ROBOT_OPTIONS)):
            out.append(a)
    return out


def add_parser(sub: argparse._SubParsersAction) -> None:
    """Add ``tune`` to the command's subparsers."""
    from ..scenarios import available_scenarios

    iters = ", ".join(f"{n} {c.iterations}" for n, c in CONTROLLERS.items())
    weights = ", ".join(f"{n} {c.cost_weight:g}" for n, c in CONTROLLERS.items())
    p = sub.add_parser(
        "tune", help="tune a controller's gains by particle swarm optimisation (PSO)",
        description="Minimise the cost J (4.25) of a scenario over a controller's gains with "
                    "particle swarm optimisation; writes gains.toml, history.csv, "
                    "metrics.json and a checkpoint as it goes (--resume continues "
                    "an interrupted run); --plots adds the figures, --report a report.",
        epilog="examples:\n  arm3dof tune stsmc\n  arm3dof tune smc --robot ur5 --swarm 20 "
               "--iters 10\n  arm3dof tune stsmc --robust --samples 8 --statistic 0.9",
        formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("controller", metavar="CONTROLLER", type=controller_spec,
                   help=f"{', '.join(CONTROLLERS)}, or FILE.py:ClassName")
    p.add_argument("--scenario", default="step",
                   help=f"scenario to tune on: {', '.join(available_scenarios())} or a TOML "
                        "file (default step)")
    add_robot_arguments(p)
    p.add_argument("--swarm", type=positive_int, default=50, help="particles (default 50)")
    p.add_argument("--iters", type=int, help=f"iterations (default {iters})")
    p.add_argument("--seed", type=seed, default=0, help="seed of the swarm (default 0)")
    p.add_argument("--bounds", type=Path, metavar="FILE",
                   help="TOML with lower = [...] and upper = [...] (default: the thesis's on "
                        "its arm, else 0.2-5 × the law's defaults)")
    p.add_argument("--w", type=nonneg_float, help=f"torque weight of J (default {weights})")
    p.add_argument("--threads", type=positive_int,
                   help="threads (default: the cores this process may use)")
    add_backend_option(p)
    add_model_argument(p)
    p.add_argument("--out", type=Path, help="output directory (default: a new runs/...)")
    p.add_argument("--force", action="store_true", help="write into an existing --out")
    p.add_argument("--resume", type=Path, metavar="DIR", help="resume the run in DIR")
    p.add_argument("--plots", action="store_true",
                   help="also write convergence.png and the tuned gains' figures over the "
                        "thesis gains' (the default gains' off the thesis's presets; "
                        "positions.png, ...; about 3 s of plotting)")
    p.add_argument("--report", action="store_true",
                   help="also write report.html (with the figures of --plots)")
    p.add_argument("--robust", action="store_true",
                   help="optimise J over sampled plants (payload, masses, friction)")
    p.add_argument("--samples", type=positive_int, default=8,
                   help="plants per particle (--robust; default 8)")
    p.add_argument("--statistic", type=_statistic, default="mean", metavar="mean|Q",
                   help="the mean (default) or a quantile Q in [0, 1] of the plants' J")
    p.add_argument("--objectives", type=_objectives, default=("J",), metavar="J,tv,peak",
                   help="archive these objectives of every evaluated point and write their "
                        "Pareto front (pareto.csv, pareto.png); gains.toml is the knee "
                        "(default J alone)")
    p.add_argument("--certified", action="store_true",
                   help="keep the swarm inside the certified super-twisting region (a "
                        "penalty; see `arm3dof certify`)")
    add_time_options(p)
    add_controller_options(p)
    add_mismatch_arguments(p)
    p.set_defaults(func=cmd_tune)
