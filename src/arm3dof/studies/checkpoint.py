"""A tuning run's checkpoint: the swarm after an iteration, checksummed, with the problem it
was started on, so that ``tune --resume`` continues only that problem.

A checkpoint (``checkpoint.npz``, NumPy's ``savez``, no pickles) holds the swarm's arrays
(:class:`~arm3dof.studies.swarm.Swarm`: positions, velocities, personal and global bests,
the MT19937 state of its generator), the best cost after each iteration and the mean finite
cost, the iteration count, a SHA-256 over all of them, and ``problem``: the JSON of
everything the costs depend on — the tuning configuration (controller, swarm, seed, bounds,
torque weight, PSO coefficients, objectives) and the objective's identity (the robot's URDF
bytes, locked joints and dynamics, the resolved scenario and plant, the controller's name,
source and code bytes, its options, the robust plants and statistic, the backend and
arm3dof's version). A resume with anything different is refused, naming what differs.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np

from ..exceptions import ConfigError
from .swarm import Swarm

__all__ = ["checkpoint_bytes", "load_checkpoint", "problem", "problem_identity"]


def _file_sha256(path: Any) -> str | None:
    try:
        return hashlib.sha256(Path(path).read_bytes()).hexdigest()
    except (OSError, TypeError):
        return None


def problem_identity(objective: Any) -> dict[str, Any]:
    """:meth:`arm3dof.studies.pso.Objective.identity` (a flat ``{what: value}`` of JSON values)."""
    import inspect

    from ..robots.fingerprint import model_fingerprint
    from ..version import __version__

    robot, setup, sc, cls = objective.robot, objective.setup, objective.scenario, objective.cls
    try:
        source = inspect.getsourcefile(cls)
    except TypeError:
        source = None
    out: dict[str, Any] = {
        "robot URDF": _file_sha256(robot.urdf_path),
        "robot locked joints": [str(j) for j in robot.locked_joints],
        "robot model": hashlib.sha256(repr(model_fingerprint(robot.model)).encode())
        .hexdigest()[:16],
        "scenario": sc.name, "duration": sc.duration, "h": sc.h, "substeps": sc.substeps,
        "scenario seed": sc.seed, "start": list(map(float, setup.q0)),
        "scenario description": setup.describe(), "scenario table": sc.data,
        "plant": setup.plant.as_dict(),
        "controller": cls.name, "controller source": cls.source,
        "controller code": _file_sha256(source), "options": objective.options,
        "w": objective.w, "statistic": objective.statistic,
        "robust plants": [c.as_dict() for c in objective.plants],
        "backend": objective.backend, "arm3dof": __version__,
    }
    return json.loads(json.dumps(out, sort_keys=True, default=repr))


_CKPT_ARRAYS = ("iteration", "digest", "problem", "position", "velocity", "pbest_pos",
                "pbest_cost", "best_pos", "best_cost", "rng_keys", "rng_pos", "rng_gauss",
                "rng_cached", "history", "mean_cost")


def _arrays_checksum(arrays: dict[str, np.ndarray]) -> str:
    """SHA-256 over the checkpoint's arrays (name, dtype, shape, bytes), in a fixed order."""
    h = hashlib.sha256()
    for name in _CKPT_ARRAYS:
        a = np.ascontiguousarray(arrays[name])
        h.update(f"{name}:{a.dtype.str}:{a.shape}:".encode())
        h.update(a.tobytes())
    return h.hexdigest()


