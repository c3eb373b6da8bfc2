"""The PSO engine of gain tuning (section 4.5), with pyswarms: the swarm cost and the loop.

The whole swarm is one batch of the simulator: every PSO iteration is a single
:func:`~arm3dof.simulate.simulate` call over ``(n_particles, dims)`` gain vectors, so there is
no Python loop over particles. A particle whose run diverges gets an infinite cost.

The swarm is pyswarms' ``GlobalBestPSO`` (star topology, ``nearest`` boundary handling).
``GlobalBestPSO.optimize`` resets the personal bests on every call, which rules out
checkpointing between iterations, so :func:`tune` runs the same iteration
(``compute_pbest``, ``compute_gbest``, ``compute_velocity``, ``compute_position``) on the
optimiser's own swarm, topology and handlers, one iteration at a time, saving a checkpoint
after each. pyswarms draws from NumPy's global RNG and reconfigures logging (and writes
``report.log``) when built: both are contained here — the global RNG is swapped for a seeded
state during each iteration and restored after, and its ``dictConfig`` call is suppressed.

Bounds and iterations come from the controller's spec (SPEC §4, Tables 5.1, 5.6, 5.11 for
the thesis's laws; :func:`arm3dof.controllers.gains.tuning_bounds`); the swarm is 50. The
PSO coefficients are ``c1 = c2 = 1.49``, ``w = 0.72`` (MATLAB ``particleswarm``'s
self/social weights with a fixed inertia). :mod:`arm3dof.studies.tuning` runs a whole tuning
study on top of this and writes its directory.
"""

from __future__ import annotations

import hashlib
import json
import logging
import math
import time
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..controllers import Controller, get_controller
from ..controllers.options import options_for
from ..exceptions import ConfigError
from ..metrics import cost_j
from ..model.dynamics import Dynamics
from ..outputs.atomic import atomic_write_bytes
from ..robots.robot import Robot
from ..scenarios import ResolvedScenario, Scenario, resolve_scenario
from ..simulate import simulate, simulate_cost

__all__ = [
    "PSO_OPTIONS",
    "Objective",
    "TuneConfig",
    "TuneResult",
    "load_checkpoint",
    "read_checkpoint",
    "tune",
]

log = logging.getLogger(__name__)

