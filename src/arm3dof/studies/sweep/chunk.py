"""One task of a sweep: a chunk of samples simulated with every controller, as plain rows.

A task holds only plain data (robot spec, scenario spec, controller specs, gain tables,
the sample range and the seed), so any executor pickles it cheaply; a worker loads the
robot once per thread and caches it, and loads a user's controller class from its spec.
"""

from __future__ import annotations

import contextlib
import json
import math
import threading
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import replace
from typing import Any

import numpy as np

from ...analysis.metrics import cost_j, iae, last_step_start, settling_overshoot_batch
from ...controllers import get_controller
from ...exceptions import ConfigError
from ...model.batch import PlantBatch
from ...model.mismatch import parse_plant_table, plant_friction, plant_model
from ...model.perturbations import BatchDisturbance
from ...robots.robot import Robot
from ...scenarios import Scenario
from ...simulate import simulate
from .draws import Distributions, Sample, draw_samples

__all__ = ["robot_from_spec", "robot_spec", "run_chunk", "scenario_from_spec", "scenario_spec"]


_LOCAL = threading.local()  # per thread: a Dynamics (its Pinocchio data) is not shareable


def robot_spec(robot: Robot) -> dict[str, Any]:
    """How a worker loads ``robot``: by name when it has one, else by URDF path."""
    from ...robots import available_robots

    spec: dict[str, Any] = {"lock_joints": list(robot.locked_joints)}
    if robot.name in available_robots():
        spec["name"] = robot.name
    else:
        spec["urdf"] = str(robot.urdf_path)
        spec["package_dirs"] = [str(p) for p in robot.package_dirs]
    return spec


def _load(spec: Mapping[str, Any]):
    """The robot and its nominal dynamics for a robot spec, cached per thread."""
    from ...model.dynamics import Dynamics
    from ...robots import load_robot

    key = json.dumps(spec, sort_keys=True)
    cached = getattr(_LOCAL, "robot", None)
    if cached is None or cached[0] != key:
        if "name" in spec:
            robot = load_robot(spec["name"], lock_joints=spec["lock_joints"])
        else:
            robot = load_robot(urdf=spec["urdf"], package_dirs=spec.get("package_dirs", ()),
                               lock_joints=spec["lock_joints"])
        cached = (key, robot, Dynamics(robot))  # one robot per worker thread at a time
        _LOCAL.robot = cached
    return cached[1], cached[2]


def _load_model(spec: Mapping[str, Any]):
    """The controllers' model's dynamics for a model spec
    (:func:`~arm3dof.identify.controller_model.model_spec`), cached per thread."""
    from ...identify.controller_model import model_from_spec
    from ...model.dynamics import Dynamics

    cached = getattr(_LOCAL, "model", None)
    if cached is None or cached[0] != spec["sha256"]:
        cached = (spec["sha256"], Dynamics(model_from_spec(dict(spec))))
        _LOCAL.model = cached
    return cached[1]


def scenario_spec(sc: Scenario) -> dict[str, Any]:
    """The scenario (as adapted to the robot) as plain data; its ``[plant]`` is left out
    (the sweep draws the plants) but for its engine: ``engine = "mujoco"`` and the MuJoCo
    keys stay (a sweep on the Pinocchio plant gives the same spec as before)."""
    data = {k: v for k, v in sc.data.items() if k != "plant"}
    engine = _engine_table(sc.data.get("plant"))
    if engine:
        data["plant"] = engine
    return {"name": sc.name, "data": data, "seed": sc.seed, "h": sc.h,
            "duration": sc.duration, "substeps": sc.substeps}


def _engine_table(table: Any) -> dict[str, Any]:
    """The engine keys of a ``[plant]`` table (nothing on the Pinocchio plant)."""
    change = parse_plant_table(table)
    if change.engine == "pinocchio":
        return {}
    return {k: v for k, v in change.as_dict().items()
            if k not in ("payload", "payload_inertia", "mass_scale", "friction_scale")}


def robot_from_spec(spec: Mapping[str, Any]) -> Robot:
    """The robot a robot spec (:func:`robot_spec`) names (loaded once per thread)."""
    return _load(spec)[0]


def scenario_from_spec(spec: Mapping[str, Any]) -> Scenario:
    """The scenario a scenario spec (:func:`scenario_spec`) holds."""
    return _scenario(spec)


def _scenario(spec: Mapping[str, Any]) -> Scenario:
    from ...scenarios import scenario_from_dict

    return scenario_from_dict(dict(spec["data"]), spec["name"], spec["seed"]).with_options(
        h=spec["h"], duration=spec["duration"], substeps=spec["substeps"])


def _first_max(x: np.ndarray) -> np.ndarray:
    """Per row of ``x`` (B, n), what Python's ``max`` of the row gives (the first value no
    later one exceeds: with a NaN, it depends on where the NaN is)."""
    m = x[:, 0]
    for j in range(1, x.shape[1]):
        m = np.where(x[:, j] > m, x[:, j], m)
    return m


def _step_figures(res, k0: int | None) -> tuple[np.ndarray, np.ndarray]:
    """Each run's latest joint settling time (NaN if a joint did not settle) and largest
    joint overshoot, shape (B,), from
    :func:`~arm3dof.analysis.metrics.settling_overshoot_batch` (the figures of
    :func:`~arm3dof.analysis.metrics.step_info_batch`, to the bit) over all runs and joints
    at once; NaN without a step."""
    B, n = res.q.shape[0], res.q.shape[2]
    if k0 is None:
        return np.full(B, np.nan), np.full(B, np.nan)
    t = res.t[k0:] - res.t[k0]
    y = np.moveaxis(res.q[:, k0:, :], 2, 1).reshape(B * n, t.size)
    times, overs = settling_overshoot_batch(
        t, y, np.tile(np.asarray(res.q_ref[-1], dtype=float), B))
    times = times.reshape(B, n)
    settle = np.where(np.isnan(times).any(axis=1), np.nan, _first_max(times))
    return settle, _first_max(overs.reshape(B, n))


