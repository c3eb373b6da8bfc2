"""The controllers' model (``--model URDF``, ``model=``): a URDF the laws use for their
model terms while the plant stays the robot with its plant changes.

A law's model enters its feed-forward, computed torque, the implicit law's prediction and
the design of default gains (:func:`arm3dof.controllers.gains.resolve_gains`); with an
identified model (``arm3dof identify DATA --out DIR`` writes ``DIR/model.urdf``,
docs/identification.md) the controllers use what was identified, not the nominal URDF.

The model must drive the same joints as the robot, in the same order (its kinematics come
from its own URDF; the native loop falls back to NumPy when they differ from the plant's).
It is recorded in a run's manifest by path and SHA-256 (:func:`model_record`).
"""

from __future__ import annotations

import hashlib
from pathlib import Path
from typing import Any

from ..exceptions import ConfigError
from ..robots.robot import Robot

__all__ = ["ModelLike", "check_joints", "controller_model", "model_from_spec", "model_record",
           "model_spec"]

#: what a ``model=`` argument takes: None (the robot itself), a loaded robot, a URDF path
ModelLike = Robot | str | Path | None


def _differences(robot: Robot, model: Robot) -> str:
    mine, theirs = list(robot.joint_names), list(model.joint_names)
    only_robot = [j for j in mine if j not in theirs]
    only_model = [j for j in theirs if j not in mine]
    parts = []
    if only_robot:
        parts.append(f"missing from the model: {', '.join(only_robot)}")
    if only_model:
        parts.append(f"not in the robot: {', '.join(only_model)}")
    if not parts:
        parts.append(f"the order differs: robot {', '.join(mine)}; model {', '.join(theirs)}")
    return "; ".join(parts)


def check_joints(robot: Robot, model: Robot, where: str = "the model") -> None:
    """Refuse a model whose movable joints are not the robot's (names, order, count).

    Raises:
        ConfigError: naming the joints that differ.
    """
    if list(model.joint_names) != list(robot.joint_names):
        raise ConfigError(f"{where} drives other joints than {robot.name}: "
                          f"{_differences(robot, model)} (a model must drive the robot's "
                          "joints in its order)")


def _load(robot: Robot, path: Path) -> Robot:
    from ..robots import load_robot

    model = load_robot(urdf=path, package_dirs=robot.package_dirs)
    extra = set(model.joint_names) - set(robot.joint_names)
    if extra and extra <= set(robot.locked_joints):
        # the robot locks joints the file leaves movable (--joints, --lock-joints): lock
        # the same ones in the model, held where the robot holds them
        model = load_robot(urdf=path, package_dirs=robot.package_dirs,
                           joints=list(robot.joint_names))
    return model


def controller_model(robot: Robot, model: ModelLike) -> Robot:
    """The robot the controllers use: ``robot`` itself for None, else ``model`` (a loaded
    robot or a URDF path, loaded with the robot's package directories).

    Raises:
        InvalidURDF: the file cannot be loaded.
        ConfigError: its joints differ from the robot's (named).
    """
    if model is None:
        return robot
    if isinstance(model, Robot):
        check_joints(robot, model)
        return model
    path = Path(model)
    if not path.is_file():
        raise ConfigError(f"the model {path} is not a file (give a URDF, e.g. the "
                          "model.urdf that `arm3dof identify` writes)")
    loaded = _load(robot, path)
    check_joints(robot, loaded, f"the model {path}")
    return loaded


def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def model_record(robot: Robot, model: Robot) -> dict[str, Any] | None:
    """The manifest's ``model`` entry: None when the controllers use the robot itself, else
    the model URDF's path and SHA-256, the name it loaded as and the digest of the model
    it holds (:func:`~arm3dof.robots.fingerprint.fingerprint_digest`: what the laws use,
    also for a robot built in Python rather than read from that file)."""
    from ..robots.fingerprint import fingerprint_digest

    if model is robot:
        return None
    path = Path(model.urdf_path).resolve()
    return {"urdf": str(path), "sha256": _sha256(path), "name": model.name,
            "fingerprint": fingerprint_digest(model.model)}


def model_spec(robot: Robot, model: Robot) -> dict[str, Any] | None:
    """How a worker loads the controllers' model (plain data; None: the robot itself):
    the URDF path, the robot's package directories and joints, and the file's SHA-256
    (checked when it is loaded again, :func:`model_from_spec`)."""
    from ..robots.fingerprint import fingerprint_digest

    rec = model_record(robot, model)
    if rec is None:
        return None
    spec = {"urdf": rec["urdf"], "sha256": rec["sha256"],
            "package_dirs": [str(p) for p in model.package_dirs],
            "joints": list(model.joint_names)}
    if fingerprint_digest(model_from_spec(spec).model) != rec["fingerprint"]:
        raise ConfigError(f"the controllers' model is not the one its file {rec['urdf']} "
                          "holds (built in Python?); workers load it from a file: pass the "
                          "URDF path")
    return spec


def model_from_spec(spec: dict[str, Any]) -> Robot:
    """The controllers' model of a :func:`model_spec`.

    Raises:
        ConfigError: the file changed since the spec was made (its SHA-256 differs).
    """
    from ..robots import load_robot

    path = Path(spec["urdf"])
    if not path.is_file() or _sha256(path) != spec["sha256"]:
        raise ConfigError(f"the model {path} changed or is gone since this study began "
                          "(its SHA-256 differs); restore it or start again")
    return load_robot(urdf=path, package_dirs=spec.get("package_dirs", ()),
                      joints=spec["joints"])
