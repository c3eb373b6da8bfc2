"""The PSO engine of gain tuning (section 4.5): the swarm cost and the loop.

The whole swarm is one batch of the simulator: every PSO iteration is a single
:func:`~arm3dof.simulate.simulate_cost` (or :func:`~arm3dof.simulate.simulate`) call over
``(n_particles, dims)`` gain vectors, so there is no Python loop over particles. A particle
whose run diverges gets an infinite cost.

The swarm is global-best PSO (star topology, positions outside the box moved to its nearest
face; :mod:`arm3dof.studies.swarm`, the arithmetic of pyswarms 1.3's ``GlobalBestPSO``), run
one iteration at a time with checkpoints, on a generator the swarm owns: NumPy's
global RNG and the process's logging are never touched.

Bounds and iterations come from the controller (Tables 5.1, 5.6, 5.11 of the thesis for its
laws on its arm; :func:`arm3dof.controllers.gains.tuning_bounds`); the swarm is 50. The PSO
coefficients are ``c1 = c2 = 1.49``, ``w = 0.72`` (MATLAB ``particleswarm``'s self/social
weights with a fixed inertia). :mod:`arm3dof.studies.tuning` runs a whole tuning study on
top of this and writes its directory.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import logging
import math
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from ..analysis.metrics import cost_j
from ..controllers import Controller, get_controller
from ..controllers.options import options_for
from ..exceptions import ConfigError
from ..model.dynamics import Dynamics
from ..outputs.atomic import atomic_write_bytes
from ..presets import preset_for
from ..robots.robot import Robot
from ..scenarios import ResolvedScenario, Scenario, resolve_scenario
from ..simulate import simulate, simulate_cost
from .checkpoint import (  # noqa: F401 - _arrays_checksum: the checkpoint's, re-exported
    _arrays_checksum,
    checkpoint_bytes,
    load_checkpoint,
    problem,
    problem_identity,
)
from .swarm import Swarm, initial_swarm, restored_swarm

__all__ = [
    "CHECKPOINT_EVERY",
    "PSO_OPTIONS",
    "Objective",
    "SwarmRun",
    "TuneConfig",
    "TuneResult",
    "load_checkpoint",
    "read_checkpoint",
    "tune",
]

log = logging.getLogger(__name__)

#: Seconds between two checkpoints written during a run (each is fsynced: one per
#: iteration was a third of a short run's time on a busy disk); the last iteration and the
#: last complete one before an interruption are always written.
CHECKPOINT_EVERY = 1.0

#: PSO coefficients (cognitive c1, social c2, inertia w).
PSO_OPTIONS: dict[str, float] = {"c1": 1.49, "c2": 1.49, "w": 0.72}


class SwarmRun(NamedTuple):
    """One simulated batch of particles: the controller (its gains ``(B, n)`` per name),
    the plant it ran on and the result, ``B = P × K`` runs (particle-major)."""

    controller: Controller
    plant: Any
    result: Any


class Objective:
    """The cost J (4.25) of a whole swarm: gain vectors (P, p) -> costs (P,).

    Args:
        robot: the arm (the controllers' model).
        scenario: the scenario simulated for every particle, resolved for ``robot`` here
            (its any-arm version off the thesis arm; its ``[plant]`` is the plant).
        controller: controller spec (name, ``FILE.py:Class``) or class.
        w: torque weight of J (default: the law's ``cost_weight``).
        threads: threads (the native loop's; Pinocchio's on the NumPy path); None: the
            cores this process may use for the native loop, one for Pinocchio.
        backend: plant integration, see :func:`~arm3dof.simulate.simulate`.
        plants: robust tuning: ``K`` plant changes (:class:`~arm3dof.model.mismatch.PlantChange`)
            that replace the scenario's plant; each particle is simulated on all of them (one
            batch of ``P × K`` runs, the plants stacked by
            :class:`~arm3dof.model.batch.PlantBatch`) and its cost is the ``statistic`` of
            its ``K`` costs. None: the scenario's plant.
        statistic: ``"mean"`` or a quantile in [0, 1] (e.g. 0.9) of the ``K`` costs; a
            particle that diverges on any plant costs inf.
        controller_options: law, switching, eps, torque_limit, anti_windup (each law keeps
            those it takes).
        model: the controllers' model (a URDF path or a loaded robot with ``robot``'s
            joints, :mod:`arm3dof.identify.controller_model`); the plants stay ``robot``'s.
            Default: ``robot``.

    :attr:`evaluations` counts the closed-loop runs simulated, once each.
    """

    def __init__(
        self, robot: Robot, scenario: Scenario | ResolvedScenario,
        controller: str | type[Controller], w: float | None = None, threads: int | None = None,
        backend: str = "auto", plants: Sequence[Any] | None = None,
        statistic: str | float = "mean", model: Any = None, **controller_options: Any,
    ) -> None:
        from ..identify.controller_model import controller_model

        self.cls = controller if isinstance(controller, type) else get_controller(controller)
        self.setup = resolve_scenario(robot, scenario)
        self.w = float(self.cls.cost_weight if w is None else w)
        if not (math.isfinite(self.w) and self.w >= 0):
            raise ConfigError(f"the torque weight w must be a finite number >= 0, got {w}")
        if not (statistic == "mean" or (isinstance(statistic, int | float)
                                        and not isinstance(statistic, bool)
                                        and 0.0 <= float(statistic) <= 1.0)):
            raise ConfigError(f"statistic must be 'mean' or a quantile in [0, 1], got "
                              f"{statistic!r}")
        if self.setup.plant.engine != "pinocchio" and backend != "auto":
            raise ConfigError(f"backend={backend!r} is a path of the pinocchio plant; the "
                              f"{self.setup.plant.engine} plant has its own loop (leave "
                              "backend='auto')")
        self.options = options_for(self.cls, robot, controller_options)
        self.model = controller_model(robot, model)
        self.dyn = Dynamics(self.model, threads=threads or 1)
        plant_model = self.setup.plant_model
        self.plant = (self.dyn if plant_model is None and self.model is robot
                      else Dynamics(robot if plant_model is None else plant_model,
                                    threads=threads or 1))
        self.scenario = self.setup.scenario
        self.n = robot.nv
        # the thesis's PSO vector shares PID's gains; any other arm gets per-joint gains
        self.per_joint = preset_for(robot) is None
        self.wrap = robot.wrap_mask()
        self.backend = backend
        self.threads = threads
        self.evaluations = 0
        self.robot = robot
        self.plants = list(plants) if plants else []
        self.statistic = statistic
        self._batches: dict[int, Any] = {}

    def _plant_batch(self, particles: int):
        """The ``P × K`` stacked plants (particle-major rows), built once per swarm size."""
        if particles not in self._batches:
            from ..model.batch import PlantBatch
            from ..model.mismatch import plant_friction, plant_model

            models = [plant_model(self.robot, c) for c in self.plants]
            frictions = [plant_friction(self.scenario.friction, c) for c in self.plants]
            self._batches[particles] = PlantBatch(models * particles, frictions * particles)
        return self._batches[particles]

    def _batch(self, x: np.ndarray) -> tuple[Controller, Any, dict[str, Any]]:
        """The controller of the particles ``x`` (P, p) (each on every plant if robust), the
        plant and the simulator's arguments."""
        k = len(self.plants)
        rows = np.repeat(x, k, axis=0) if k else x
        gains = self.cls.gains_from_vector(rows, self.n, self.per_joint)
        return self._runs(self.cls(self.dyn, gains, **self.options), x.shape[0])

    def _runs(self, ctrl: Controller, particles: int) -> tuple[Controller, Any, dict[str, Any]]:
        k = len(self.plants)
        sc = self.scenario
        plant = self._plant_batch(particles) if k else self.plant
        kwargs: dict[str, Any] = dict(
            duration=sc.duration, h=sc.h, substeps=sc.substeps,
            friction=None if k else self.setup.friction, disturbance=sc.disturbance,
            backend=self.backend, wrap=self.wrap, threads=self.threads)
        if self.setup.plant.engine != "pinocchio":  # simulate_cost has no MuJoCo path: J
            kwargs.update(engine=self.setup.plant.engine,  # from simulate + cost_j
                          mujoco=self.setup.plant.mujoco)
        return ctrl, plant, kwargs

    def _simulate(self, ctrl: Controller, plant: Any, kwargs: dict[str, Any]) -> SwarmRun:
        sc = self.scenario
        res = simulate(plant, ctrl, sc.reference, self.setup.q0, self.setup.v0,
                       on_divergence="mark", scenario=sc.name, actuator=sc.actuator,
                       sensor=sc.sensor, **kwargs)
        self.evaluations += ctrl.batch
        return SwarmRun(ctrl, plant, res)

    def run(self, x: np.ndarray) -> SwarmRun:
        """Simulate the particles ``x`` (P, p) (each on every plant if robust), recorded."""
        return self._simulate(*self._batch(np.atleast_2d(np.asarray(x, dtype=float))))

    def simulate(self, x: np.ndarray):
        """Simulate the particles ``x`` (P, p) (each on every plant if robust); the result."""
        return self.run(x).result

    def reduce(self, values: np.ndarray, particles: int) -> np.ndarray:
        """Per particle, the ``statistic`` of a per-run value over its ``K`` plants (the
        value itself without robust plants), (P,)."""
        k = len(self.plants)
        if not k:
            return values
        per = values.reshape(particles, k)
        if self.statistic == "mean":
            return per.mean(axis=1)
        with np.errstate(invalid="ignore"):  # inf − inf between two diverged plants: NaN
            out = np.quantile(per, float(self.statistic), axis=1)
        out[~np.all(np.isfinite(per), axis=1)] = np.inf  # diverged on any plant: inf
        return out

    def __call__(self, x: np.ndarray) -> np.ndarray:
        """J of every particle: from the native loop's costs when it can take the problem
        (nothing recorded), else from the recorded trajectories of the same batch."""
        x = np.atleast_2d(np.asarray(x, dtype=float))
        return self._cost(*self._batch(x), x.shape[0])

    def _cost(self, ctrl: Controller, plant: Any, kwargs: dict[str, Any],
              particles: int) -> np.ndarray:
        sc = self.scenario
        if sc.actuator is None and sc.sensor is None:
            j = simulate_cost(plant, ctrl, sc.reference, self.setup.q0, self.setup.v0,
                              w=self.w, **kwargs)
            if j is not None:
                self.evaluations += ctrl.batch
                return self.reduce(j, particles)
        return self.reduce(cost_j(self._simulate(ctrl, plant, kwargs).result, self.w),
                           particles)

    def cost_of(self, gains: Mapping[str, Sequence[float]]) -> float:
        """J of one set of gains (name -> per-joint values) as the swarm measures it (on
        every robust plant, reduced by the statistic; no archive, no penalty): what a tuned
        J compares with."""
        rows = max(1, len(self.plants))
        table = {g: np.tile(np.asarray(v, dtype=float).reshape(1, -1), (rows, 1))
                 for g, v in gains.items()}
        ctrl = self.cls(self.dyn, table, **self.options)
        return float(Objective._cost(self, *self._runs(ctrl, 1), 1)[0])

    def prepare(self, x: np.ndarray) -> None:
        """Load (compiling once per machine, law and arm) the native loop the swarm will run,
        by one particle ``x`` (p,) over one control period; nothing is counted. A progress
        estimate started after this does not count the compile."""
        sc = self.scenario
        if sc.actuator is not None or sc.sensor is not None:
            return  # the NumPy path: nothing to load
        ctrl, plant, kwargs = self._batch(np.atleast_2d(np.asarray(x, dtype=float)))
        kwargs["duration"] = sc.h
        simulate_cost(plant, ctrl, sc.reference, self.setup.q0, self.setup.v0, w=self.w,
                      **kwargs)

    def identity(self) -> dict[str, Any]:
        """What this objective's costs depend on, as plain JSON values (a resumed run must
        match it): the robot's model (its URDF's bytes, locked joints, dynamics), the
        resolved scenario, the plant, the controller (its class's source bytes), options,
        torque weight, robust plants and statistic, the backend and arm3dof's version."""
        from ..identify.controller_model import model_record

        out = problem_identity(self)
        if (record := model_record(self.robot, self.model)) is not None:
            out["controllers' model"] = record["sha256"]
        return out


