"""What the commands share: argument types, the robot/scenario/controller/option arguments
(built from the registries), and the progress line. Only the CLI prints."""

from __future__ import annotations

import argparse
import difflib
import math
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from ..controllers import CONTROLLERS, Controller, get_controller
from ..controllers.options import (
    add_option_arguments,
    choice,
    options_from_namespace,
    unused_options,
)
from ..exceptions import ConfigError

__all__ = [
    "Progress",
    "add_controller_options",
    "add_engine_arguments",
    "add_mismatch_arguments",
    "add_model_argument",
    "add_robot_arguments",
    "add_time_options",
    "choice",
    "controller_classes",
    "controller_list",
    "controller_options",
    "controller_spec",
    "describe_model",
    "fmt",
    "load_model_from",
    "load_robot_from",
    "load_scenario_from",
    "nonneg_float",
    "plant_overrides",
    "positive_int",
    "reported_controllers",
    "seed",
    "warn_unused_options",
    "with_engine",
]


# -- argument types -------------------------------------------------------------------------
def seed(text: str) -> int:
    """A seed: an integer in [0, 2**32)."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer >= 0, got {text!r}") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"the seed must be >= 0, got {value}")
    if value >= 2**32:
        raise argparse.ArgumentTypeError(f"the seed must be < 2**32, got {value}")
    return value


def playback_speed(text: str) -> float:
    """A playback speed of the 3-D scene: a number in (0, 10], 1 = real time."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number in (0, 10], got {text!r}") from None
    if not 0 < value <= 10:  # NaN fails too
        raise argparse.ArgumentTypeError(f"the speed must be in (0, 10] (1 = real time), "
                                         f"got {text}")
    return value


def positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer >= 1, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected an integer >= 1, got {value}")
    return value


def nonneg_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not (math.isfinite(value) and value >= 0):
        raise argparse.ArgumentTypeError(f"expected a finite number >= 0, got {text!r}")
    return value


def _positive_float(text: str) -> float:
    value = nonneg_float(text)
    if not value > 0:
        raise argparse.ArgumentTypeError(f"expected a number > 0, got {text!r}")
    return value


def _inertia(text: str) -> float | tuple[float, ...]:
    try:
        values = tuple(float(x) for x in text.split(",") if x.strip())
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected 1, 3 or 9 comma-separated numbers [kg·m²], got {text!r}") from None
    if len(values) == 1:
        return values[0]
    if len(values) in (3, 9):
        return values
    raise argparse.ArgumentTypeError(
        f"expected 1 (isotropic), 3 (principal moments) or 9 (3×3 matrix) values, "
        f"got {len(values)}")


def _is_file_spec(text: str) -> bool:
    return ":" in text


def controller_spec(text: str) -> str:
    """One controller: a registered name (case-insensitive) or ``FILE.py:Class`` (loaded by
    the command, so a broken file is an input error, not a usage one)."""
    name = text.strip()
    if _is_file_spec(name):
        return name
    try:
        return get_controller(name).name
    except ConfigError:
        allowed = list(CONTROLLERS)
        close = difflib.get_close_matches(name.lower(), allowed, n=1)
        hint = f"; did you mean {close[0]!r}?" if close else ""
        raise argparse.ArgumentTypeError(
            f"invalid choice: {name!r} (choose from {', '.join(allowed)}, or "
            f"FILE.py:ClassName){hint}") from None


def controller_list(text: str) -> list[str]:
    """``A,B,...``: controller specs (:func:`controller_spec`), or ``all``."""
    names = [c.strip() for c in text.split(",") if c.strip()]
    if not names:
        raise argparse.ArgumentTypeError("expected controller names, e.g. pid,smc,stsmc")
    if [n.lower() for n in names] == ["all"]:
        return ["all"]
    out = [controller_spec(n) for n in names]
    if len(set(out)) != len(out):
        raise argparse.ArgumentTypeError(f"controllers repeated: {text!r}")
    return out


