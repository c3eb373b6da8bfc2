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
"""

from __future__ import annotations

import math
from typing import Literal

import numpy as np

from .actuator import Actuator
from .arrays import as_real
from .controllers.base import Controller
from .exceptions import ConfigError, Diverged
from .model.plant import Plant
from .perturbations import Disturbance, Friction, subtract_friction
from .references import Reference
from .result import SimResult
from .sensor import Sensor

__all__ = [
    "MAX_PLANT_STEPS",
    "MAX_RECORDED",
    "MAX_STEPS",
    "check_batch",
    "check_substeps",
    "control_steps",
    "simulate",
    "time_grid",
]


#: Largest number of control steps of one run (memory and time stay bounded).
MAX_STEPS = 10_000_000
#: Largest number of RK4 steps of one run: control steps × substeps (time stays bounded).
MAX_PLANT_STEPS = 10_000_000
#: Most values a batch records (samples × runs × joints): about 72 bytes each at the peak,
#: so about 2 GB; a 3-joint run of :data:`MAX_STEPS` control steps fits.
MAX_RECORDED = 30_000_000
_ON_DIVERGENCE = ("auto", "raise", "mark")
_BACKENDS = ("auto", "numpy", "native")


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
            problem), or ``"auto"`` (native if it can take the problem and is compiled,
            else NumPy while it compiles in the background). The two agree to rounding; a
            run near a discontinuity (sign friction at rest, a stability boundary) can
            amplify that.
        wrap: (n,) bool, joints whose error wraps to [−π, π) (continuous joints; see
            :meth:`~arm3dof.robot.Robot.wrap_mask`).
        scenario: a name recorded in the result.
        joint_names: recorded in the result.
        actuator: a lag and rate limit between the controller's torque and the joint
            (:mod:`arm3dof.actuator`; evaluated exactly at every RK4 stage; the NumPy plant
            step); its torque starts at the first command. None: the joint gets ``u``.
        sensor: what the controller measures (:mod:`arm3dof.sensor`: quantisation, noise,
            velocity estimate). None: the true state.
        threads: threads of the native loop (None: the cores this process may use, never
            more than the runs).

    Raises:
        Diverged: a run diverged and ``on_divergence`` says raise.
        ConfigError: inconsistent times or shapes.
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
    if backend not in _BACKENDS:
        raise ConfigError(f"backend must be one of {', '.join(_BACKENDS)}, got {backend!r}")
    try:
        speed_ok = not isinstance(max_speed, bool) and float(max_speed) > 0
    except (TypeError, ValueError):
        speed_ok = False
    if not speed_ok:
        raise ConfigError(f"max_speed must be a number > 0 rad/s, got {max_speed!r}")
    steps = control_steps(duration, h)
    check_substeps(substeps, steps)
    check_batch(batch, steps, n)
    t = np.arange(steps + 1) * h
    mode = ("raise" if batch == 1 else "mark") if on_divergence == "auto" else on_divergence
    q0_rows = _initial(q0, "q0", batch, n)
    v0_rows = None if v0 is None else _initial(v0, "v0", batch, n)
    wrap = _wrap(wrap, n)
    _check_friction(friction, n)

    q_ref, v_ref, a_ref = (np.ascontiguousarray(x, dtype=float) for x in reference.sample(t))
    if q_ref.shape != (t.size, n):
        raise ConfigError(f"the reference gives positions of shape {q_ref.shape}; the plant "
                          f"needs ({t.size}, {n})")
    moving = np.any(v_ref != 0, axis=1)  # (T,) whether C(q, v) θ̇r is needed
    tau_d = (disturbance.sample(t, n) if disturbance is not None and disturbance.active
             else np.zeros((t.size, n)))

    # state as one (2, B, n) array: x[0] = q, x[1] = v (each C-contiguous for Pinocchio)
    x = np.empty((2, batch, n))
    x[0] = q0_rows
    x[1] = 0.0 if v0_rows is None else v0_rows
    if not np.all(np.isfinite(x)):
        raise ConfigError("the initial state must be finite")
    x_start = x.copy()

    rec = np.empty((t.size, 2, batch, n))  # recorded state, time-major while running
    u_rec = np.empty((t.size, batch, n))
    s_rec = np.empty((t.size, batch, n)) if controller.has_surface else None
    diverged = np.zeros(batch, dtype=bool)
    diverged_k = np.full(batch, t.size, dtype=int)

    fr = friction if friction is not None and friction.active else None
    fv = np.zeros(n) if fr is None else np.asarray(fr.viscous, dtype=float)
    fs = np.zeros(n) if fr is None else np.asarray(fr.coulomb, dtype=float)
    smooth = fr is not None and fr.law == "smooth"
    dt = h / substeps
    stage_c = (0.5 * dt, 0.5 * dt, dt)
    acc_w = (dt / 6, dt / 3, dt / 3, dt / 6)
    # Hot-loop buffers. Pinocchio gets their transposes: (n, B) Fortran views, made once.
    k = np.empty((2, batch, n))   # stage derivative [v, a]
    xs = np.empty((2, batch, n))  # stage state
    acc = np.empty((2, batch, n))  # RK4 increment
    tmp = np.empty((2, batch, n))
    tau = np.empty((batch, n))
    fbuf = np.empty((batch, n))
    aba = plant.aba_kernel(batch)
    act = actuator if actuator is not None and actuator.active else None
    controller.reset(h, wrap)
    sensed = sensor is not None and sensor.active
    from .native.loop import closed_loop

    out = closed_loop(plant, controller, t=t, q_ref=q_ref, v_ref=v_ref, a_ref=a_ref,
                      tau_d=tau_d if disturbance is not None and disturbance.active else None,
                      q0=x[0], v0=x[1], substeps=substeps, friction=fr, max_speed=max_speed,
                      wrap=wrap, backend=backend, threads=threads,
                      extras=act is not None or sensed)
    if out is not None:
        assert out.q is not None and out.v is not None and out.u is not None
        div = out.diverged_k < t.size
        if div.any() and mode == "raise":  # as the NumPy path: the first divergence in time
            first = int(out.diverged_k[div].min())
            runs = np.flatnonzero(out.diverged_k == first)
            _raise_diverged(scenario, int(runs[0]), float(t[first]), max_speed, h, substeps,
                            runs.tolist())
        return _result(t, out.q, out.v, out.u, out.s if controller.has_surface else None,
                       None, div, out.diverged_k, q_ref, v_ref, a_ref, wrap, joint_names,
                       controller, scenario, h)
    sense = sensor.start(x[0], x[1], h) if sensor is not None and sensed else None
    tau_rec = np.empty((t.size, batch, n)) if act is not None else None
    tau_act: np.ndarray | None = None  # the actuator's torque at the period's start
    views = {id(st): (st[0].T, st[1].T) for st in (x, xs)}
    tau_t, acc_t = tau.T, k[1].T

    def deriv(state: np.ndarray, u_held: np.ndarray) -> None:
        """k = [v, M⁻¹(u − τd − F(v) − C v − G)] at ``state``."""
        vel = state[1]
        if fr is None:
            np.copyto(tau, u_held)
        else:
            subtract_friction(u_held, vel, fv, fs, smooth, fr.eps, tau, fbuf)
        k[0] = vel
        q_t, v_t = views[id(state)]
        aba(q_t, v_t, tau_t, acc_t)

    for i in range(t.size):
        rec[i] = x
        qm, vm = (x[0], x[1]) if sense is None else sense.measure(x[0], x[1])
        u, s = controller.compute(qm, vm, q_ref[i], v_ref[i], a_ref[i], bool(moving[i]))
        u_rec[i] = u
        if s_rec is not None and s is not None:
            s_rec[i] = s
        if act is not None and tau_rec is not None:
            tau_act = u.copy() if tau_act is None else tau_act
            tau_rec[i] = tau_act
        if i == steps:
            break
        u_held = u - tau_d[i]
        if diverged.any():
            u_held[diverged] = 0.0
        for j in range(substeps):
            if act is not None and tau_act is not None:  # the actuator at the stage times
                start, mid, end = (act.response(tau_act, u, (j + f) * dt) - tau_d[i]
                                   for f in (0.0, 0.5, 1.0))
                for arr in (start, mid, end):
                    arr[diverged] = 0.0
                stage_u = (mid, mid, end)
            else:
                start, stage_u = u_held, (u_held, u_held, u_held)
            deriv(x, start)
            np.multiply(k, acc_w[0], out=acc)
            for c, w, us in zip(stage_c, acc_w[1:], stage_u, strict=True):
                np.multiply(k, c, out=tmp)
                np.add(x, tmp, out=xs)
                deriv(xs, us)
                np.multiply(k, w, out=tmp)
                acc += tmp
            x += acc
        if act is not None and tau_act is not None:
            tau_act = act.response(tau_act, u, h)
        np.abs(x[1], out=fbuf)
        if math.isfinite(x[0].sum()) and fbuf.max() <= max_speed and not diverged.any():
            continue  # the common case: nothing diverged
        bad = ~np.isfinite(x).all(axis=(0, 2)) | (np.abs(x[1]) > max_speed).any(axis=1)
        bad &= ~diverged
        if bad.any():
            runs = np.flatnonzero(bad)
            if mode == "raise":
                _raise_diverged(scenario, int(runs[0]), float(t[i + 1]), max_speed, h,
                                substeps, runs.tolist())
            diverged |= bad
            diverged_k[bad] = i + 1
        x[:, diverged] = x_start[:, diverged]  # park diverged runs; samples blanked below

    q_out = np.ascontiguousarray(rec[:, 0].transpose(1, 0, 2))
    v_out = np.ascontiguousarray(rec[:, 1].transpose(1, 0, 2))
    u_out = np.ascontiguousarray(u_rec.transpose(1, 0, 2))
    s_out = None if s_rec is None else np.ascontiguousarray(s_rec.transpose(1, 0, 2))
    tau_out = None if tau_rec is None else np.ascontiguousarray(tau_rec.transpose(1, 0, 2))
    for b in np.flatnonzero(diverged):
        for arr in (q_out, v_out, u_out, s_out, tau_out):
            if arr is not None:
                arr[b, diverged_k[b]:] = np.nan
    return _result(t, q_out, v_out, u_out, s_out, tau_out, diverged, diverged_k, q_ref, v_ref,
                   a_ref, wrap, joint_names, controller, scenario, h)


def _raise_diverged(scenario: str, run: int, time: float, max_speed: float, h: float,
                    substeps: int, runs: list[int]) -> None:
    raise Diverged(
        f"{scenario or 'simulation'}: run {run} diverged at t = {time:.4g} s (non-finite "
        f"state or |v| > {max_speed:g} rad/s); try smaller gains, a smaller control period "
        f"h (now {h} s) or more substeps (now {substeps})",
        time=time,
        runs=runs,
    )


def _result(t: np.ndarray, q: np.ndarray, v: np.ndarray, u: np.ndarray, s: np.ndarray | None,
            tau: np.ndarray | None, diverged: np.ndarray, diverged_k: np.ndarray,
            q_ref: np.ndarray, v_ref: np.ndarray, a_ref: np.ndarray, wrap: np.ndarray | None,
            joint_names: tuple[str, ...], controller: Controller, scenario: str,
            h: float) -> SimResult:
    """The :class:`SimResult` of either path (samples after a divergence already NaN)."""
    diverged_at = np.where(diverged, t[np.minimum(diverged_k, t.size - 1)], np.nan)
    e_out = q - q_ref[None]
    if wrap is not None and np.any(wrap):
        e_out[..., wrap] = np.remainder(e_out[..., wrap] + np.pi, 2 * np.pi) - np.pi
    return SimResult(
        t=t, q=q, v=v, u=u, q_ref=q_ref, v_ref=v_ref, a_ref=a_ref, e=e_out,
        s=s, diverged=np.asarray(diverged, dtype=bool), diverged_at=diverged_at,
        joint_names=tuple(joint_names), controller=controller.name, scenario=scenario, h=h,
        torque_limit=controller.torque_limit, tau=tau,
    )


def simulate_cost(
    plant: Plant, controller: Controller, reference: Reference, q0: np.ndarray,
    v0: np.ndarray | None = None, *, w: float, duration: float = 10.0, h: float = 0.01,
    substeps: int = 1, friction: Friction | None = None,
    disturbance: Disturbance | None = None, max_speed: float = 1e3,
    backend: Literal["auto", "numpy", "native"] = "auto", wrap: np.ndarray | None = None,
    threads: int | None = None,
) -> np.ndarray | None:
    """The cost J (4.25) of every run, from the native loop without recording anything.

    The arguments are :func:`simulate`'s (divergence marks: a diverged run costs inf); ``w``
    is J's torque weight. Returns None where only the NumPy path can take the problem (see
    :mod:`arm3dof.native.loop`): the caller then simulates and takes
    :func:`arm3dof.metrics.cost_j` of the result, which is what this computes.
    """
    if backend == "numpy" or not isinstance(controller, Controller):
        return None
    n, batch = plant.nv, controller.batch
    if controller.n != n or plant.nq != plant.nv:
        return None
    steps = control_steps(duration, h)
    check_substeps(substeps, steps)
    t = np.arange(steps + 1) * h
    q_ref, v_ref, a_ref = (np.ascontiguousarray(x, dtype=float) for x in reference.sample(t))
    if q_ref.shape != (t.size, n):
        return None
    x0 = _initial(q0, "q0", batch, n)
    v_rows = np.zeros((batch, n)) if v0 is None else _initial(v0, "v0", batch, n)
    _check_friction(friction, n)
    tau_d = (disturbance.sample(t, n) if disturbance is not None and disturbance.active
             else None)
    controller.reset(h, _wrap(wrap, n))
    from .native.loop import closed_loop

    out = closed_loop(plant, controller, t=t, q_ref=q_ref, v_ref=v_ref, a_ref=a_ref,
                      tau_d=tau_d, q0=np.ascontiguousarray(x0, dtype=float),
                      v0=np.ascontiguousarray(v_rows, dtype=float), substeps=substeps,
                      friction=friction if friction is not None and friction.active else None,
                      max_speed=float(max_speed), wrap=_wrap(wrap, n), backend=backend,
                      threads=threads, cost_weight=float(w))
    return None if out is None else out.cost