@dataclass(frozen=True)
class TuneConfig:
    """What a tuning run optimises, and how (recorded in its checkpoint and manifest)."""

    controller: str
    scenario: str
    swarm: int
    iters: int
    seed: int
    lower: tuple[float, ...]
    upper: tuple[float, ...]
    w: float
    options: dict[str, float] = field(default_factory=lambda: dict(PSO_OPTIONS))
    objectives: tuple[str, ...] = ("J",)  # archived besides J (studies.objectives)
    certified: bool = False  # the swarm penalised outside the certified region

    def __post_init__(self) -> None:
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise ConfigError(f"the seed must be an integer >= 0, got {self.seed!r}")
        if self.swarm < 2:
            raise ConfigError(f"the swarm needs at least 2 particles, got {self.swarm}")
        if self.iters < 1:
            raise ConfigError(f"iterations must be >= 1, got {self.iters}")
        lo, hi = np.asarray(self.lower), np.asarray(self.upper)
        if lo.shape != hi.shape or np.any(lo > hi) or not np.all(np.isfinite(lo + hi)):
            raise ConfigError("bounds must be finite with lower <= upper for every gain")

    def digest(self) -> str:
        """A hash of everything that must match for a checkpoint to be resumed."""
        d = asdict(self)
        d.pop("iters")  # a resumed run may ask for more iterations
        return hashlib.sha256(json.dumps(d, sort_keys=True).encode()).hexdigest()[:16]