def controller_classes(specs: Sequence[str]) -> list[type[Controller]]:
    """The classes of ``specs`` (``["all"]``: every registered controller)."""
    if list(specs) == ["all"]:
        return list(CONTROLLERS.values())
    classes = [get_controller(s) for s in specs]
    names = [c.name for c in classes]
    if len(set(names)) != len(names):
        raise ConfigError(f"controllers repeated: {names}")
    return classes


def fmt(x: float | None, digits: int = 4) -> str:
    """A number for a table; NaN (or None) as an em dash."""
    if x is None or x != x:  # NaN
        return "—"
    return f"{x:.{digits}f}"


# -- argument groups --------------------------------------------------------------------------
def add_robot_arguments(p: argparse.ArgumentParser) -> None:
    from ..robots.catalog import available_robots

    g = p.add_mutually_exclusive_group()
    g.add_argument("--robot", default="arm3dof", metavar="NAME",
                   help="bundled or example-robot-data robot: "
                        f"{', '.join(available_robots())} (default arm3dof)")
    g.add_argument("--urdf", type=Path, help="path to a URDF file (meshes: see --package-dir)")
    p.add_argument("--joints", metavar="A,B,C",
                   help="drive only these joints (the others are locked at neutral)")
    p.add_argument("--package-dir", action="append", type=Path, metavar="DIR",
                   help="directory for package://NAME mesh URIs: DIR/NAME or DIR named NAME "
                        "(repeatable); meshes outside the allowed directories are refused")
    p.add_argument("--lock-joints", metavar="A,B",
                   help="joints to lock at neutral (default: the robot's, e.g. Panda fingers)")


def load_robot_from(args: argparse.Namespace):
    """The robot named by ``--robot`` (any case) or ``--urdf``, with the joint options."""
    from ..robots import available_robots, load_robot

    lock = joints = None
    if getattr(args, "lock_joints", None) is not None:
        lock = [j for j in args.lock_joints.split(",") if j]
    if getattr(args, "joints", None) is not None:
        joints = [j for j in args.joints.split(",") if j]
    dirs = args.package_dir or ()
    if getattr(args, "urdf", None):
        return load_robot(urdf=args.urdf, package_dirs=dirs, lock_joints=lock, joints=joints)
    name = {n.lower(): n for n in available_robots()}.get(args.robot.lower(), args.robot)
    return load_robot(name, package_dirs=dirs, lock_joints=lock, joints=joints)


def add_model_argument(p: argparse.ArgumentParser) -> None:
    """``--model URDF``: the controllers' model (e.g. ``arm3dof identify``'s model.urdf)."""
    p.add_argument("--model", type=Path, metavar="URDF",
                   help="the controllers' model: their feed-forward, computed torque, "
                        "prediction and default gains come from this URDF (e.g. the "
                        "model.urdf of `arm3dof identify`), the plant stays the robot with "
                        "its plant changes; its joints must be the robot's")


def load_model_from(args: argparse.Namespace, robot: Any):
    """The controllers' model of ``--model`` (the robot itself without it); a model whose
    joints differ from the robot's is refused, naming them."""
    from ..identify.controller_model import controller_model

    return controller_model(robot, getattr(args, "model", None))


def describe_model(robot: Any, model: Any) -> str | None:
    """The summary line of a ``--model`` (None without one)."""
    if model is robot:
        return None
    return f"controllers' model: {model.urdf_path} (the plant stays {robot.name})"


#: ``--backend`` choices and how a command's summary line names them
BACKENDS = {"auto": "native closed loop where it can run, else NumPy",
            "native": "native closed loop", "numpy": "NumPy path"}


def add_backend_option(p: argparse.ArgumentParser) -> None:
    """``--backend``: the native closed loop or the NumPy reference path."""
    p.add_argument("--backend", choices=tuple(BACKENDS), default="auto",
                   help="native: the whole closed loop as generated C (compiled once per arm "
                        "and law, about a second); numpy: the reference path; auto (default): "
                        "native where it can run (no actuator lag or sensor model, a law "
                        "written as control()), else NumPy")


