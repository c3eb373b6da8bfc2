"""``arm3dof robots`` and ``arm3dof controllers``: what ``--robot`` and ``--controller``
accept."""

from __future__ import annotations

import argparse

__all__ = ["add_parsers"]


def cmd_robots(args: argparse.Namespace) -> int:
    from ..exceptions import Arm3dofError
    from ..robots import BUNDLED_ROBOTS, available_robots, load_robot

    print(f"{'name':<18} {'joints':>6}  source")
    for name in available_robots():
        try:
            r = load_robot(name)
            n = str(r.nv)
            src = "bundled" if name in BUNDLED_ROBOTS else "example-robot-data"
            if r.locked_joints:
                src += f" (locked by default: {', '.join(r.locked_joints)})"
        except Arm3dofError as exc:
            n, src = "?", f"unavailable: {exc}"
        print(f"{name:<18} {n:>6}  {src}")
    return 0


def cmd_controllers(args: argparse.Namespace) -> int:
    from ..controllers import CONTROLLERS, get_controller
    from ..presets import available_presets, get_preset

    for spec in args.load or ():
        get_controller(spec)
    for name, cls in CONTROLLERS.items():
        doc = (cls.__doc__ or "").strip().splitlines()
        print(f"{name:<12} {cls.summary or (doc[0] if doc else '')}")
        gains = ", ".join(f"{g} ({cls.gain_doc.get(g, '')})" if cls.gain_doc.get(g) else g
                          for g in cls.gain_names)
        print(f"{'':<12} gains: {gains}")
        opts = ", ".join(sorted(cls.options)) or "none"
        presets = ", ".join(p for p in available_presets()
                            if get_preset(p).gains(name) is not None) or "none"
        print(f"{'':<12} options: {opts} · w = {cls.cost_weight:g} · PSO iterations "
              f"{cls.iterations} · presets: {presets}"
              + (f" · from {cls.source}" if cls.source != name else ""))
    return 0


def add_parsers(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("robots", help="list the robots --robot accepts",
                       description="List the bundled and example-robot-data robots, with "
                                   "their joint counts.",
                       epilog="examples:\n  arm3dof robots\n  arm3dof run step --robot panda",
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    p.set_defaults(func=cmd_robots)
    p = sub.add_parser(
        "controllers", help="list the controllers --controller accepts",
        description="List the registered controllers (built-in, installed plug-ins of the "
                    "entry-point group arm3dof.controllers, and files given with --load): "
                    "their gains with units, options, cost weight and PSO iterations.",
        epilog="examples:\n  arm3dof controllers\n"
               "  arm3dof controllers --load examples/controllers/pd_gravity.py:PDGravity",
        formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--load", action="append", metavar="FILE.py:Class",
                   help="also load this controller file (repeatable)")
    p.set_defaults(func=cmd_controllers)
