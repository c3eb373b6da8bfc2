"""The run manifest: one schema that ``run``, ``compare``, ``tune`` and ``sweep`` write and
``report`` reads.

``manifest.json`` says everything needed to rerun and to describe a result::

    {"schema": 2, "kind": "run" | "compare" | "tune" | "sweep",
     "arm3dof": version, "command": [...argv],
     "robot": {"name", "urdf", "urdf_sha256", "joints", "locked_joints",
               "preset" (the name of the robot's preset, arm3dof.presets) | null},
     "scenario": {"name", "description" (what was simulated), "adapted", "start",
                  "duration", "h", "substeps", "seed", "table"},
     "plant": {"payload", "mass_scale", "friction_scale"[, "payload_inertia"]} | null,
     "controllers": {name: {"label", "source", "gains", "w", "options",
                            "reported" (figures published for the law) | null,
                            "diverged_at" (s) | null}},
     "options": {...}, "versions": {...},
     "tune": {...} (kind "tune": the tuning configuration)}

``reported`` is written by the study that knows the figures (from the robot's preset,
:meth:`arm3dof.presets.Preset.reported`): ``{"preset", "label", "scenario", "duration",
"note", "metrics": {metric: [per joint]}}``. It is data: this module does not decide when
the figures belong beside a run (the report does, from the manifest).

Manifests of the previous version have ``robot.thesis_arm`` (bool) instead of
``robot.preset`` and per-controller ``thesis_step`` (rows per joint: rise, settling,
overshoot, undershoot) instead of ``reported``; :mod:`arm3dof.report` reads both shapes.
"""

from __future__ import annotations

import hashlib
import json
import platform
from collections.abc import Mapping, Sequence
from importlib import metadata
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ..exceptions import ConfigError

if TYPE_CHECKING:
    from ..controllers.base import Controller
    from ..presets import Preset
    from ..robots.robot import Robot
    from ..scenarios.resolve import ResolvedScenario

__all__ = ["KINDS", "SCHEMA", "build_manifest", "controller_record", "read_manifest"]

#: Version of the manifest layout.
SCHEMA = 2
#: The commands that write a manifest.
KINDS = ("run", "compare", "tune", "sweep", "certify")


def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


#: "Not given" (None means: no preset / no reported figures).


def _robot(robot: Robot, preset: Preset | None) -> dict[str, Any]:
    return {"name": robot.name, "urdf": str(robot.urdf_path),
            "urdf_sha256": _sha256(robot.urdf_path), "joints": robot.joint_names,
            "locked_joints": list(robot.locked_joints),
            "preset": None if preset is None else preset.name}


def _scenario(setup: ResolvedScenario) -> dict[str, Any]:
    sc = setup.scenario
    return {"name": sc.name, "description": setup.describe(), "adapted": setup.adapted,
            "start": sc.start or None, "duration": sc.duration, "h": sc.h,
            "substeps": sc.substeps, "seed": sc.seed, "table": sc.data}


def controller_record(cls: type[Controller], gains: Mapping[str, Any],
                      options: Mapping[str, Any], diverged_at: float | None = None, *,
                      reported: Mapping[str, Any] | None = None,
                      backend: str = "", backend_note: str = "") -> dict[str, Any]:
    """A controller's entry: label, where its class comes from, gains, w, options, the
    figures published for the law (``reported``: :meth:`arm3dof.presets.Preset.reported`,
    None if there are none), when its run diverged [s] (None: it did not), and the backend
    that ran it (``"native"`` or ``"numpy"``, with why when it is not what was asked:
    :attr:`arm3dof.simulate.result.SimResult.backend_note`).
    """
    out: dict[str, Any] = {
        "label": cls.display_name(), "source": cls.source,
        "gains": {k: [float(x) for x in v] for k, v in gains.items()},
        "w": cls.cost_weight, "options": dict(options)}
    out["reported"] = None if reported is None else dict(reported)
    out["diverged_at"] = diverged_at
    if backend:
        out["backend"] = {"ran": backend, "note": backend_note}
    return out


def _versions() -> dict[str, str]:
    """The versions that shape a run's numbers and figures (read from the installed
    distributions: importing matplotlib only to ask would cost a command 0.1 s)."""
    import numpy
    import pinocchio

    try:
        mpl = metadata.version("matplotlib")
    except metadata.PackageNotFoundError:  # pragma: no cover - a dependency
        mpl = ""
    return {"python": platform.python_version(), "numpy": numpy.__version__,
            "pinocchio": pinocchio.__version__, "matplotlib": mpl}


def build_manifest(kind: str, setup: ResolvedScenario,
                   controllers: Mapping[str, Mapping[str, Any]], *,
                   options: Mapping[str, Any] | None = None, command: Sequence[str] = (),
                   extra: Mapping[str, Any] | None = None,
                   preset: Preset | None = None) -> dict[str, Any]:
    """The manifest of a run (see the module docstring); ``extra`` adds top-level keys;
    ``preset``: the robot's preset (:func:`arm3dof.presets.preset_for`; None: it has none),
    which the study that knows it passes, with each controller's reported figures."""
    from ..version import __version__

    if kind not in KINDS:
        raise ValueError(f"kind must be one of {KINDS}, got {kind!r}")
    records = {k: dict(v) for k, v in controllers.items()}
    out: dict[str, Any] = {
        "schema": SCHEMA, "kind": kind, "arm3dof": __version__, "command": list(command),
        "robot": _robot(setup.robot, preset), "scenario": _scenario(setup),
        "plant": None if setup.plant.is_nominal else setup.plant.as_dict(),
        "controllers": records,
        "options": dict(options or {}), "versions": _versions(),
    }
    out.update(extra or {})
    return json.loads(json.dumps(out))  # plain JSON types, as it is stored


def read_manifest(path: str | Path) -> dict[str, Any]:
    """A manifest written by this version of arm3dof.

    Raises:
        ConfigError: missing, not JSON, or not a manifest of this schema.
    """
    path = Path(path)
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ConfigError(f"{path.parent} has no {path.name}; expected a directory written "
                          "by `arm3dof run`, `compare`, `tune` or `sweep`") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError, RecursionError) as exc:
        raise ConfigError(f"{path}: cannot read it as JSON ({type(exc).__name__})") from None
    if not isinstance(data, dict) or data.get("schema") != SCHEMA:
        found = data.get("schema") if isinstance(data, dict) else None
        raise ConfigError(f"{path}: not an arm3dof manifest of schema {SCHEMA} (found "
                          f"{found!r}); rerun the command with this version")
    if data.get("kind") not in KINDS:
        raise ConfigError(f"{path}: unknown kind {data.get('kind')!r}; expected one of "
                          f"{', '.join(KINDS)}")
    return data
