"""Run a scenario with one or more controllers, and write its run directory.

This is the Python API behind ``arm3dof run`` and ``arm3dof compare``::

    from arm3dof import load_robot, load_scenario, run_experiment
    exp = run_experiment(load_robot("arm3dof"), load_scenario("step"), ["stsmc"])
    exp.metrics["stsmc"].step[0].settling_time

The scenario is resolved for the robot first (:func:`~arm3dof.scenarios.resolve_scenario`:
its any-arm version off the thesis arm, and its ``[plant]`` table), so the API and the CLI
simulate the same plant for the same inputs.
"""

from __future__ import annotations

import logging
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..analysis.metrics import RunMetrics, run_metrics
from ..controllers import Controller, OpenLoop, get_controller
from ..controllers.gains import GainsSpec, check_coverage, resolve_gains
from ..controllers.options import options_for
from ..controllers.plugin import plugin_probe
from ..exceptions import ConfigError
from ..identify.controller_model import ModelLike, controller_model, model_record
from ..model.dynamics import Dynamics
from ..model.mismatch import PlantChange
from ..outputs.atomic import atomic_write_json, write_csv
from ..outputs.manifest import build_manifest, controller_record
from ..outputs.rundir import Staging
from ..presets import preset_for
from ..robots.robot import Robot
from ..scenarios import ResolvedScenario, Scenario, resolve_scenario
from ..simulate import simulate
from ..simulate.result import SimResult
from ..theory.describing import LimitCycle, predict

__all__ = ["Experiment", "run_experiment", "scene_title", "scene_tracks", "write_run"]

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class Experiment:
    """The results of one scenario run with several controllers (name -> value).

    Attributes:
        setup: the resolved scenario that was simulated (robot, scenario, plant).
        results: the simulation of each controller.
        metrics: its metrics (step figures, IAE, effort, J with the law's ``w``).
        gains: the gains each controller ran with.
        controllers: each controller's class (its spec: label, options, thesis figures).
        options: the options of the run (law, switching, eps, torque_limit, threads, ...).
        limit_cycles: with an actuator lag, the describing-function prediction of each
            sliding-mode law's limit cycle per joint (:mod:`arm3dof.theory.describing`).
    """

    setup: ResolvedScenario
    results: dict[str, SimResult]
    metrics: dict[str, RunMetrics]
    gains: dict[str, dict[str, list[float]]]
    controllers: dict[str, type[Controller]] = field(default_factory=dict)
    options: dict[str, Any] = field(default_factory=dict)
    limit_cycles: dict[str, list[LimitCycle | None]] = field(default_factory=dict)

    @property
    def robot(self) -> Robot:
        return self.setup.robot

    def _repr_html_(self) -> str:
        """In a notebook: the cost of each controller, then its per-joint metrics."""
        from ..report.notebook import experiment_html

        return experiment_html(self)

    @property
    def scenario(self) -> Scenario:
        return self.setup.scenario