#: PSO coefficients (cognitive c1, social c2, inertia w).
PSO_OPTIONS: dict[str, float] = {"c1": 1.49, "c2": 1.49, "w": 0.72}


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
    """

    def __init__(
        self, robot: Robot, scenario: Scenario | ResolvedScenario,
        controller: str | type[Controller], w: float | None = None, threads: int | None = None,
        backend: str = "auto", plants: Sequence[Any] | None = None,
        statistic: str | float = "mean", **controller_options: Any,
    ) -> None:
        self.cls = controller if isinstance(controller, type) else get_controller(controller)
        self.setup = resolve_scenario(robot, scenario)
        self.dyn = Dynamics(robot, threads=threads or 1)
        plant_model = self.setup.plant_model
        self.plant = (self.dyn if plant_model is None
                      else Dynamics(plant_model, threads=threads or 1))
        self.scenario = self.setup.scenario
        self.w = float(self.cls.cost_weight if w is None else w)
        if not (math.isfinite(self.w) and self.w >= 0):
            raise ConfigError(f"the torque weight w must be a finite number >= 0, got {w}")
        self.n = robot.nv
        # the thesis's PSO vector shares PID's gains; any other arm gets per-joint gains
        self.per_joint = not robot.is_thesis_arm()
        self.wrap = robot.wrap_mask()
        self.options = options_for(self.cls, robot, controller_options)
        self.backend = backend
        self.threads = threads
        self.evaluations = 0
        self.robot = robot
        self.plants = list(plants) if plants else []
        if not (statistic == "mean" or (isinstance(statistic, int | float)
                                        and not isinstance(statistic, bool)
                                        and 0.0 <= float(statistic) <= 1.0)):
            raise ConfigError(f"statistic must be 'mean' or a quantile in [0, 1], got "
                              f"{statistic!r}")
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
        x = np.atleast_2d(np.asarray(x, dtype=float))
        k = len(self.plants)
        rows = np.repeat(x, k, axis=0) if k else x
        gains = self.cls.gains_from_vector(rows, self.n, self.per_joint)
        ctrl = self.cls(self.dyn, gains, **self.options)
        sc = self.scenario
        plant = self._plant_batch(x.shape[0]) if k else self.plant
        self.last_controller, self.last_plant = ctrl, plant
        self.evaluations += int(rows.shape[0])
        kwargs = dict(duration=sc.duration, h=sc.h, substeps=sc.substeps,
                      friction=None if k else self.setup.friction, disturbance=sc.disturbance,
                      backend=self.backend, wrap=self.wrap, threads=self.threads)
        return ctrl, plant, kwargs

    def simulate(self, x: np.ndarray):
        """Simulate the particles ``x`` (P, p) (each on every plant if robust); the result."""
        ctrl, plant, kwargs = self._batch(x)
        sc = self.scenario
        return simulate(plant, ctrl, sc.reference, self.setup.q0, self.setup.v0,
                        on_divergence="mark", scenario=sc.name, actuator=sc.actuator,
                        sensor=sc.sensor, **kwargs)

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
        (nothing recorded), else from :meth:`simulate`'s trajectories."""
        x = np.atleast_2d(np.asarray(x, dtype=float))
        sc = self.scenario
        if sc.actuator is None and sc.sensor is None:
            ctrl, plant, kwargs = self._batch(x)
            j = simulate_cost(plant, ctrl, sc.reference, self.setup.q0, self.setup.v0,
                              w=self.w, **kwargs)
            if j is not None:
                return self.reduce(j, x.shape[0])
            self.evaluations -= ctrl.batch  # counted again by simulate
        return self.reduce(cost_j(self.simulate(x), self.w), x.shape[0])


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


@contextmanager
def _global_rng(state: dict[str, Any]) -> Iterator[None]:
    """Run pyswarms with NumPy's global RNG set to ``state``; save it back; restore the user's."""
    saved = np.random.get_state()
    np.random.set_state(state["rng"])
    try:
        yield
    finally:
        state["rng"] = np.random.get_state()
        np.random.set_state(saved)


@contextmanager
def _contained_pyswarms() -> Iterator[None]:
    """Keep pyswarms from reconfiguring logging while an optimiser is imported and built.

    Its ``Reporter`` calls ``logging.config.dictConfig`` (which closes every existing
    handler and adds a stream handler and a ``report.log`` file handler to the root logger);
    that call is replaced by a no-op for the duration.
    """
    import logging.config

    original = logging.config.dictConfig
    logging.config.dictConfig = lambda *args, **kwargs: None  # type: ignore[assignment]
    try:
        yield
    finally:
        logging.config.dictConfig = original


_CKPT_ARRAYS = ("iteration", "digest", "position", "velocity", "pbest_pos", "pbest_cost",
                "best_pos", "best_cost", "rng_keys", "rng_pos", "rng_gauss", "rng_cached",
                "history", "mean_cost")


def _arrays_checksum(arrays: dict[str, np.ndarray]) -> str:
    """SHA-256 over the checkpoint's arrays (name, dtype, shape, bytes), in a fixed order."""
    h = hashlib.sha256()
    for name in _CKPT_ARRAYS:
        a = np.ascontiguousarray(arrays[name])
        h.update(f"{name}:{a.dtype.str}:{a.shape}:".encode())
        h.update(a.tobytes())
    return h.hexdigest()


