"""The run manifest: one schema that ``run``, ``compare``, ``tune`` and ``sweep`` write and
``report`` reads.

``manifest.json`` says everything needed to rerun and to describe a result::

    {"schema": 2, "kind": "run" | "compare" | "tune" | "sweep",
     "arm3dof": version, "command": [...argv],
     "robot": {"name", "urdf", "urdf_sha256", "joints", "locked_joints", "thesis_arm"},
     "scenario": {"name", "description" (what was simulated), "adapted", "start",
                  "duration", "h", "substeps", "seed", "table"},
     "plant": {"payload", "mass_scale", "friction_scale"[, "payload_inertia"]} | null,
     "controllers": {name: {"label", "source", "gains", "w", "options",
                            "thesis_step" (the thesis's figures for the law) | null,
                            "diverged_at" (s) | null}},
     "options": {...}, "versions": {...},
     "tune": {...} (kind "tune": the tuning configuration)}
"""

from __future__ import annotations

import hashlib
import json
import platform
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ..exceptions import ConfigError

if TYPE_CHECKING:
    from ..controllers.base import Controller
    from ..robots.robot import Robot
    from ..scenarios.resolve import ResolvedScenario

__all__ = ["KINDS", "SCHEMA", "build_manifest", "controller_record", "read_manifest",
           "thesis_step_applies"]

#: Version of the manifest layout.
SCHEMA = 2
#: The commands that write a manifest.
KINDS = ("run", "compare", "tune", "sweep")


def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _robot(robot: Robot) -> dict[str, Any]:
    return {"name": robot.name, "urdf": str(robot.urdf_path),
            "urdf_sha256": _sha256(robot.urdf_path), "joints": robot.joint_names,
            "locked_joints": list(robot.locked_joints), "thesis_arm": robot.is_thesis_arm()}


def _scenario(setup: ResolvedScenario) -> dict[str, Any]:
    sc = setup.scenario
    return {"name": sc.name, "description": setup.describe(), "adapted": setup.adapted,
            "start": sc.start or None, "duration": sc.duration, "h": sc.h,
            "substeps": sc.substeps, "seed": sc.seed, "table": sc.data}


def controller_record(cls: type[Controller], gains: Mapping[str, Any],
                      options: Mapping[str, Any],
                      diverged_at: float | None = None) -> dict[str, Any]:
    """A controller's entry: label, where its class comes from, gains, w, options, the
    thesis's step figures for the law (None if the thesis has none; they apply to a run when
    :func:`thesis_step_applies`), and when its run diverged [s] (None: it did not)."""
    return {"label": cls.display_name(), "source": cls.source,
            "gains": {k: [float(x) for x in v] for k, v in gains.items()},
            "w": cls.cost_weight, "options": dict(options),
            "thesis_step": (None if cls.thesis_step is None
                            else [list(row) for row in cls.thesis_step]),
            "diverged_at": diverged_at}


def thesis_step_applies(manifest: Mapping[str, Any]) -> bool:
    """Whether a manifest's run is the thesis's step (its arm, the ``step`` scenario as
    written, the nominal plant), so the thesis's Tables 5.3–5.15 belong beside it; the same
    rule as :attr:`~arm3dof.scenarios.ResolvedScenario.is_thesis_step`."""
    from ..scenarios.resolve import THESIS_STEP_SCENARIO

    robot, sc = manifest.get("robot"), manifest.get("scenario")
    return (isinstance(robot, Mapping) and robot.get("thesis_arm") is True
            and isinstance(sc, Mapping) and sc.get("name") == THESIS_STEP_SCENARIO
            and not sc.get("adapted") and manifest.get("plant") is None)


def _versions() -> dict[str, str]:
    import numpy
    import pinocchio

    return {"python": platform.python_version(), "numpy": numpy.__version__,
            "pinocchio": pinocchio.__version__, "matplotlib": _matplotlib_version()}


def _matplotlib_version() -> str:
    """Matplotlib's version, without importing it when the run drew nothing (the import
    costs about 0.3 s): its installed distribution's version, the same string."""
    loaded = sys.modules.get("matplotlib")
    if loaded is not None:
        return str(loaded.__version__)
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("matplotlib")
    except PackageNotFoundError:
        import matplotlib

        return str(matplotlib.__version__)


def build_manifest(kind: str, setup: ResolvedScenario,
                   controllers: Mapping[str, Mapping[str, Any]], *,
                   options: Mapping[str, Any] | None = None, command: Sequence[str] = (),
                   extra: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """The manifest of a run (see the module docstring); ``extra`` adds top-level keys."""
    from ..version import __version__

    if kind not in KINDS:
        raise ValueError(f"kind must be one of {KINDS}, got {kind!r}")
    out: dict[str, Any] = {
        "schema": SCHEMA, "kind": kind, "arm3dof": __version__, "command": list(command),
        "robot": _robot(setup.robot), "scenario": _scenario(setup),
        "plant": None if setup.plant.is_nominal else setup.plant.as_dict(),
        "controllers": {k: dict(v) for k, v in controllers.items()},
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