def _flat(d: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    """Nested tables as ``"table.key"`` entries, so a difference names the key."""
    out: dict[str, Any] = {}
    for k, v in d.items():
        if isinstance(v, dict) and v:
            out.update(_flat(v, f"{prefix}{k}."))
        else:
            out[f"{prefix}{k}"] = v
    return out


def _problem(config: Any, identity: dict[str, Any] | None) -> dict[str, Any]:
    """Everything a checkpoint must match: the configuration
    (:class:`~arm3dof.studies.pso.TuneConfig`, not its iteration count) and the objective's
    :meth:`~arm3dof.studies.pso.Objective.identity`, flat."""
    d = {k: v for k, v in asdict(config).items() if k != "iters"}
    d.update(identity or {})
    return _flat(json.loads(json.dumps(d, sort_keys=True, default=repr)))


def problem(config: Any, identity: dict[str, Any] | None) -> str:
    """:func:`_problem` as the JSON text a checkpoint stores."""
    return json.dumps(_problem(config, identity), sort_keys=True)


def checkpoint_bytes(swarm: Swarm, it: int, history: list[float], mean_cost: list[float],
                     digest: str, problem: str,
                     rng_state: tuple[Any, ...] | None = None) -> bytes:
    """The checkpoint of ``swarm`` after ``it`` iterations (``rng_state``: its generator's
    state then, default now)."""
    import io

    _, keys, pos, gauss, cached = swarm.rng_state() if rng_state is None else rng_state
    arrays = {
        "iteration": np.asarray(it), "digest": np.asarray(digest),
        "problem": np.asarray(problem),
        "position": np.asarray(swarm.position), "velocity": np.asarray(swarm.velocity),
        "pbest_pos": np.asarray(swarm.pbest_pos), "pbest_cost": np.asarray(swarm.pbest_cost),
        "best_pos": np.asarray(swarm.best_pos), "best_cost": np.asarray(swarm.best_cost),
        "rng_keys": np.asarray(keys), "rng_pos": np.asarray(pos),
        "rng_gauss": np.asarray(gauss), "rng_cached": np.asarray(cached),
        "history": np.asarray(history), "mean_cost": np.asarray(mean_cost),
    }
    buf = io.BytesIO()
    np.savez(buf, **{"checksum": np.asarray(_arrays_checksum(arrays)), **arrays})  # type: ignore[arg-type]
    return buf.getvalue()


#: Entries that follow from others (named last: the cause is named first).
_DERIVED = ("scenario description", "scenario table", "robot model", "start")


def _shown(value: Any, other: Any) -> str:
    """``value`` in a few words; a long text from where it departs from ``other``."""
    text, then = json.dumps(value, sort_keys=True), json.dumps(other, sort_keys=True)
    if len(text) <= 40:
        return text
    i = next((i for i, (a, b) in enumerate(zip(text, then, strict=False)) if a != b),
             min(len(text), len(then)))
    start = max(0, i - 12)
    return ("..." if start else "") + text[start:start + 36] + "..."


def _differences(now: dict[str, Any], then: dict[str, Any]) -> str:
    """``what (now, in the checkpoint)`` for each entry that differs, at most four, the
    causes before what follows from them."""
    keys = sorted(set(now) | set(then), key=lambda k: (k.startswith(_DERIVED), k))
    diff = [k for k in keys if now.get(k) != then.get(k)]
    words = [f"{k} ({_shown(now.get(k), then.get(k))} now, "
             f"{_shown(then.get(k), now.get(k))} in the checkpoint)" for k in diff[:4]]
    if len(diff) > 4:
        words.append(f"and {len(diff) - 4} more")
    return "; ".join(words)


def load_checkpoint(path: Path, config: Any, dims: int,
                    identity: dict[str, Any] | None = None) -> dict[str, np.ndarray]:
    """The arrays of a checkpoint, verified: readable, every array there with its shape,
    the checksum of the arrays as stored, and the problem it was started on (``config``
    and, if given, the objective's :meth:`~arm3dof.studies.pso.Objective.identity`).

    Raises:
        ConfigError: a missing, truncated, damaged or foreign checkpoint (one line naming
            what differs).
    """
    where = f"--resume {path.parent}: {path.name}"
    try:
        with np.load(path, allow_pickle=False) as ck:
            missing = [n for n in (*_CKPT_ARRAYS, "checksum") if n not in ck.files]
            if missing:
                raise ConfigError(f"{where} lacks {', '.join(missing)} (damaged, or written "
                                  "by an older arm3dof); start a new run")
            arrays = {name: np.array(ck[name]) for name in (*_CKPT_ARRAYS, "checksum")}
    except ConfigError:
        raise
    except FileNotFoundError:
        raise ConfigError(f"--resume {path.parent}: no {path.name} there") from None
    except Exception as exc:  # noqa: BLE001 - zip, pickle, format errors: all one thing
        raise ConfigError(f"{where} is not readable ({type(exc).__name__}); start a new "
                          "run") from None
    if str(arrays["checksum"]) != _arrays_checksum(arrays):
        raise ConfigError(f"{where} is damaged (its checksum does not match); start a new "
                          "run")
    try:
        then = json.loads(str(arrays["problem"]))
    except ValueError:
        then = None
    if not isinstance(then, dict):
        raise ConfigError(f"{where} does not say what it was started on; start a new run")
    now = _problem(config, identity)
    if identity is None:  # only the configuration to compare
        then = {k: v for k, v in then.items() if k in now}
    if now != then or str(arrays["digest"]) != config.digest():
        raise ConfigError(f"--resume {path.parent}: the checkpoint "
                          f"({_differences(now, then) or 'its digest differs'}) belongs to a "
                          "different tuning configuration")
    it, p = arrays["iteration"], config.swarm
    shapes = {"position": (p, dims), "velocity": (p, dims), "pbest_pos": (p, dims),
              "pbest_cost": (p,), "rng_keys": (624,), "history": (int(it),),
              "mean_cost": (int(it),)}
    bad = [k for k, shape in shapes.items() if arrays[k].shape != shape]
    if it.shape != () or not 1 <= int(it) or arrays["best_pos"].size not in (0, dims) or bad:
        raise ConfigError(f"{where} does not fit this run ({', '.join(bad) or 'iteration'} "
                          "of another shape); start a new run")
    return arrays