def run_experiment(
    robot: Robot,
    scenario: Scenario | ResolvedScenario,
    controllers: Sequence[str | type[Controller]],
    *,
    gains: GainsSpec = None,
    law: str = "thesis",
    switching: str = "tanh",
    eps: float | None = None,
    torque_limit: float | Sequence[float] | str | None = None,
    anti_windup: bool = True,
    threads: int = 1,
    backend: str = "auto",
    plant: PlantChange | Mapping[str, Any] | None = None,
    on_divergence: str = "raise",
    sil: str | Path | None = None,
    model: ModelLike = None,
) -> Experiment:
    """Simulate ``scenario`` on ``robot`` once per controller.

    Args:
        robot: the plant's nominal model and the controllers' model.
        scenario: the scenario (resolved for ``robot`` here: its any-arm version off the
            thesis arm, and its ``[plant]`` table), or an already resolved one.
        controllers: controller specs (registered names such as ``pid``, ``FILE.py:Class``)
            or classes; ignored for an open-loop scenario.
        gains: a preset name (``thesis``), a gains TOML path, or a mapping
            controller name -> gains. Default: the thesis's preset on the thesis arm where
            the law has one, else the law's defaults for the arm (from its mass matrix).
        law, switching, eps, anti_windup: controller options (each law takes those it
            lists, see :class:`~arm3dof.controllers.Controller`).
        torque_limit: saturation [N·m], scalar, per joint, or ``"urdf"`` (the URDF's effort).
        threads: Pinocchio threads.
        backend: plant integration (see :func:`~arm3dof.simulate.simulate`).
        plant: overrides of the scenario's ``[plant]`` table (model mismatch,
            :class:`~arm3dof.model.mismatch.PlantChange` or some of its fields); the
            controllers keep ``robot``'s nominal model.
        sil: an export directory (``arm3dof export``) whose C runs in place of the law
            (software in the loop, :mod:`arm3dof.simulate.sil_backend`).
        model: the controllers' model (a URDF path, e.g. ``arm3dof identify``'s
            ``model.urdf``, or a loaded robot with the robot's joints): the laws' model
            terms and default gains come from it, the plant stays ``robot`` with its plant
            changes (:mod:`arm3dof.identify.controller_model`). Default: ``robot``.
        on_divergence: ``"raise"`` (:class:`Diverged`) or ``"mark"`` (keep the run, NaN
            after ``diverged_at``, so the other controllers still report).

    Raises:
        Diverged: a run diverged (names the time).
        ConfigError, InvalidGains: bad options, gains, scenario, or a model whose joints
            differ from the robot's.
    """
    setup = resolve_scenario(robot, scenario, plant)
    sc = setup.scenario
    ctrl_robot = controller_model(robot, model)
    dyn = Dynamics(ctrl_robot, threads=threads)
    plant_robot = robot if setup.plant_model is None else setup.plant_model
    plant_dyn = (dyn if plant_robot is ctrl_robot
                 else Dynamics(plant_robot, threads=threads))
    classes: list[type[Controller]] = (
        [OpenLoop] if sc.open_loop
        else [c if isinstance(c, type) else get_controller(c) for c in controllers])
    names = [c.name for c in classes]
    if not names:
        raise ConfigError("run_experiment needs at least one controller")
    if len(set(names)) != len(names):
        raise ConfigError(f"controllers repeated: {names}")
    if not sc.open_loop:
        check_coverage(classes, robot, gains)
    given = {"law": law, "switching": switching, "eps": eps, "torque_limit": torque_limit,
             "anti_windup": anti_windup}
    results: dict[str, SimResult] = {}
    metrics: dict[str, RunMetrics] = {}
    used: dict[str, dict[str, list[float]]] = {}
    opts: dict[str, dict[str, Any]] = {}
    cycles: dict[str, list[LimitCycle | None]] = {}
    for cls in classes:
        name = cls.name
        # a law without gains (open loop) takes none from any gain source
        table = resolve_gains(cls, robot, setup.q0, gains if cls.gain_names else None,
                              h=sc.h, design=ctrl_robot, passes=setup.passes)
        opts[name] = options_for(cls, robot, given)
        ctrl = cls(dyn, table, **opts[name])
        plugin_probe(ctrl, setup.q0, setup.v0, sc.h)  # a user's law: one clear line
        res = simulate(
            plant_dyn, ctrl, sc.reference, setup.q0, setup.v0,
            duration=sc.duration, h=sc.h, substeps=sc.substeps, friction=setup.friction,
            disturbance=sc.disturbance, wrap=robot.wrap_mask(),
            on_divergence=on_divergence,  # type: ignore[arg-type]
            scenario=sc.name, joint_names=tuple(robot.joint_names),
            backend=backend,  # type: ignore[arg-type]
            actuator=sc.actuator, sensor=sc.sensor, sil=sil,
            engine=setup.plant.engine, mujoco=setup.plant.mujoco,
        )
        results[name] = res
        metrics[name] = run_metrics(res, w=cls.cost_weight)
        act = sc.actuator
        if act is not None and act.tau > 0 and not np.any(res.v_ref[-1]):
            predicted = predict(ctrl, res.q_ref[-1], act.tau, sc.h)
            if predicted is not None:
                cycles[name] = predicted
        used[name] = {k: np.asarray(v, dtype=float).reshape(-1).tolist()
                      for k, v in table.items()}
    options = {**given, "threads": threads, "backend": backend, "per_controller": opts}
    if (record := model_record(robot, ctrl_robot)) is not None:
        options["model"] = record
    return Experiment(setup, results, metrics, used, dict(zip(names, classes, strict=True)),
                      options, cycles)


def metrics_json(exp: Experiment) -> dict[str, Any]:
    """metrics.json: each controller's metrics, and its predicted limit cycles if any."""
    out = {}
    for name, m in exp.metrics.items():
        d = m.as_dict()
        if name in exp.limit_cycles:
            d["limit_cycle_prediction"] = [None if c is None else asdict(c)
                                           for c in exp.limit_cycles[name]]
        out[name] = d
    return out


