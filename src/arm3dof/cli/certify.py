"""``arm3dof certify``: check a super-twisting (or SMC) law's gains against the published
stability conditions (:mod:`arm3dof.studies.certify`)."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from ..controllers import CONTROLLERS, get_controller
from ..controllers.gains import gains_origin
from ..outputs.atomic import atomic_write_json
from ..outputs.rundir import Staging, choose_out_dir
from ..presets import preset_for
from ..studies.certify import Certificate, CertificatePlan, Verdict, plan_certificate
from .common import (
    add_controller_options,
    add_engine_arguments,
    add_model_argument,
    add_robot_arguments,
    add_time_options,
    controller_options,
    controller_spec,
    describe_model,
    load_model_from,
    load_robot_from,
    load_scenario_from,
    seed,
    with_engine,
)

__all__ = ["add_parser", "certificate_table", "certify_manifest"]


def _cell(v: Verdict) -> str:
    if v.inside:
        return f"in, {100 * v.margin:+.0f} %"
    return f"out, ×{1 / (1 + v.margin):.2g}" if v.margin > -1 else "out"


def certificate_table(cert: Certificate) -> str:
    """The per-joint verdicts as plain text: ``in, +m %`` (the gains tolerate a bound m %
    larger than L) or ``out, ×f`` (L is f times what the gains tolerate)."""
    from ..theory.supertwisting import CONDITIONS

    short = {c.key: c.short for c in CONDITIONS} | {"reaching": "reaching b η > |φ|"}
    names = list(cert.joints[0].gains)
    conds = [v.condition for v in cert.joints[0].verdicts]
    jw = max(8, *(len(j.joint) for j in cert.joints))
    unit = "rad/s³" if cert.kind == "super-twisting" else "rad/s²"
    head = (f"{'joint':<{jw}} " + " ".join(f"{n:>8}" for n in names)
            + f" {f'L [{unit}] (q99)':>20} {'b [1/(kg·m²)]':>14}  "
            + "  ".join(f"{short[c]:<17}" for c in conds))
    head = head.rstrip()
    lines = [head, "-" * len(head)]
    for j in cert.joints:
        lines.append(f"{j.joint:<{jw}} " + " ".join(f"{j.gains[n]:>8.4g}" for n in names)
                     + f" {f'{j.bound:.3g} ({j.bound_q99:.3g})':>20}"
                     + f" {f'{j.b_min:.3g}-{j.b_max:.3g}':>14}  "
                     + "  ".join(f"{_cell(v):<17}" for v in j.verdicts).rstrip())
    return "\n".join(lines)


def certify_manifest(plan: CertificatePlan, command: Sequence[str]) -> dict[str, Any]:
    """``manifest.json`` of a certificate directory: what was certified, and the marker that
    says arm3dof wrote the directory (so ``--force`` may replace it)."""
    from ..identify.controller_model import model_record
    from ..outputs.manifest import SCHEMA, controller_record
    from ..version import __version__

    robot, sc = plan.robot, plan.setup.scenario
    return {"schema": SCHEMA, "kind": "certify", "arm3dof": __version__,
            "command": list(command),
            "robot": {"name": robot.name, "urdf": str(robot.urdf_path),
                      "joints": list(robot.joint_names)},
            "scenario": {"name": sc.name, "duration": sc.duration, "h": sc.h,
                         "seed": sc.seed},
            "controllers": {plan.controller.name: controller_record(
                plan.controller, plan.table, plan.options)},
            "certify": {"runs": plan.runs, "seed": plan.seed},
            **({} if plan.model is None else {"model": model_record(robot, plan.model)})}


def cmd_certify(args: argparse.Namespace) -> int:
    robot = load_robot_from(args)
    scenario = with_engine(load_scenario_from(args, args.scenario), args)
    cls = get_controller(args.controller)
    out = choose_out_dir(args.out, f"certify-{cls.name}-{scenario.name}", args.force)
    plan = plan_certificate(robot, scenario, cls, args.gains, samples=args.samples,
                            seed=args.seed, options=controller_options(args),
                            model=load_model_from(args, robot))
    if plan.model is not None:
        print(describe_model(robot, plan.model), file=sys.stderr)
    print(f"certifying {cls.display_name()} ({gains_origin(cls, robot, args.gains)}) on "
          f"{scenario.name}: {plan.runs} runs …", file=sys.stderr, flush=True)
    cert = plan.run()
    others = {}
    preset = preset_for(robot)
    published = None if preset is None else preset.gains(cls.name)
    if published is not None and args.gains is not None:
        others[f"the {preset.label}'s gains"] = {  # type: ignore[union-attr]
            k: list(map(float, v if isinstance(v, list) else [v])) for k, v in published.items()}
    with Staging(out) as stage:
        files = [atomic_write_json(stage.dir / "certificate.json", cert.as_dict()).name,
                 atomic_write_json(stage.dir / "manifest.json",
                                   certify_manifest(plan, getattr(args, "argv", ()))).name]
        from ..viz.certificate import write_certificate_figures

        files += [p.name for p in write_certificate_figures(cert, stage.dir, others)]
        final = stage.commit()
    kind = ("super-twisting conditions" if cert.kind == "super-twisting"
            else "the reaching condition")
    print(f"certificate of {cls.display_name()} on {cert.scenario} ({cert.robot}): {kind}, "
          f"{cert.runs} runs" + (f", {cert.diverged} diverged" if cert.diverged else ""))
    print(cert.method)
    print()
    print(certificate_table(cert))
    ranged = [j for j in cert.joints if j.gain_range]
    if ranged:
        print("\nthe law adapts its gains; checked at the smallest values over the runs, "
              "which ranged:")
        for j in ranged:
            print(f"  {j.joint}: " + ", ".join(f"{g} {lo:.4g}–{hi:.4g}"
                                                for g, (lo, hi) in j.gain_range.items()))
    inside = [j.joint for j in cert.joints if j.verdicts[0].inside]
    print()
    print("in, +m %: the gains tolerate a bound m % above L; out, ×f: L is f times what they "
          "tolerate")
    print(f"{cert.joints[0].verdicts[0].name}: {len(inside)} of {len(cert.joints)} joints "
          "inside" + (f" ({', '.join(inside)})" if inside else "") + " — an empirical "
          "certificate: L was estimated from these runs, not bounded for every motion.")
    print(f"\nwrote {final}/\n  " + ", ".join(files))
    return 0


def add_parser(sub: argparse._SubParsersAction) -> None:
    """Add ``certify`` to the command's subparsers."""
    laws = [n for n, c in CONTROLLERS.items() if c.theory.kind is not None]
    p = sub.add_parser(
        "certify", help="check a sliding-mode law's gains against the stability theory",
        description="Estimate, per joint, the bound L on the derivative of the perturbation "
                    "the sliding dynamics see (nominal plant and sampled plants), and check "
                    "the gains against the super-twisting conditions of Seeber & Horn "
                    "(necessary and sufficient, VSS 2018), Moreno & Osorio (the best "
                    "quadratic Lyapunov function), Levant (1993) and Levant's setting (or "
                    "SMC's reaching condition), for the gains the law declares. Writes "
                    "certificate.json, manifest.json and a k1–k2 plot per joint.",
        epilog="examples:\n  arm3dof certify stsmc\n"
               "  arm3dof certify stsmc --gains runs/tune-stsmc-step-…/gains.toml\n"
               "  arm3dof certify smc --scenario disturbance --samples 16",
        formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("controller", metavar="CONTROLLER", type=controller_spec,
                   help=f"a law with a condition to check: {', '.join(laws)}, or "
                        "FILE.py:ClassName")
    p.add_argument("--scenario", default="step", help="the scenario (default step)")
    add_robot_arguments(p)
    p.add_argument("--gains", default=None, metavar="FILE|thesis",
                   help="the gains to check (default: the thesis's preset on its arm, else "
                        "the law's defaults)")
    p.add_argument("--samples", type=int, default=8,
                   help="sampled plants besides the nominal one (default 8)")
    p.add_argument("--seed", type=seed, default=0, help="seed of the draws (default 0)")
    p.add_argument("--out", type=Path, help="output directory (default: a new runs/...)")
    p.add_argument("--force", action="store_true", help="write into an existing --out")
    add_time_options(p)
    add_controller_options(p)
    add_engine_arguments(p)
    add_model_argument(p)
    p.set_defaults(func=cmd_certify)