@dataclass(frozen=True)
class TuneResult:
    """The outcome of a tuning run.

    Attributes:
        gains: best gains, name -> list per joint.
        vector: best gain vector (p,).
        cost: its cost J.
        history: best cost after each iteration so far.
        mean_cost: mean finite cost of the swarm at each iteration.
        iterations: iterations done; complete: whether all ``config.iters`` were done.
        evaluations: closed-loop simulations run by this process.
        elapsed: wall time of this process's iterations [s].
    """

    config: TuneConfig
    gains: dict[str, list[float]]
    vector: np.ndarray
    cost: float
    history: tuple[float, ...]
    mean_cost: tuple[float, ...]
    iterations: int
    complete: bool
    evaluations: int
    elapsed: float


def tune(
    objective: Objective,
    config: TuneConfig,
    *,
    checkpoint: Path | None = None,
    resume: bool = False,
    on_iteration: Callable[[int, float], None] | None = None,
    on_save: Callable[[int], None] | None = None,
) -> TuneResult:
    """Minimise J over the controller's gain vector with global-best PSO
    (:mod:`arm3dof.studies.swarm`).

    Args:
        objective: the swarm cost (a batch of simulations per call).
        config: swarm size, iterations, seed, bounds.
        checkpoint: file saved (atomically) after an iteration at most every
            :data:`CHECKPOINT_EVERY` seconds, after the last one, and when the loop is left
            by an exception (the last complete iteration), if given.
        resume: continue from ``checkpoint`` (which must exist and match ``config`` and the
            objective's problem, :meth:`Objective.identity`).
        on_iteration: called as ``on_iteration(iteration, best_cost)`` after each one.
        on_save: called as ``on_save(iteration)`` just before a checkpoint of that many
            iterations is written (what must be saved with it, e.g. a Pareto archive).

    A ``KeyboardInterrupt`` during an iteration is re-raised after the checkpoint of the
    last complete iteration is on disk; :func:`tune` can then be called with ``resume``.
    The same config and seed give the same gains, bit for bit.
    """
    lower, upper = np.asarray(config.lower), np.asarray(config.upper)
    dims = lower.size
    expected = objective.cls.vector_size(objective.n, objective.per_joint)
    if dims != expected:
        raise ConfigError(f"bounds have {dims} entries; {objective.cls.name} for "
                          f"{objective.n} joints has {expected} gains")
    identity = objective.identity()
    started_on = problem(config, identity)
    history: list[float] = []
    mean_cost: list[float] = []
    start = 0
    if resume:
        if checkpoint is None or not checkpoint.exists():
            raise ConfigError(f"nothing to resume: no checkpoint at {checkpoint}")
        ck = load_checkpoint(checkpoint, config, dims, identity)
        start = int(ck["iteration"])
        swarm = restored_swarm(ck)
        history, mean_cost = list(ck["history"]), list(ck["mean_cost"])
        log.info("resuming %s at iteration %d", checkpoint, start)
    else:
        swarm = initial_swarm(config.seed, config.swarm, lower, upper)
    options = dict(config.options)
    evals0 = objective.evaluations
    t0 = saved_at = time.perf_counter()
    # the last complete iteration, not yet on disk: the swarm's arrays (a step makes new
    # ones, it never writes into them), its generator's state and the histories
    pending: tuple[int, Swarm, tuple[Any, ...], list[float], list[float]] | None = None

    def save() -> None:
        nonlocal pending, saved_at
        if checkpoint is not None and pending is not None:
            done, snap, state, hist, means = pending
            if on_save is not None:
                on_save(done)
            atomic_write_bytes(checkpoint, checkpoint_bytes(
                snap, done, hist, means, config.digest(), started_on, state))
            pending, saved_at = None, time.perf_counter()

    try:
        for it in range(start, config.iters):
            cost = objective(swarm.position)
            swarm.step(cost, lower, upper, options)
            history.append(float(swarm.best_cost))
            finite = cost[np.isfinite(cost)]
            mean_cost.append(float(finite.mean()) if finite.size else float("inf"))
            if checkpoint is not None:  # a snapshot in memory; on disk now and then
                pending = (it + 1, dataclasses.replace(swarm), swarm.rng_state(),
                           list(history), list(mean_cost))
            if on_iteration is not None:
                on_iteration(it + 1, float(swarm.best_cost))
            if time.perf_counter() - saved_at >= CHECKPOINT_EVERY:
                save()
    finally:
        save()  # the last iteration, or the last complete one before an exception
    return _best(objective, config, swarm.pbest_pos, swarm.pbest_cost, history, mean_cost,
                 objective.evaluations - evals0, time.perf_counter() - t0)


def _best(objective: Objective, config: TuneConfig, pbest_pos: np.ndarray,
          pbest_cost: np.ndarray, history: list[float], mean_cost: list[float],
          evaluations: int, elapsed: float) -> TuneResult:
    best = int(np.argmin(pbest_cost))
    vector = np.array(pbest_pos[best])
    gains = objective.cls.gains_from_vector(vector, objective.n, objective.per_joint)
    return TuneResult(
        config=config, gains={k: [float(x) for x in v[0]] for k, v in gains.items()},
        vector=vector, cost=float(pbest_cost[best]), history=tuple(history),
        mean_cost=tuple(mean_cost), iterations=len(history),
        complete=len(history) >= config.iters, evaluations=evaluations, elapsed=elapsed,
    )


def read_checkpoint(checkpoint: Path, objective: Objective, config: TuneConfig) -> TuneResult:
    """The best gains recorded in a checkpoint (e.g. after an interrupted run)."""
    ck = load_checkpoint(checkpoint, config, objective.cls.vector_size(objective.n,
                                                                        objective.per_joint),
                         objective.identity())
    return _best(objective, config, ck["pbest_pos"], ck["pbest_cost"], list(ck["history"]),
                 list(ck["mean_cost"]), 0, 0.0)