def _trajectory_rows(exp: Experiment):
    for name, res in exp.results.items():
        for k in range(res.t.size):
            yield [name, float(res.t[k]), *map(float, res.q[0, k]), *map(float, res.v[0, k]),
                   *map(float, res.u[0, k]), *map(float, res.q_ref[k]),
                   *map(float, res.e[0, k])]


def manifest(exp: Experiment, kind: str = "run",
             command: Sequence[str] = ()) -> dict[str, Any]:
    """Everything needed to rerun ``exp`` and describe it (:mod:`arm3dof.outputs.manifest`)."""
    per = exp.options.get("per_controller", {})
    preset = preset_for(exp.setup.robot)
    records = {}
    for name, cls in exp.controllers.items():
        res = exp.results[name]
        at = float(res.diverged_at[0]) if res.diverged[0] else None
        records[name] = controller_record(
            cls, exp.gains[name], per.get(name, {}), at,
            reported=None if preset is None else preset.reported(name, exp.setup.scenario.name),
            backend=res.backend, backend_note=res.backend_note)
    options = {k: v for k, v in exp.options.items() if k != "per_controller"}
    return build_manifest(kind, exp.setup, records, options=options, command=command,
                          preset=preset)


def write_outputs(exp: Experiment, out: Path, kind: str = "run",
                  command: Sequence[str] = ()) -> list[Path]:
    """Write trajectory.csv, metrics.json and manifest.json into ``out`` (atomically)."""
    out.mkdir(parents=True, exist_ok=True)
    header = ["controller", "t"]
    for prefix in ("q", "v", "u", "q_ref", "e"):
        header += [f"{prefix}_{j}" for j in exp.robot.joint_names]
    paths = [write_csv(out / "trajectory.csv", header, _trajectory_rows(exp))]
    paths.append(atomic_write_json(out / "metrics.json", metrics_json(exp)))
    paths.append(atomic_write_json(out / "manifest.json", manifest(exp, kind, command)))
    return paths


def _figure_args(exp: Experiment) -> dict[str, Any]:
    """The arguments of :func:`~arm3dof.viz.plots.write_figure_set` besides the runs."""
    dist = exp.scenario.disturbance
    return {"disturbance_window": dist.pulses if dist and dist.pulses else None}


def _write_figures(exp: Experiment, out: Path) -> list[Path]:
    from ..viz.plots import write_figure_set

    return list(write_figure_set(exp.results, out, **_figure_args(exp)))


def scene_tracks(exp: Experiment) -> list[Any]:
    """The 3-D scene's tracks, one per controller (a diverged run frozen where it ended)."""
    from ..viz.scene import SceneTrack

    tracks = []
    for name, res in exp.results.items():
        q = res.q[0]
        bad = ~np.all(np.isfinite(q), axis=1)
        if bad.any():  # a diverged run (the others are still drawn): frozen where it ended
            q = q.copy()
            k = max(int(np.argmax(bad)), 1)
            q[k:] = q[k - 1]
        tracks.append(SceneTrack(label=exp.controllers[name].display_name(), q=q))
    return tracks


def scene_title(exp: Experiment) -> str:
    return f"{exp.robot.name} · {exp.scenario.name}"


def _write_scene(exp: Experiment, out: Path, speed: float | None) -> Path:
    from ..viz.scene import write_scene_html
    from ..viz.scene.controls import DEFAULT_SPEED

    first = next(iter(exp.results.values()))
    return write_scene_html(out / "scene.html", exp.robot, first.t, scene_tracks(exp),
                            q_ref=first.q_ref, title=scene_title(exp),
                            speed=DEFAULT_SPEED if speed is None else speed)


def write_run(exp: Experiment, out: Path, *, kind: str = "run", scene: bool = False,
              report: bool = False, command: Sequence[str] = (),
              speed: float | None = None) -> list[Path]:
    """Write the run directory ``out``: trajectory, metrics, manifest, figures, and the 3-D
    scene and report if asked; staged, so ``out`` appears only when complete. ``speed`` is
    the scene's initial playback speed (1 = real time, in (0, 10]; None: the scene's default,
    :data:`~arm3dof.viz.scene.controls.DEFAULT_SPEED`).

    Returns:
        The files written, in ``out``.
    """
    stage = Staging(out)
    with stage:
        names = [p.name for p in write_outputs(exp, stage.dir, kind, command)]
        scene_file = _write_scene(exp, stage.dir, speed).name if scene else None
        names += [p.name for p in _write_figures(exp, stage.dir)]
        if scene_file is not None:
            names.append(scene_file)
        if report:
            from ..report import write_report

            names.append(write_report(stage.dir).name)
        final = stage.commit()
    return [final / n for n in names]