def add_time_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--h", type=float, metavar="S",
                   help="control period [s] (scenario default, 0.01)")
    p.add_argument("--substeps", type=int, metavar="N",
                   help="RK4 steps per control period (scenario default, 1)")
    p.add_argument("--duration", type=float, metavar="S",
                   help="simulated time [s] (scenario default, 10)")


def load_scenario_from(args: argparse.Namespace, name: str):
    """The scenario ``name`` with ``--seed``, ``--h``, ``--substeps``, ``--duration``."""
    from ..scenarios import load_scenario

    return load_scenario(name, seed=args.seed).with_options(
        h=args.h, substeps=args.substeps, duration=args.duration)


def add_controller_options(p: argparse.ArgumentParser) -> None:
    """The flags of the declared controller options (``--law``, ``--switching``, ``--eps``,
    ``--torque-limit``, ``--no-anti-windup``: :class:`arm3dof.controllers.options.
    ControllerOptions`); the help says which registered laws take each."""
    add_option_arguments(p, CONTROLLERS)


def controller_options(args: argparse.Namespace) -> dict[str, Any]:
    """The controller options of parsed arguments, by name."""
    return options_from_namespace(args)


def warn_unused_options(args: argparse.Namespace, classes: Sequence[type[Controller]]) -> None:
    """Tell the user when an option they set applies to none of the controllers run."""
    for flag, who in unused_options(options_from_namespace(args), classes, CONTROLLERS):
        print(f"arm3dof: note: {flag} does not apply to "
              f"{', '.join(c.name for c in classes)} (it applies to {who})", file=sys.stderr)


def add_mismatch_arguments(parser: argparse.ArgumentParser) -> None:
    """The plant-change options (they override the scenario's ``[plant]`` table)."""
    g = parser.add_argument_group(
        "model mismatch", "the plant differs from the nominal model the controller uses "
        "(these override the scenario's [plant] table)")
    g.add_argument("--payload", type=nonneg_float, metavar="KG",
                   help="point mass at the tool frame [kg] (default 0)")
    g.add_argument("--payload-inertia", type=_inertia, metavar="I|I1,I2,I3",
                   help="the payload's rotational inertia [kg·m²]: isotropic, principal "
                        "moments, or 9 values of a 3×3 matrix (default: a point mass)")
    g.add_argument("--mass-scale", type=_positive_float, metavar="F",
                   help="multiply every link's mass and inertia by F (default 1)")
    g.add_argument("--friction-scale", type=nonneg_float, metavar="F",
                   help="multiply the friction coefficients by F (default 1)")


    add_engine_arguments(parser)


def _per_joint(text: str) -> float | tuple[float, ...]:
    values = tuple(nonneg_float(x) for x in text.split(",") if x.strip())
    if not values:
        raise argparse.ArgumentTypeError(f"expected a number >= 0 or one per joint, got "
                                         f"{text!r}")
    return values[0] if len(values) == 1 else values


#: The engine options' destinations, as ``[plant]`` keys.
_ENGINE_KEYS = ("engine", "armature", "damping", "frictionloss", "limits", "motor_lag")


def add_engine_arguments(parser: argparse.ArgumentParser) -> None:
    """The plant's engine and what MuJoCo adds (they override the ``[plant]`` table's
    ``engine`` and MuJoCo keys; docs/mujoco.md)."""
    g = parser.add_argument_group(
        "plant engine", "the physics engine of the plant; the MuJoCo plant can add what the "
        "rigid-body model leaves out (pip install \"arm3dof[mujoco]\")")
    g.add_argument("--plant", dest="engine", type=choice(("pinocchio", "mujoco")),
                   metavar="ENGINE", help="pinocchio (default) or mujoco")
    g.add_argument("--armature", type=_per_joint, metavar="A|A1,A2,..",
                   help="MuJoCo: reflected rotor inertia per joint [kg·m²]")
    g.add_argument("--damping", type=_per_joint, metavar="D|D1,D2,..",
                   help="MuJoCo: joint viscous damping [N·m·s/rad]")
    g.add_argument("--frictionloss", type=_per_joint, metavar="F|F1,F2,..",
                   help="MuJoCo: dry friction as a constraint [N·m]")
    g.add_argument("--joint-limits", dest="limits", action="store_const", const=True,
                   help="MuJoCo: the URDF's joint limits as constraints")
    g.add_argument("--motor-lag", dest="motor_lag", type=nonneg_float, metavar="S",
                   help="MuJoCo: a first-order motor lag [s]")


