"""A sweep's configuration as ``sweep.json`` stores it: its digest, its shape checked when
read back, and what differs between two of them (what a resume refuses on).

``sweep.json`` records everything a sweep's numbers depend on: how the robot loads and a
digest of the model's content (:func:`~arm3dof.robots.fingerprint.fingerprint_digest`:
kinematics, inertias, gravity, limits and URDF friction), the scenario as resolved for the
robot, the controllers (and the SHA-256 of each plug-in file), their gains and options, the
samples, seed, chunk size, distributions, and the versions of arm3dof, NumPy and Pinocchio;
with ``--model`` the controllers' model (its URDF's path and SHA-256) and with ``--sil`` the
export directory (the SHA-256 of its C and manifest), both only when given.
Its ``digest`` is the SHA-256 of the rest (canonical JSON), so a file edited by hand is
told from the one the sweep wrote.
"""

from __future__ import annotations

import hashlib
import json
import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from ...exceptions import ConfigError

__all__ = ["FORMAT", "check_stored", "config_digest", "differences", "read_config"]

#: Version of the chunk files and ``sweep.json`` (2: model digest, plug-in digests, digest).
FORMAT = 2

_NUMBER = (int, float)


def config_digest(config: Mapping[str, Any]) -> str:
    """SHA-256 (hex) of the configuration without its ``digest`` key, as canonical JSON."""
    body = {k: v for k, v in config.items() if k != "digest"}
    text = json.dumps(body, sort_keys=True, separators=(",", ":"), allow_nan=True)
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def _is(value: Any, kind: Any) -> bool:
    if kind is int:
        return isinstance(value, int) and not isinstance(value, bool)
    if kind is _NUMBER:
        return (isinstance(value, int | float) and not isinstance(value, bool)
                and math.isfinite(value))
    return isinstance(value, kind)


def _str_list(value: Any) -> bool:
    return isinstance(value, list) and all(isinstance(x, str) for x in value)


def _pair(value: Any) -> bool:
    return isinstance(value, list) and len(value) == 2 and all(_is(x, _NUMBER) for x in value)


def _shape_problem(c: Mapping[str, Any]) -> str | None:
    """What is wrong with the shape of a stored configuration (None: nothing)."""
    top = {"format": int, "arm3dof": str, "robot": dict, "robot_model": str,
           "robot_joints": dict, "scenario": dict, "controllers": list, "sources": list,
           "gains": dict, "options": dict, "w": dict, "samples": int, "seed": int,
           "chunk_size": int, "distributions": dict, "distributions_doc": dict,
           "plugins": dict, "libraries": dict, "digest": str}
    missing = [k for k in top if k not in c]
    if missing:
        return f"it has no {', '.join(missing)}"
    wrong = [k for k, kind in top.items() if not _is(c[k], kind)]
    if wrong:
        return f"{', '.join(wrong)} {'has' if len(wrong) == 1 else 'have'} the wrong type"
    if c["format"] != FORMAT:
        return f"format {c['format']}, not {FORMAT}"
    for key in ("samples", "chunk_size"):
        if c[key] < 1:
            return f"{key} must be >= 1"
    if c["seed"] < 0:
        return "seed must be >= 0"
    robot = c["robot"]
    if not _str_list(robot.get("lock_joints")) or not (
            isinstance(robot.get("name"), str) or (isinstance(robot.get("urdf"), str)
                                                   and _str_list(robot.get("package_dirs")))):
        return "robot must hold lock_joints and a name or a urdf with package_dirs"
    sc = c["scenario"]
    if not (isinstance(sc.get("name"), str) and isinstance(sc.get("data"), dict)
            and _is(sc.get("h"), _NUMBER) and _is(sc.get("duration"), _NUMBER)
            and _is(sc.get("substeps"), int)
            and (sc.get("seed") is None or _is(sc.get("seed"), int))):
        return "scenario must hold name, data, seed, h, duration and substeps"
    names, sources = c["controllers"], c["sources"]
    if not (_str_list(names) and _str_list(sources) and names and len(names) == len(sources)
            and len(set(names)) == len(names)):
        return "controllers and sources must be equally long lists of distinct names"
    for key in ("gains", "options", "w"):
        if set(c[key]) != set(names):
            return f"{key} must have one entry per controller ({', '.join(names)})"
    for name in names:
        if not isinstance(c["options"][name], dict) or not _is(c["w"][name], _NUMBER):
            return f"the options or w of {name} have the wrong type"
        gains = c["gains"][name]
        if not isinstance(gains, dict) or not all(
                _is(v, _NUMBER) or (isinstance(v, list) and v and all(_is(x, _NUMBER)
                                                                      for x in v))
                for v in gains.values()):
            return f"the gains of {name} must be numbers or lists of numbers"
    d = c["distributions"]
    if not (_is(d.get("payload_max"), _NUMBER) and _pair(d.get("mass_scale"))
            and _pair(d.get("friction_scale"))):
        return "distributions must hold payload_max, mass_scale [lo, hi], friction_scale [lo, hi]"
    if not all(isinstance(k, str) and isinstance(v, str) for k, v in c["plugins"].items()):
        return "plugins must map each plug-in's source to its SHA-256"
    if "model" in c and not (isinstance(m := c["model"], dict) and isinstance(m.get("urdf"), str)
                             and isinstance(m.get("sha256"), str)
                             and _str_list(m.get("joints"))
                             and _str_list(m.get("package_dirs"))):
        return "model must hold urdf, sha256, joints and package_dirs"
    if "sil" in c and not (isinstance(x := c["sil"], dict) and isinstance(x.get("dir"), str)
                           and isinstance(x.get("sha256"), str)):
        return "sil must hold dir and sha256"
    return None


