"""One simulation problem, validated once, for either backend.

:func:`make_problem` checks and samples what :func:`arm3dof.simulate.simulate` and
:func:`arm3dof.simulate.simulate_cost` are given (the plant, the law, the reference, the
options, and whether the trajectories are recorded or only J is asked for) into a
:class:`Problem`; :mod:`.numpy_backend` and :mod:`.native_backend` each run a
:class:`Problem`. The bounds here keep memory and time of one call bounded.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NoReturn

import numpy as np

from ..controllers.base import Controller
from ..exceptions import ConfigError, Diverged
from ..model.perturbations import Disturbance, Friction
from ..model.plant import Plant
from ..util.arrays import as_real
from .actuator import Actuator
from .references import Reference
from .result import SimResult
from .sensor import Sensor

__all__ = [
    "BACKENDS",
    "MAX_PLANT_STEPS",
    "MAX_RECORDED",
    "MAX_STEPS",
    "Problem",
    "check_batch",
    "check_substeps",
    "control_steps",
    "make_problem",
    "raise_diverged",
    "result_of",
    "time_grid",
]


#: Largest number of control steps of one run (memory and time stay bounded).
MAX_STEPS = 10_000_000
#: Largest number of RK4 steps of one run: control steps × substeps (time stays bounded).
MAX_PLANT_STEPS = 10_000_000
#: Most values a batch records (samples × runs × joints): at most about 75 bytes each at
#: the peak for one run and 42 for a batch (measured, tests/test_bounded_work.py), so about
#: 2.3 GB; a 3-joint run of :data:`MAX_STEPS` control steps fits.
MAX_RECORDED = 30_000_000
_ON_DIVERGENCE = ("auto", "raise", "mark")
BACKENDS = ("auto", "numpy", "native")


def check_substeps(substeps: object, steps: int) -> int:
    """``substeps`` validated: an integer >= 1 with ``steps × substeps`` RK4 steps at most
    :data:`MAX_PLANT_STEPS`.

    Raises:
        ConfigError: not an integer >= 1, or too many RK4 steps (the message says the bound).
    """
    if isinstance(substeps, bool) or not isinstance(substeps, int | np.integer) or substeps < 1:
        raise ConfigError(f"substeps must be an integer >= 1, got {substeps!r}")
    total = int(steps) * int(substeps)
    if total > MAX_PLANT_STEPS:
        raise ConfigError(f"{steps} control periods × {substeps} substeps is {total:.3g} RK4 "
                          f"steps; at most {MAX_PLANT_STEPS:.0e} are allowed (fewer substeps, "
                          "a larger h or a shorter run)")
    return int(substeps)


def check_batch(batch: int, steps: int, n: int, what: str = "runs") -> None:
    """Refuse a batch whose recorded trajectories would pass :data:`MAX_RECORDED` values.

    Args:
        batch: runs simulated together. steps: control steps of each. n: joints.
        what: how the runs are called in the message (``"particles"``, ...).

    Raises:
        ConfigError: too many values; the message says the bound.
    """
    values = int(batch) * (int(steps) + 1) * int(n)
    if values > MAX_RECORDED:
        raise ConfigError(f"{batch} {what} × {steps + 1} time steps × {n} joints is "
                          f"{values:,} recorded values; at most {MAX_RECORDED:,} (about 2 GB) "
                          f"are allowed (fewer {what}, a larger h or a shorter run)")


def control_steps(duration: float, h: float) -> int:
    """The number of control periods in ``duration`` [s] at ``h`` [s], validated.

    Raises:
        ConfigError: ``h`` not > 0, ``duration`` not > 0, not a whole number of periods, or
            more than :data:`MAX_STEPS` of them.
    """
    if not (np.isfinite(h) and h > 0):
        raise ConfigError(f"the control period h must be > 0 s, got {h}")
    if not (np.isfinite(duration) and duration > 0):
        raise ConfigError(f"the duration must be > 0 s, got {duration}")
    ratio = duration / h  # inf for a subnormal h (--h 1e-320): an OverflowError to round
    if not ratio <= MAX_STEPS + 0.5:
        raise ConfigError(f"a duration of {duration:g} s at h = {h:g} s is {ratio:.3g} control "
                          f"periods; at most {MAX_STEPS:.0e} are allowed (a larger h or a "
                          "shorter run)")
    steps = round(ratio)
    if steps < 1 or abs(steps * h - duration) > 1e-9 * max(1.0, duration):
        raise ConfigError(
            f"the duration ({duration} s) must be a whole number of control periods ({h} s)"
        )
    return int(steps)


def time_grid(duration: float, h: float) -> np.ndarray:
    """The control instants ``0, h, 2h, ..., duration`` [s], shape (steps + 1,).

    Raises:
        ConfigError: see :func:`control_steps`.
    """
    return np.arange(control_steps(duration, h) + 1) * h


def _initial(x: object, what: str, batch: int, n: int) -> np.ndarray:
    """An initial state, (n,) or (batch, n), as a (batch, n) float64 array."""
    arr = as_real(x, what)
    if not (arr.shape == (n,) or arr.shape == (batch, n) or arr.shape == (1, n)):
        raise ConfigError(f"{what} must have shape ({n},) or ({batch}, {n}) (the batch of the "
                          f"controller), got {arr.shape}")
    return np.broadcast_to(arr, (batch, n))


def _wrap(wrap: object, n: int) -> np.ndarray | None:
    """The wrap mask as (n,) booleans (or None)."""
    if wrap is None:
        return None
    arr = np.asarray(wrap)
    if arr.dtype.kind not in "biu" or arr.shape != (n,) or not np.isin(arr, (0, 1)).all():
        raise ConfigError(f"wrap must be {n} booleans (one per joint), got "
                          f"{arr.dtype} of shape {arr.shape}")
    return arr.astype(bool)


def _check_friction(friction: object, n: int) -> None:
    if friction is None:
        return
    if not isinstance(friction, Friction):
        raise ConfigError(f"friction must be a Friction or None, got {type(friction).__name__}")
    for what, value in (("viscous", friction.viscous), ("coulomb", friction.coulomb)):
        arr = as_real(value, f"friction.{what}")
        if arr.size not in (1, n) or arr.ndim > 1 or not np.all(np.isfinite(arr)):
            raise ConfigError(f"friction.{what} must be 1 or {n} finite numbers, got "
                              f"{arr.size}")


@dataclass(frozen=True)
class Problem:
    """A validated closed-loop problem: ``B`` runs of ``n`` joints over ``T`` samples.

    Attributes:
        plant: the plant (a :class:`~arm3dof.model.plant.Plant`).
        controller: the law, already :meth:`~Controller.reset` for ``h`` and ``wrap``.
        t: the sample times [s], (T,). q_ref, v_ref, a_ref: the reference, each (T, n).
        moving: (T,) whether the reference moves at each sample.
        tau_d: the held disturbance torques [N·m] (T, n), or None (none active).
        q0, v0: the initial state [rad], [rad/s], each (B, n), finite.
        substeps: RK4 steps per period. h: the control period [s].
        friction: the active friction or None. max_speed: the divergence bound [rad/s].
        wrap: (n,) bool wrapped joints, or None. mode: ``"raise"`` or ``"mark"``.
        backend: what was asked for (``"auto"``, ``"numpy"``, ``"native"``). threads: the
        native loop's threads (None: the cores). actuator, sensor: active ones, or None.
        scenario, joint_names: recorded in the result.
        cost_weight: None to record the trajectories, else only J (4.25) with this torque
        weight is asked for.
    """

    plant: Plant
    controller: Controller
    t: np.ndarray
    q_ref: np.ndarray
    v_ref: np.ndarray
    a_ref: np.ndarray
    moving: np.ndarray
    tau_d: np.ndarray | None
    q0: np.ndarray
    v0: np.ndarray
    substeps: int
    h: float
    friction: Friction | None
    max_speed: float
    wrap: np.ndarray | None
    mode: str
    backend: str
    threads: int | None
    actuator: Actuator | None = None
    sensor: Sensor | None = None
    scenario: str = ""
    joint_names: tuple[str, ...] = ()
    cost_weight: float | None = None

    @property
    def steps(self) -> int:
        """Control periods (``T - 1``)."""
        return int(self.t.size - 1)

    @property
    def extras(self) -> bool:
        """An actuator lag or a sensor model (the NumPy path's alone)."""
        return self.actuator is not None or self.sensor is not None


def make_problem(
    plant: Plant, controller: Controller, reference: Reference, q0: np.ndarray,
    v0: np.ndarray | None, *, duration: float, h: float, substeps: int,
    friction: Friction | None, disturbance: Disturbance | None, max_speed: float,
    on_divergence: str, backend: str, wrap: np.ndarray | None, scenario: str = "",
    joint_names: tuple[str, ...] = (), actuator: Actuator | None = None,
    sensor: Sensor | None = None, threads: int | None = None,
    cost_weight: float | None = None,
) -> Problem:
    """The :class:`Problem` of :func:`arm3dof.simulate.simulate`'s arguments (see there),
    checked in one place; ``cost_weight`` set: only J is asked for (nothing recorded, so
    the record bound does not apply, and divergences are marked).

    Resets ``controller`` for ``h`` and the wrap mask.

    Raises:
        ConfigError: inconsistent times, shapes or options (the message says which).
    """
    if not isinstance(controller, Controller):
        raise ConfigError(f"controller must be a Controller, got {type(controller).__name__}")
    if plant.nq != plant.nv:
        raise ConfigError("the simulator needs nq == nv (revolute/prismatic joints)")
    n, batch = plant.nv, controller.batch
    if controller.n != n:
        raise ConfigError(f"controller drives {controller.n} joints, the plant has {n}")
    if on_divergence not in _ON_DIVERGENCE:
        raise ConfigError(f"on_divergence must be one of {', '.join(_ON_DIVERGENCE)}, got "
                          f"{on_divergence!r}")
    if backend not in BACKENDS:
        raise ConfigError(f"backend must be one of {', '.join(BACKENDS)}, got {backend!r}")
    try:
        speed_ok = not isinstance(max_speed, bool) and float(max_speed) > 0
    except (TypeError, ValueError):
        speed_ok = False
    if not speed_ok:
        raise ConfigError(f"max_speed must be a number > 0 rad/s, got {max_speed!r}")
    steps = control_steps(duration, h)
    check_substeps(substeps, steps)
    if cost_weight is None:
        check_batch(batch, steps, n)
    t = np.arange(steps + 1) * h
    mode = ("raise" if batch == 1 else "mark") if on_divergence == "auto" else on_divergence
    if cost_weight is not None:
        mode = "mark"
    q0_rows = _initial(q0, "q0", batch, n)
    v0_rows = None if v0 is None else _initial(v0, "v0", batch, n)
    wrap_mask = _wrap(wrap, n)
    _check_friction(friction, n)
    q_ref, v_ref, a_ref = (np.ascontiguousarray(x, dtype=float) for x in reference.sample(t))
    if q_ref.shape != (t.size, n):
        raise ConfigError(f"the reference gives positions of shape {q_ref.shape}; the plant "
                          f"needs ({t.size}, {n})")
    moving = np.any(v_ref != 0, axis=1)  # (T,) whether C(q, v) θ̇r is needed
    tau_d = (disturbance.sample(t, n) if disturbance is not None and disturbance.active
             else None)
    x0 = np.empty((batch, n))
    x0[:] = q0_rows
    xv = np.zeros((batch, n)) if v0_rows is None else np.array(v0_rows, dtype=float)
    if not (np.all(np.isfinite(x0)) and np.all(np.isfinite(xv))):
        raise ConfigError("the initial state must be finite")
    controller.reset(h, wrap_mask)
    return Problem(
        plant=plant, controller=controller, t=t, q_ref=q_ref, v_ref=v_ref, a_ref=a_ref,
        moving=moving, tau_d=tau_d, q0=x0, v0=xv, substeps=int(substeps), h=h,
        friction=friction if friction is not None and friction.active else None,
        max_speed=max_speed, wrap=wrap_mask, mode=mode, backend=backend, threads=threads,
        actuator=actuator if actuator is not None and actuator.active else None,
        sensor=sensor if sensor is not None and sensor.active else None,
        scenario=scenario, joint_names=tuple(joint_names),
        cost_weight=None if cost_weight is None else float(cost_weight))


def raise_diverged(p: Problem, run: int, time: float, runs: list[int]) -> NoReturn:
    """Raise :class:`~arm3dof.exceptions.Diverged` for ``run`` (of ``runs``) at ``time``."""
    raise Diverged(
        f"{p.scenario or 'simulation'}: run {run} diverged at t = {time:.4g} s (non-finite "
        f"state or |v| > {p.max_speed:g} rad/s); try smaller gains, a smaller control period "
        f"h (now {p.h} s) or more substeps (now {p.substeps})",
        time=time,
        runs=runs,
    )


def result_of(p: Problem, q: np.ndarray, v: np.ndarray, u: np.ndarray, s: np.ndarray | None,
              tau: np.ndarray | None, diverged: np.ndarray, diverged_k: np.ndarray,
              backend: str, note: str) -> SimResult:
    """The :class:`SimResult` of either backend (samples after a divergence already NaN);
    ``backend`` is the one that ran, ``note`` why the native loop did not (or "")."""
    t, wrap = p.t, p.wrap
    diverged_at = np.where(diverged, t[np.minimum(diverged_k, t.size - 1)], np.nan)
    e_out = q - p.q_ref[None]
    if wrap is not None and np.any(wrap):
        e_out[..., wrap] = np.remainder(e_out[..., wrap] + np.pi, 2 * np.pi) - np.pi
    ctrl = p.controller
    return SimResult(
        t=t, q=q, v=v, u=u, q_ref=p.q_ref, v_ref=p.v_ref, a_ref=p.a_ref, e=e_out,
        s=s, diverged=np.asarray(diverged, dtype=bool), diverged_at=diverged_at,
        joint_names=p.joint_names, controller=ctrl.name, scenario=p.scenario, h=p.h,
        torque_limit=ctrl.torque_limit, tau=tau, backend=backend, backend_note=note,
    )