def _metric_rows(res, name: str, samples: Sequence[Sample], w: float) -> list[list[Any]]:
    k0 = last_step_start(res)
    costs = cost_j(res, w)
    iaes = iae(res).sum(axis=1)
    with np.errstate(invalid="ignore"), _quiet():
        peaks = np.nanmax(np.abs(res.u), axis=(1, 2))
        finals = np.abs(res.e[:, -1, :]).max(axis=1)
    settles, overs = _step_figures(res, k0)
    # Python floats and bools, as float() and bool() of each element give them
    diverged_l = np.asarray(res.diverged, dtype=bool).tolist()
    settles_l, overs_l = settles.tolist(), overs.tolist()
    figures = zip(finals.tolist(), iaes.tolist(), costs.tolist(), peaks.tolist(), strict=True)
    rows = []
    for b, (s, (final, iae_b, cost, peak)) in enumerate(zip(samples, figures, strict=True)):
        diverged = diverged_l[b]
        settle = over = float("nan")
        if k0 is not None and not diverged:
            settle, over = settles_l[b], overs_l[b]
        settled = not math.isnan(settle)
        failed = diverged or (k0 is not None and not settled)
        c = s.change
        rows.append([s.index, name, c.payload, c.mass_scale, c.friction_scale, s.noise_seed,
                     int(diverged), int(settled), int(failed), settle, over,
                     final, iae_b, cost, peak])
    return rows


@contextlib.contextmanager
def _quiet() -> Iterator[None]:
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        yield


def _tile(value: Any, batch: int, n: int) -> np.ndarray:
    """A gain (scalar or per joint) as one row per run, (batch, n)."""
    a = np.asarray(value, dtype=float).reshape(-1)
    if a.size == 1:
        a = np.full(n, a[0])
    if a.size != n:
        raise ConfigError(f"a gain has {a.size} values; give 1 (all joints) or {n}")
    return np.ascontiguousarray(np.broadcast_to(a, (batch, n)))


def run_chunk(task: Mapping[str, Any]) -> list[list[Any]]:
    """Simulate samples ``task["start"]:task["stop"]`` with every controller; plain rows.

    ``task`` holds only plain data (see :func:`~arm3dof.studies.sweep.run_sweep`):
    ``robot`` (spec), ``scenario`` (spec), ``controllers`` (specs that load each class:
    a name, ``FILE.py:Class`` or ``module:Class``), ``gains`` (name -> gain -> list),
    ``options`` (name -> controller options), ``w`` (name -> J weight), ``seed``, ``start``,
    ``stop``, ``distributions``, and optionally ``model`` (the controllers' model's spec)
    and ``sil`` (``{"dir": export directory, ...}``: its C runs in place of the law).
    Rows are ordered by sample, then controller, in :data:`~arm3dof.studies.sweep.COLUMNS`.
    """
    robot, nominal = _load(task["robot"])
    ctrl_dyn = nominal if task.get("model") is None else _load_model(task["model"])
    sil = None if task.get("sil") is None else task["sil"]["dir"]
    sc = _scenario(task["scenario"])
    d = task["distributions"]
    dist = Distributions(payload_max=float(d["payload_max"]),
                         mass_scale=tuple(d["mass_scale"]),  # type: ignore[arg-type]
                         friction_scale=tuple(d["friction_scale"]))  # type: ignore[arg-type]
    samples = draw_samples(task["seed"], task["start"], task["stop"], dist)
    engine = parse_plant_table(sc.data.get("plant"))  # only its engine keys: see scenario_spec
    batch = len(samples)
    plant = PlantBatch([plant_model(robot, s.change) for s in samples],
                       [plant_friction(sc.friction, s.change) for s in samples])
    disturbance: Any = sc.disturbance
    base = sc.disturbance
    if base is not None and base.noise is not None:
        noise = base.noise
        disturbance = BatchDisturbance([replace(base, noise=replace(noise, seed=s.noise_seed))
                                        for s in samples])
    n = robot.nv
    per_run: dict[int, list[list[Any]]] = {b: [] for b in range(batch)}
    for spec in task["controllers"]:
        cls = get_controller(spec)
        name = cls.name
        gains = {g: _tile(v, batch, n) for g, v in task["gains"][name].items()}
        ctrl = cls(ctrl_dyn, gains, **task["options"].get(name, {}))
        res = simulate(
            plant, ctrl, sc.reference, np.array(sc.q0), np.array(sc.v0),  # type: ignore[arg-type]
            duration=sc.duration, h=sc.h, substeps=sc.substeps, friction=None,
            disturbance=disturbance, on_divergence="mark", backend="auto",
            wrap=robot.wrap_mask(), scenario=sc.name, joint_names=tuple(robot.joint_names),
            actuator=sc.actuator, sensor=sc.sensor, sil=sil,
            engine=engine.engine, mujoco=engine.mujoco,
        )
        for b, row in enumerate(_metric_rows(res, name, samples, task["w"][name])):
            per_run[b].append(row)
    return [row for b in range(batch) for row in per_run[b]]
