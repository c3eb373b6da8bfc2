"""The closed-loop simulator: digital control with zero-order hold, RK4 plant.

One simulator, batched: ``B`` independent runs advance in lock-step (state arrays of shape
``(B, n)``); a single run is ``B = 1``, a PSO swarm or a Monte-Carlo sweep is a batch.

Each control period ``h`` the controller is evaluated on the sampled state and its torque is
held while the plant ``M θ̈ + C θ̇ + G + F(θ̇) + τd = u`` (3.60) is integrated by classic RK4
over ``substeps`` equal steps. Friction ``F`` acts inside every RK4 stage; the disturbance
``τd`` is sampled at the control instants and held like the torque. The plant may use a
different model (another :class:`~arm3dof.model.dynamics.Dynamics`) from the controller's.

A run diverges when its state becomes non-finite or a joint speed passes ``max_speed``. A
batch of one raises :class:`~arm3dof.exceptions.Diverged` naming the time; in a larger batch
the run is marked (``SimResult.diverged``), its samples from then on are NaN, and the other
runs carry on.

One problem, two backends: :func:`simulate` and :func:`simulate_cost` build one
:class:`~.problem.Problem` (:func:`~.problem.make_problem`: plant, law, reference, options,
what is recorded) and hand it to the native backend (:mod:`.native_backend`, the generated
C loop) or the NumPy backend (:mod:`.numpy_backend`, the reference); the cost path is the
same problem asking for J only. The result records the backend that ran and, when the
native loop did not, why (``SimResult.backend``, ``backend_note``). Which paths give the
same bytes: the same inputs on the same backend give the same bytes (any batch, any
threads); the two backends agree to rounding only.

A third path integrates the plant with another engine: ``engine="mujoco"`` hands the same
arguments to :func:`arm3dof.simulate.mujoco.simulate_mujoco` (MuJoCo's RK4, with what
:class:`~arm3dof.model.mujoco_options.MujocoOptions` adds; ``SimResult.backend`` is
``"mujoco"``; docs/mujoco.md). :func:`simulate_cost` has no MuJoCo path: it returns None
there, and the caller simulates and takes J of the result.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path
from typing import Literal

import numpy as np

from ..controllers.base import Controller
from ..exceptions import ConfigError
from ..model.mujoco_options import MujocoOptions
from ..model.perturbations import Disturbance, Friction
from ..model.plant import Plant
from . import native_backend, numpy_backend
from .actuator import Actuator
from .problem import (
    MAX_PLANT_STEPS,
    MAX_RECORDED,
    MAX_STEPS,
    Problem,
    check_batch,
    check_substeps,
    control_steps,
    make_problem,
    time_grid,
)
from .references import Reference
from .result import SimResult
from .sensor import Sensor

__all__ = [
    "MAX_PLANT_STEPS",
    "MAX_RECORDED",
    "MAX_STEPS",
    "Problem",
    "check_batch",
    "check_substeps",
    "control_steps",
    "make_problem",
    "simulate",
    "simulate_cost",
    "time_grid",
]


def simulate(
    plant: Plant,
    controller: Controller,
    reference: Reference,
    q0: np.ndarray,
    v0: np.ndarray | None = None,
    *,
    duration: float = 10.0,
    h: float = 0.01,
    substeps: int = 1,
    friction: Friction | None = None,
    disturbance: Disturbance | None = None,
    max_speed: float = 1e3,
    on_divergence: Literal["auto", "raise", "mark"] = "auto",
    backend: Literal["auto", "numpy", "native"] = "auto",
    wrap: np.ndarray | None = None,
    scenario: str = "",
    joint_names: tuple[str, ...] = (),
    actuator: Actuator | None = None,
    sensor: Sensor | None = None,
    threads: int | None = None,
    sil: str | Path | None = None,
    engine: str = "pinocchio",
    mujoco: MujocoOptions | None = None,
) -> SimResult:
    """Simulate ``controller.batch`` closed-loop runs of ``plant`` from ``q0, v0``.

    Args:
        plant: the plant (nq = nv): a :class:`~arm3dof.model.dynamics.Dynamics`, or a
            :class:`~arm3dof.model.batch.PlantBatch` of one model per run (see
            :class:`~arm3dof.model.plant.Plant`).
        controller: the controller (its batch size ``B`` sets the batch; gains per row).
        reference: the reference trajectory, shared by all runs.
        q0: initial positions [rad], (n,) or (B, n).
        v0: initial velocities [rad/s], (n,) or (B, n); zero by default.
        duration: simulated time [s], a whole number of control periods.
        h: control period [s] (the thesis: 0.01).
        substeps: RK4 steps per control period (plant step ``h / substeps``).
        friction: joint friction on the plant (None: none).
        disturbance: disturbance torques on the plant (None: none).
        max_speed: a joint speed beyond this [rad/s] counts as divergence.
        on_divergence: ``"raise"``, ``"mark"``, or ``"auto"`` (raise for B = 1, else mark).
        backend: ``"numpy"`` (the law on NumPy arrays, Pinocchio's batched ABA between NumPy
            RK4 stages: the reference), ``"native"`` (the whole closed loop as generated C,
            :mod:`arm3dof.native.loop`, compiled now if needed; raises if it cannot take the
            problem), or ``"auto"`` (native if it can take the problem, compiled now if
            needed, else NumPy; ``SimResult.backend_note`` says why, and a law, plant or
            build the native loop cannot take is logged once as a warning). The two agree
            to rounding; a run near a discontinuity (sign friction at rest, a stability
            boundary) can amplify that.
        wrap: (n,) bool, joints whose error wraps to [−π, π) (continuous joints; see
            :meth:`~arm3dof.robot.Robot.wrap_mask`).
        scenario: a name recorded in the result.
        joint_names: recorded in the result.
        actuator: a lag and rate limit between the controller's torque and the joint
            (:mod:`arm3dof.simulate.actuator`; evaluated exactly at every RK4 stage; the NumPy plant
            step); its torque starts at the first command. None: the joint gets ``u``.
        sensor: what the controller measures (:mod:`arm3dof.simulate.sensor`: quantisation, noise,
            velocity estimate). None: the true state.
        threads: threads of the native loop (None: the cores this process may use, never
            more than the runs).
        sil: an export directory (``arm3dof export``): its C runs in place of the law,
            software in the loop (:mod:`.sil_backend`; ``backend`` is then not used).
        engine: the plant's physics engine: ``"pinocchio"`` (the backends above) or
            ``"mujoco"`` (:func:`arm3dof.simulate.mujoco.simulate_mujoco`, needs ``pip
            install "arm3dof[mujoco]"``; ``backend`` must be ``"auto"``, no ``sil``;
            ``threads``: MuJoCo models stepped in parallel, None: one).
        mujoco: what the MuJoCo plant adds (armature, damping, dry friction, joint limits,
            motor lag; None: nothing); only with ``engine="mujoco"``.

    Raises:
        Diverged: a run diverged and ``on_divergence`` says raise.
        ConfigError: inconsistent times or shapes, or an engine that cannot take the options.
    """
    if _check_engine(engine, mujoco, backend, sil):
        from .mujoco.loop import simulate_mujoco

        res = simulate_mujoco(plant, controller, reference, q0, v0, duration=duration, h=h,
                              substeps=substeps, friction=friction, disturbance=disturbance,
                              max_speed=max_speed, on_divergence=on_divergence, wrap=wrap,
                              scenario=scenario, joint_names=joint_names, actuator=actuator,
                              sensor=sensor, threads=threads, options=mujoco)
        return replace(res, backend="mujoco")
    p = make_problem(plant, controller, reference, q0, v0, duration=duration, h=h,
                     substeps=substeps, friction=friction, disturbance=disturbance,
                     max_speed=max_speed, on_divergence=on_divergence, backend=backend,
                     wrap=wrap, scenario=scenario, joint_names=joint_names,
                     actuator=actuator, sensor=sensor, threads=threads)
    aba = plant.aba_kernel(controller.batch)  # checks a plant batch's size on either path
    if sil is not None:
        from . import sil_backend

        return sil_backend.run(p, sil, aba)
    result, why = native_backend.run(p)
    if result is not None:
        return result
    return numpy_backend.run(p, aba, why)


def _check_engine(engine: str, mujoco: MujocoOptions | None, backend: str,
                  sil: str | Path | None) -> bool:
    """True for the MuJoCo plant; refuses what that engine cannot take, in one line."""
    if engine == "pinocchio":
        if mujoco is not None:
            raise ConfigError('MuJoCo options need engine="mujoco" (pip install '
                              '"arm3dof[mujoco]"); the pinocchio plant does not take them')
        return False
    if engine != "mujoco":
        raise ConfigError(f"engine must be pinocchio or mujoco, got {engine!r}")
    if backend != "auto":
        raise ConfigError(f"backend={backend!r} is a path of the pinocchio plant; the "
                          "MuJoCo plant has its own loop (leave backend='auto')")
    if sil is not None:
        raise ConfigError("software in the loop (sil) runs on the pinocchio plant only")
    return True


def simulate_cost(
    plant: Plant, controller: Controller, reference: Reference, q0: np.ndarray,
    v0: np.ndarray | None = None, *, w: float, duration: float = 10.0, h: float = 0.01,
    substeps: int = 1, friction: Friction | None = None,
    disturbance: Disturbance | None = None, max_speed: float = 1e3,
    backend: Literal["auto", "numpy", "native"] = "auto", wrap: np.ndarray | None = None,
    threads: int | None = None, engine: str = "pinocchio", mujoco: MujocoOptions | None = None,
) -> np.ndarray | None:
    """The cost J (4.25) of every run, from the native loop without recording anything.

    The arguments are :func:`simulate`'s (divergence marks: a diverged run costs inf); ``w``
    is J's torque weight. The problem is checked as :func:`simulate` checks it. Returns None
    where only the NumPy path can take the problem (see :mod:`arm3dof.native.loop`): the
    caller then simulates and takes :func:`arm3dof.analysis.metrics.cost_j` of the result, which is
    what this computes. On the MuJoCo plant (``engine="mujoco"``) it always returns None.
    """
    if _check_engine(engine, mujoco, backend, None) or backend == "numpy":
        return None
    p = make_problem(plant, controller, reference, q0, v0, duration=duration, h=h,
                     substeps=substeps, friction=friction, disturbance=disturbance,
                     max_speed=max_speed, on_divergence="mark", backend=backend, wrap=wrap,
                     threads=threads, cost_weight=w)
    return native_backend.run_cost(p)[0]