def check_stored(config: Any, path: Path) -> dict[str, Any]:
    """``config`` read from ``path`` (a ``sweep.json``), checked: the shape of this
    version's configuration and a digest that matches its content.

    Raises:
        ConfigError: one line saying what is wrong (missing keys, a wrong type, another
            format, or a file edited after the sweep wrote it).
    """
    if not isinstance(config, dict):
        raise ConfigError(f"{path}: not a sweep's configuration (a JSON "
                          f"{type(config).__name__}, not an object); start a new sweep")
    if "format" in config and config["format"] != FORMAT:
        raise ConfigError(f"{path}: a sweep in another format ({config['format']!s:.20}, "
                          f"not {FORMAT}; arm3dof {config.get('arm3dof', 'unknown')!s:.40}); "
                          "finish it with the arm3dof that started it, or start a new sweep")
    problem = _shape_problem(config)
    if problem is not None:
        raise ConfigError(f"{path}: not a sweep's configuration ({problem}); start a new "
                          "sweep")
    if config_digest(config) != config["digest"]:
        raise ConfigError(f"{path} was edited after the sweep wrote it (its content does not "
                          "match its digest); a resume continues only what was started: "
                          "start a new sweep with the settings you want")
    return config


_LABELS = {
    "robot": "how the robot is loaded",
    "robot_model": "the robot's model (masses, inertias, kinematics, limits or friction "
                   "of its URDF)",
    "robot_joints": "the robot's joints",
    "plugins": "the plug-in files' contents",
    "libraries": "the NumPy or Pinocchio version",
    "arm3dof": "the arm3dof version",
    "distributions_doc": "the distributions",
    "model": "the controllers' model (--model: its file or content)",
    "sil": "the exported controller (--sil: its directory or files)",
}


def _paths(a: Any, b: Any, prefix: str, out: list[str]) -> None:
    if isinstance(a, dict) and isinstance(b, dict):
        for k in sorted(set(a) | set(b), key=str):
            if k not in a or k not in b:
                out.append(f"{prefix}.{k}")
            elif a[k] != b[k]:
                _paths(a[k], b[k], f"{prefix}.{k}", out)
    else:
        out.append(prefix)


def _short(value: Any) -> str:
    text = json.dumps(value)
    return text if len(text) <= 40 else text[:37] + "..."


def differences(stored: Mapping[str, Any], current: Mapping[str, Any]) -> list[str]:
    """What differs between a stored configuration and the current one, each as a short
    phrase (``"seed: 11 in sweep.json, 12 now"``, ``"scenario.data.duration"``, ``"the
    robot's model (...)"``); empty when they agree (the digests are not compared)."""
    out: list[str] = []
    for key in sorted((set(stored) | set(current)) - {"digest"}):
        a, b = stored.get(key), current.get(key)
        if a == b or key == "distributions_doc" and stored.get("distributions") != \
                current.get("distributions"):
            continue
        if key in _LABELS:
            if key in ("arm3dof", "libraries"):
                out.append(f"{_LABELS[key]} ({_short(a)} in sweep.json, {_short(b)} now)")
            else:
                out.append(_LABELS[key])
        elif isinstance(a, dict) and isinstance(b, dict):
            paths: list[str] = []
            _paths(a, b, key, paths)
            out.append(", ".join(paths[:4]) + (f" and {len(paths) - 4} more"
                                                if len(paths) > 4 else ""))
        else:
            out.append(f"{key}: {_short(a)} in sweep.json, {_short(b)} now")
    return out


def read_config(path: Path) -> dict[str, Any]:
    """The configuration in ``path`` (a ``sweep.json``), checked (:func:`check_stored`).

    Raises:
        ConfigError: unreadable, not JSON, or not this version's sweep configuration.
    """
    try:
        config = json.loads(path.read_bytes().decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError, RecursionError) as exc:
        raise ConfigError(f"{path}: not readable JSON ({type(exc).__name__}); start a new "
                          "sweep") from None
    except OSError as exc:
        raise ConfigError(f"cannot read {path}: {exc.strerror or exc}") from None
    return check_stored(config, path)