def _checkpoint_bytes(opt: Any, it: int, rng: dict[str, Any], history: list[float],
                      mean_cost: list[float], digest: str) -> bytes:
    import io

    key = rng["rng"]
    arrays = {
        "iteration": np.asarray(it), "digest": np.asarray(digest),
        "position": np.asarray(opt.swarm.position), "velocity": np.asarray(opt.swarm.velocity),
        "pbest_pos": np.asarray(opt.swarm.pbest_pos),
        "pbest_cost": np.asarray(opt.swarm.pbest_cost),
        "best_pos": np.asarray(opt.swarm.best_pos), "best_cost": np.asarray(opt.swarm.best_cost),
        "rng_keys": np.asarray(key[1]), "rng_pos": np.asarray(key[2]),
        "rng_gauss": np.asarray(key[3]), "rng_cached": np.asarray(key[4]),
        "history": np.asarray(history), "mean_cost": np.asarray(mean_cost),
    }
    buf = io.BytesIO()
    np.savez(buf, **{"checksum": np.asarray(_arrays_checksum(arrays)), **arrays})  # type: ignore[arg-type]
    return buf.getvalue()


def load_checkpoint(path: Path, config: TuneConfig, dims: int) -> dict[str, np.ndarray]:
    """The arrays of a checkpoint, verified: readable, every array there with its shape,
    the checksum of the arrays as stored, and the configuration's digest.

    Raises:
        ConfigError: a missing, truncated, damaged or foreign checkpoint (one line).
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
    if str(arrays["digest"]) != config.digest():
        raise ConfigError(f"--resume {path.parent}: the checkpoint (controller, scenario, "
                          "swarm, seed, bounds) belongs to a different tuning configuration")
    it, p = arrays["iteration"], config.swarm
    shapes = {"position": (p, dims), "velocity": (p, dims), "pbest_pos": (p, dims),
              "pbest_cost": (p,), "rng_keys": (624,), "history": (int(it),),
              "mean_cost": (int(it),)}
    bad = [k for k, shape in shapes.items() if arrays[k].shape != shape]
    if it.shape != () or not 1 <= int(it) or arrays["best_pos"].size not in (0, dims) or bad:
        raise ConfigError(f"{where} does not fit this run ({', '.join(bad) or 'iteration'} "
                          "of another shape); start a new run")
    return arrays


def tune(
    objective: Objective,
    config: TuneConfig,
    *,
    checkpoint: Path | None = None,
    resume: bool = False,
    on_iteration: Callable[[int, float], None] | None = None,
) -> TuneResult:
    """Minimise J over the controller's gain vector with pyswarms' GlobalBestPSO.

    Args:
        objective: the swarm cost (a batch of simulations per call).
        config: swarm size, iterations, seed, bounds.
        checkpoint: file saved (atomically) after every iteration, if given.
        resume: continue from ``checkpoint`` (which must exist and match ``config``).
        on_iteration: called as ``on_iteration(iteration, best_cost)`` after each one.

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
    gen = np.random.Generator(np.random.PCG64(config.seed))
    init_pos = lower + (upper - lower) * gen.random((config.swarm, dims))
    rng: dict[str, Any] = {"rng": np.random.RandomState(config.seed).get_state()}
    with _contained_pyswarms(), _global_rng(rng):
        import pyswarms as ps  # importing it, too, configures logging
        from pyswarms.backend.operators import compute_pbest

        opt = ps.single.GlobalBestPSO(
            n_particles=config.swarm, dimensions=dims, options=dict(config.options),
            bounds=(lower, upper), bh_strategy="nearest", init_pos=init_pos,
        )
    opt.rep.logger.disabled = True
    history: list[float] = []
    mean_cost: list[float] = []
    start = 0
    opt.swarm.pbest_cost = np.full(config.swarm, np.inf)
    opt.swarm.best_cost = np.inf
    if resume:
        if checkpoint is None or not checkpoint.exists():
            raise ConfigError(f"nothing to resume: no checkpoint at {checkpoint}")
        ck = load_checkpoint(checkpoint, config, dims)
        start = int(ck["iteration"])
        for name in ("position", "velocity", "pbest_pos", "pbest_cost", "best_pos"):
            setattr(opt.swarm, name, np.array(ck[name]))
        opt.swarm.best_cost = float(ck["best_cost"])
        rng["rng"] = ("MT19937", np.array(ck["rng_keys"]), int(ck["rng_pos"]),
                      int(ck["rng_gauss"]), float(ck["rng_cached"]))
        history, mean_cost = list(ck["history"]), list(ck["mean_cost"])
        log.info("resuming %s at iteration %d", checkpoint, start)
    opt.bh.memory = opt.swarm.position
    opt.vh.memory = opt.swarm.position
    evals0 = objective.evaluations
    t0 = time.perf_counter()
    for it in range(start, config.iters):
        with _global_rng(rng):
            cost = objective(opt.swarm.position)
            swarm = opt.swarm
            swarm.current_cost = cost
            swarm.pbest_pos, swarm.pbest_cost = compute_pbest(swarm)
            swarm.best_pos, swarm.best_cost = opt.top.compute_gbest(swarm)
            if np.size(swarm.best_pos) == 0:  # no finite cost yet: follow the first particle
                swarm.best_pos = swarm.pbest_pos[int(np.argmin(swarm.pbest_cost))].copy()
            swarm.velocity = opt.top.compute_velocity(swarm, opt.velocity_clamp, opt.vh,
                                                      opt.bounds)
            swarm.position = opt.top.compute_position(swarm, opt.bounds, opt.bh)
        history.append(float(swarm.best_cost))
        finite = cost[np.isfinite(cost)]
        mean_cost.append(float(finite.mean()) if finite.size else float("inf"))
        if checkpoint is not None:
            atomic_write_bytes(checkpoint, _checkpoint_bytes(
                opt, it + 1, rng, history, mean_cost, config.digest()))
        if on_iteration is not None:
            on_iteration(it + 1, float(swarm.best_cost))
    return _result(objective, config, opt, history, mean_cost, evals0, t0)