def plant_overrides(args: argparse.Namespace) -> dict[str, Any]:
    """The plant-change options given (for :func:`~arm3dof.scenarios.resolve_scenario`),
    the engine's among them."""
    return {k: getattr(args, k, None) for k in
            ("payload", "payload_inertia", "mass_scale", "friction_scale", *_ENGINE_KEYS)}


def with_engine(scenario: Any, args: argparse.Namespace) -> Any:
    """``scenario`` with ``--plant`` and the MuJoCo options laid over its ``[plant]`` table
    (for the commands that draw their plants, sweep and certify; checked now).

    Raises:
        ConfigError: a MuJoCo option with the Pinocchio plant, or a bad value.
    """
    from dataclasses import replace

    from ..model.mismatch import parse_plant_table

    given = {k: v for k in _ENGINE_KEYS if (v := getattr(args, k, None)) is not None}
    if not given:
        return scenario
    table = {**(scenario.data.get("plant") or {}), **given}
    parse_plant_table(table)
    return replace(scenario, data={**scenario.data, "plant": table})


# -- progress -----------------------------------------------------------------------------
class Progress:
    """One progress line on stderr: a bar, done/total, a note, elapsed time and time left.

    On a terminal the line is redrawn in place; otherwise about ten lines are printed.
    The time left is extrapolated from this process's own rate (work resumed from disk
    does not count).
    """

    def __init__(self, total: int, unit: str = "iterations") -> None:
        self.total, self.unit = max(1, int(total)), unit
        self.t0 = time.perf_counter()
        self.first: int | None = None
        self.tty = sys.stderr.isatty()

    @property
    def elapsed(self) -> float:
        """Seconds since the bar was made."""
        return time.perf_counter() - self.t0

    def update(self, done: int, best: float | None = None, note: str = "") -> None:
        if self.first is None:
            self.first = done - 1  # already done when this process started
        elapsed = self.elapsed
        fresh = done - self.first
        left = elapsed / fresh * (self.total - done) if fresh > 0 else float("nan")
        width = 30
        bar = "#" * int(width * done / self.total)
        parts = [f"[{bar:<{width}}] {done}/{self.total} {self.unit}"]
        if best is not None:
            parts.append(f"best J = {best:.6g}")
        if note:
            parts.append(note)
        parts.append(f"{elapsed:.1f} s")
        if done < self.total and math.isfinite(left):
            parts.append(f"about {left:.0f} s left")
        line = " · ".join(parts)
        if self.tty:
            print("\r" + line + "\x1b[K", end="", file=sys.stderr, flush=True)
        elif done == self.total or done % max(1, self.total // 10) == 0:
            print(line, file=sys.stderr, flush=True)

    def close(self) -> None:
        if self.tty and self.first is not None:
            print(file=sys.stderr)


def reported_controllers() -> list[str]:
    """The registered controllers a built-in preset reports figures for (the default of
    ``compare`` and ``sweep``: the thesis's PID, SMC and STSMC)."""
    from ..controllers import CONTROLLERS
    from ..presets import BUILTIN_PRESETS, get_preset

    reported = {n for spec in BUILTIN_PRESETS for n, c in get_preset(spec).controllers.items()
                if c.reported}
    return [n for n in CONTROLLERS if n in reported]