def _result(objective: Objective, config: TuneConfig, opt: Any, history: list[float],
            mean_cost: list[float], evals0: int, t0: float) -> TuneResult:
    best = int(np.argmin(opt.swarm.pbest_cost))
    vector = np.array(opt.swarm.pbest_pos[best])
    gains = objective.cls.gains_from_vector(vector, objective.n, objective.per_joint)
    return TuneResult(
        config=config,
        gains={k: [float(x) for x in v[0]] for k, v in gains.items()},
        vector=vector,
        cost=float(opt.swarm.pbest_cost[best]),
        history=tuple(history),
        mean_cost=tuple(mean_cost),
        iterations=len(history),
        complete=len(history) >= config.iters,
        evaluations=objective.evaluations - evals0,
        elapsed=time.perf_counter() - t0,
    )


def read_checkpoint(checkpoint: Path, objective: Objective, config: TuneConfig) -> TuneResult:
    """The best gains recorded in a checkpoint (e.g. after an interrupted run)."""
    ck = load_checkpoint(checkpoint, config, objective.cls.vector_size(objective.n,
                                                                        objective.per_joint))
    pbest_cost, pbest_pos = ck["pbest_cost"], ck["pbest_pos"]
    history, mean_cost = list(ck["history"]), list(ck["mean_cost"])
    best = int(np.argmin(pbest_cost))
    gains = objective.cls.gains_from_vector(pbest_pos[best], objective.n, objective.per_joint)
    return TuneResult(
        config=config, gains={k: [float(x) for x in v[0]] for k, v in gains.items()},
        vector=pbest_pos[best], cost=float(pbest_cost[best]), history=tuple(history),
        mean_cost=tuple(mean_cost), iterations=len(history),
        complete=len(history) >= config.iters, evaluations=0, elapsed=0.0,
    )
