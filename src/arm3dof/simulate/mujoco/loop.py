"""The closed loop on MuJoCo: :func:`simulate_mujoco`, :func:`arm3dof.simulate.simulate`'s
zero-order-hold loop with the plant integrated by MuJoCo.

Structure (the NumPy path of :mod:`arm3dof.simulate`, step for step): at every control
instant ``t_k = k h`` the controller's :meth:`~arm3dof.controllers.base.Controller.compute`
is called once on the sampled (or sensed) ``(B, n)`` state; its torque ``u_k`` is held
over the period while MuJoCo's classic RK4 (``opt.integrator = RK4``) takes ``substeps``
steps of ``h / substeps``; the state, torque and sliding variable are recorded at the
control instants; a run diverges when its state is non-finite or a joint speed passes
``max_speed``, and then is parked at its start with zero torque (its samples from then on
NaN) while the others carry on, or :class:`~arm3dof.exceptions.Diverged` is raised.

When each force is evaluated:

* ``u_k`` and the disturbance ``τd(t_k)``: once per control period, held over all its
  substeps and RK4 stages (as the Pinocchio plant), through ``qfrc_applied``.
* viscous friction ``Fv θ̇`` (and the ``damping`` option): MuJoCo's ``dof_damping``,
  evaluated at every RK4 stage at that stage's velocity (as the Pinocchio plant).
* Coulomb friction ``Fs sgn(θ̇)`` (or ``tanh(θ̇/ε)``), by default (``coulomb="substep"``):
  at the start of every substep, from
  the velocity there, and held over that substep's four RK4 stages (``qfrc_applied`` is
  constant within one ``mj_step``), where the Pinocchio plant evaluates it at every stage.
  That is the only difference from the Pinocchio plant; it is of the order of
  ``Fs · dt`` while the joints move and larger near rest, where ``sgn`` switches (5e-4 rad
  over the thesis's step with STSMC). ``coulomb="stage"`` evaluates it at every RK4 stage
  instead, through MuJoCo's passive-force callback (:mod:`arm3dof.simulate.mujoco.stages`),
  and the gap closes to rounding (1e-10 rad).
* ``frictionloss``, joint limits: MuJoCo's soft constraints, solved at every stage.
* the motor lag: MuJoCo's actuator activation (``dyntype = filter``), integrated by RK4 with the
  state (``filterexact`` is exact for the Euler integrator only; under RK4 it was further
  from the closed-form lag); it tends to the Pinocchio plant's closed-form lag as the step
  shrinks against ``τa``. The recorded ``tau`` is the activation at the control instants.

Cores: MuJoCo releases the GIL inside ``mj_step``, so a batch split into ``threads``
chunks (each its own ``MjModel``/``MjData`` of stacked arms) steps them in a thread pool
while the law runs on the whole batch in the calling thread. The law (NumPy on small
arrays, holding the GIL) is about half of a period's time at 100 runs, so two threads can
gain little; on a shared 2-core machine (load average 6–10) two threads ran at between
0.6× and 1.6× the speed of one in ten measurements, hence one thread by default. A sweep
uses the cores through processes instead: each of its chunks is one call here, and the
sweep's ``processes`` executor runs chunks side by side.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor
from contextlib import nullcontext
from dataclasses import dataclass, replace
from typing import Any, Literal

import numpy as np
import pinocchio as pin

from ...controllers.base import Controller
from ...exceptions import ConfigError, Diverged
from ...model.mujoco_options import MujocoOptions
from ...model.perturbations import Disturbance, Friction
from ...robots import Robot
from ...util.arrays import as_real
from ..actuator import Actuator
from ..problem import check_batch, check_substeps, control_steps
from ..references import Reference
from ..result import SimResult
from ..sensor import Sensor
from ._require import mujoco
from .model import actuator_addresses, build_model, joint_addresses
from .stages import coulomb_at_every_stage

__all__ = ["plant_models", "simulate_mujoco"]


def plant_models(plant: Any, batch: int) -> tuple[list[pin.Model], np.ndarray | None,
                                                  np.ndarray | None, bool, float]:
    """One Pinocchio model per run, and a plant batch's own friction.

    Args:
        plant: a :class:`~arm3dof.model.dynamics.Dynamics` (its model for every run), a
            :class:`~arm3dof.model.batch.PlantBatch` (its models, one per run), a Robot, a
            ``pinocchio.Model``, or a sequence of ``batch`` models.
        batch: the controller's batch.

    Returns:
        ``(models, viscous, coulomb, smooth, eps)``: the per-run friction of a plant batch
        (``(B, n)`` arrays, or None).

    Raises:
        ConfigError: not a plant, or a number of models other than ``batch``.
    """
    fv = getattr(plant, "_fv", None)
    fs = getattr(plant, "_fs", None)
    smooth, eps = bool(getattr(plant, "_smooth", False)), float(getattr(plant, "_eps", 1.0))
    if isinstance(plant, Robot):
        models = [plant.model] * batch
    elif isinstance(plant, pin.Model):
        models = [plant] * batch
    elif isinstance(getattr(plant, "models", None), list):
        models = list(plant.models)
    elif isinstance(getattr(plant, "model", None), pin.Model):
        models = [plant.model] * batch
    elif isinstance(plant, Sequence) and all(isinstance(m, pin.Model) for m in plant):
        models = list(plant)
    else:
        raise ConfigError(f"the MuJoCo plant needs a Dynamics, PlantBatch, Robot or "
                          f"pinocchio.Model, got {type(plant).__name__}")
    if len(models) != batch:
        raise ConfigError(f"{len(models)} plant models for {batch} runs of the controller")
    return models, fv, fs, smooth, eps


@dataclass
class _Chunk:
    """Runs ``rows`` of the batch as one MuJoCo model of stacked arms."""

    rows: slice
    model: Any
    data: Any
    qadr: np.ndarray   # (b, n) qpos addresses
    dadr: np.ndarray   # (b, n) dof addresses
    ctrl: np.ndarray | None  # (b, n) actuator ids (motor lag)
    act: np.ndarray | None   # (b, n) activation addresses


def _initial(x: object, what: str, batch: int, n: int) -> np.ndarray:
    arr = as_real(x, what)
    if not (arr.shape == (n,) or arr.shape == (batch, n) or arr.shape == (1, n)):
        raise ConfigError(f"{what} must have shape ({n},) or ({batch}, {n}) (the batch of the "
                          f"controller), got {arr.shape}")
    return np.array(np.broadcast_to(arr, (batch, n)), dtype=float)


def _lag(actuator: Actuator | None, options: MujocoOptions) -> float:
    """The motor lag [s] from ``options`` or a scenario's actuator (a lag, no rate limit)."""
    if actuator is None or not actuator.active:
        return options.motor_lag
    if math.isfinite(actuator.rate_limit):
        raise ConfigError("the MuJoCo plant models an actuator's first-order lag, not its rate "
                          "limit: use the Pinocchio plant for actuator.rate_limit")
    if options.motor_lag and options.motor_lag != actuator.tau:
        raise ConfigError(f"two motor lags: motor_lag = {options.motor_lag} s and "
                          f"actuator.tau = {actuator.tau} s; give one")
    return float(actuator.tau)


def simulate_mujoco(
    plant: Any,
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
    wrap: np.ndarray | None = None,
    scenario: str = "",
    joint_names: tuple[str, ...] = (),
    actuator: Actuator | None = None,
    sensor: Sensor | None = None,
    threads: int | None = None,
    options: MujocoOptions | None = None,
    coulomb: Literal["substep", "stage"] | None = None,
) -> SimResult:
    """:func:`arm3dof.simulate.simulate` with the plant integrated by MuJoCo's RK4.

    The arguments are ``simulate``'s (without ``backend``) and ``options``, what MuJoCo adds
    to the rigid-body plant (:class:`~arm3dof.model.mujoco_options.MujocoOptions`).
    ``plant`` is a :class:`~arm3dof.model.dynamics.Dynamics` or a
    :class:`~arm3dof.model.batch.PlantBatch` (one model per run, its own friction), see
    :func:`plant_models`. ``actuator`` may be a lag without a rate limit (MuJoCo's
    actuator dynamics; the same as ``options.motor_lag``). ``threads``: MuJoCo models
    stepped in parallel, the batch split among them (None: 1; see the module docstring).
    See the module docstring for when each force is
    evaluated. ``coulomb`` (None: ``options.coulomb``): when Coulomb friction is
    evaluated, ``"substep"`` (at each
    substep's start, through ``qfrc_applied``) or ``"stage"`` (at every RK4 stage, through
    MuJoCo's passive-force callback, as the Pinocchio plant: :mod:`.stages`; such runs are
    serialised in the process).

    Returns:
        the :class:`~arm3dof.simulate.result.SimResult` ``simulate`` returns (``tau`` the motor's
        torque when there is a lag).

    Raises:
        Diverged: a run diverged and ``on_divergence`` says raise.
        ConfigError: inconsistent times, shapes or options.
    """
    if not isinstance(controller, Controller):
        raise ConfigError(f"controller must be a Controller, got {type(controller).__name__}")
    options = MujocoOptions() if options is None else options
    if not isinstance(options, MujocoOptions):
        raise ConfigError(f"options must be MujocoOptions, got {type(options).__name__}")
    batch, n = controller.batch, controller.n
    models, fv_b, fs_b, smooth_b, eps_b = plant_models(plant, batch)
    if models[0].nv != n or models[0].nq != n:
        raise ConfigError(f"controller drives {n} joints, the plant has {models[0].nv}")
    if on_divergence not in ("auto", "raise", "mark"):
        raise ConfigError(f"on_divergence must be one of auto, raise, mark, got "
                          f"{on_divergence!r}")
    if isinstance(max_speed, bool) or not isinstance(max_speed, int | float) or not (
            max_speed > 0):
        raise ConfigError(f"max_speed must be a number > 0 rad/s, got {max_speed!r}")
    steps = control_steps(duration, h)
    check_substeps(substeps, steps)
    check_batch(batch, steps, n)
    lag = _lag(actuator, options)
    coulomb = options.coulomb if coulomb is None else coulomb  # type: ignore[assignment]
    if coulomb not in ("substep", "stage"):
        raise ConfigError(f"coulomb must be 'substep' or 'stage', got {coulomb!r}")
    t = np.arange(steps + 1) * h
    mode = ("raise" if batch == 1 else "mark") if on_divergence == "auto" else on_divergence
    q = _initial(q0, "q0", batch, n)
    v = np.zeros((batch, n)) if v0 is None else _initial(v0, "v0", batch, n)
    if not (np.all(np.isfinite(q)) and np.all(np.isfinite(v))):
        raise ConfigError("the initial state must be finite")
    wrap_mask = None if wrap is None else np.asarray(wrap, dtype=bool).reshape(n)
    q_ref, v_ref, a_ref = (np.ascontiguousarray(x, dtype=float) for x in reference.sample(t))
    if q_ref.shape != (t.size, n):
        raise ConfigError(f"the reference gives positions of shape {q_ref.shape}; the plant "
                          f"needs ({t.size}, {n})")
    moving = np.any(v_ref != 0, axis=1)
    tau_d = (np.asarray(disturbance.sample(t, n), dtype=float)
             if disturbance is not None and disturbance.active else None)

    # friction: viscous into dof_damping, Coulomb per run (B, n) at every substep's start
    fv = np.zeros((batch, n))
    fs = np.zeros((batch, n))
    smooth, eps = False, 1.0
    if friction is not None and friction.active and fs_b is not None:
        raise ConfigError("this PlantBatch carries its own friction: pass friction=None (the "
                          "MuJoCo plant takes one of the two)")
    if friction is not None and friction.active:
        fv[:] = np.asarray(friction.viscous, dtype=float)
        fs[:] = np.asarray(friction.coulomb, dtype=float)
        smooth, eps = friction.law == "smooth", float(friction.eps)
    elif fv_b is not None and fs_b is not None:
        fv[:], fs[:], smooth, eps = fv_b, fs_b, smooth_b, eps_b
    at_stages = coulomb == "stage" and bool(np.any(fs))
    at_substeps = coulomb == "substep" and bool(np.any(fs))
    opts = replace(options, motor_lag=lag)

    if threads is None:  # measured: no gain from a second thread on a loaded machine
        threads = 1
    if isinstance(threads, bool) or not isinstance(threads, int) or threads < 1:
        raise ConfigError(f"threads must be an integer >= 1, got {threads!r}")
    nchunks = min(threads, batch)
    bounds = np.linspace(0, batch, nchunks + 1).round().astype(int)
    chunks: list[_Chunk] = []
    for a, b in zip(bounds[:-1], bounds[1:], strict=True):
        m = build_model(models[a:b], timestep=h / substeps, options=opts,
                        viscous=list(fv[a:b]))
        d = mujoco.MjData(m)
        qadr, dadr = joint_addresses(m, b - a, models[a])
        ctrl, act = actuator_addresses(m, b - a, models[a]) if lag > 0 else (None, None)
        d.qpos[qadr] = q[a:b]
        d.qvel[dadr] = v[a:b]
        chunks.append(_Chunk(slice(int(a), int(b)), m, d, qadr, dadr, ctrl, act))
    q_start, v_start = q.copy(), v.copy()

    rec_q = np.empty((batch, t.size, n))
    rec_v = np.empty((batch, t.size, n))
    rec_u = np.empty((batch, t.size, n))
    rec_s = np.empty((batch, t.size, n)) if controller.has_surface else None
    rec_tau = np.empty((batch, t.size, n)) if lag > 0 else None
    diverged = np.zeros(batch, dtype=bool)
    diverged_k = np.full(batch, t.size, dtype=int)
    controller.reset(h, wrap_mask)
    sensed = sensor is not None and sensor.active
    sense = sensor.start(q, v, h) if sensor is not None and sensed else None
    held = np.empty((batch, n))
    u_cmd = np.empty((batch, n))

    def advance(c: _Chunk) -> None:
        """``substeps`` MuJoCo steps of one chunk with the held torque."""
        m, d, rows = c.model, c.data, c.rows
        if c.ctrl is not None:
            d.ctrl[c.ctrl] = u_cmd[rows]
        if not at_substeps:
            d.qfrc_applied[c.dadr] = held[rows]
            mujoco.mj_step(m, d, substeps)
            return
        fs_c = fs[rows]
        for _ in range(substeps):
            vel = d.qvel[c.dadr]
            sgn = np.tanh(vel / eps) if smooth else np.sign(vel)
            d.qfrc_applied[c.dadr] = held[rows] - fs_c * sgn
            mujoco.mj_step(m, d)

    stage_ctx = (coulomb_at_every_stage([(c.data, c.dadr, fs[c.rows], smooth, eps)
                                         for c in chunks]) if at_stages else nullcontext())
    stage_ctx.__enter__()  # raises before anything runs if the callback is taken
    pool = ThreadPoolExecutor(len(chunks)) if len(chunks) > 1 else None
    try:
        for i in range(t.size):
            rec_q[:, i] = q
            rec_v[:, i] = v
            qm, vm = (q, v) if sense is None else sense.measure(q, v)
            u, s = controller.compute(qm, vm, q_ref[i], v_ref[i], a_ref[i], bool(moving[i]))
            rec_u[:, i] = u
            if rec_s is not None and s is not None:
                rec_s[:, i] = s
            if rec_tau is not None:
                for c in chunks:
                    assert c.act is not None
                    if i == 0:  # the motor's torque starts at the first command
                        c.data.act[c.act] = u[c.rows]
                    rec_tau[c.rows, i] = c.data.act[c.act]
            if i == steps:
                break
            if rec_tau is not None:  # the motor carries u; qfrc_applied only −τd
                u_cmd[:] = u
                u_cmd[diverged] = 0.0
                held[:] = 0.0
            else:
                held[:] = u
            if tau_d is not None:
                held -= tau_d[i]
            held[diverged] = 0.0
            if pool is None:
                advance(chunks[0])
            else:
                list(pool.map(advance, chunks))
            for c in chunks:
                q[c.rows] = c.data.qpos[c.qadr]
                v[c.rows] = c.data.qvel[c.dadr]
            if math.isfinite(q.sum()) and math.isfinite(v.sum()) and (
                    np.abs(v).max() <= max_speed) and not diverged.any():
                continue
            bad = ~(np.isfinite(q).all(axis=1) & np.isfinite(v).all(axis=1))
            bad |= (np.abs(v) > max_speed).any(axis=1)
            bad &= ~diverged
            if bad.any():
                runs = np.flatnonzero(bad)
                if mode == "raise":
                    raise Diverged(
                        f"{scenario or 'simulation'}: run {int(runs[0])} diverged at t = "
                        f"{float(t[i + 1]):.4g} s on the MuJoCo plant (non-finite state or "
                        f"|v| > {max_speed:g} rad/s); try smaller gains, a smaller control "
                        f"period h (now {h} s) or more substeps (now {substeps})",
                        time=float(t[i + 1]), runs=runs.tolist())
                diverged |= bad
                diverged_k[bad] = i + 1
            q[diverged], v[diverged] = q_start[diverged], v_start[diverged]
            for c in chunks:  # park the diverged runs at their start
                d = c.data
                d.qpos[c.qadr] = q[c.rows]
                d.qvel[c.dadr] = v[c.rows]
                if c.act is not None:
                    d.act[c.act[diverged[c.rows]]] = 0.0
                d.qacc_warmstart[:] = 0.0
    finally:
        stage_ctx.__exit__(None, None, None)
        if pool is not None:
            pool.shutdown()

    for b in np.flatnonzero(diverged):
        for arr in (rec_q, rec_v, rec_u, rec_s, rec_tau):
            if arr is not None:
                arr[b, diverged_k[b]:] = np.nan
    diverged_at = np.where(diverged, t[np.minimum(diverged_k, t.size - 1)], np.nan)
    e = rec_q - q_ref[None]
    if wrap_mask is not None and wrap_mask.any():
        e[..., wrap_mask] = np.remainder(e[..., wrap_mask] + np.pi, 2 * np.pi) - np.pi
    return SimResult(
        t=t, q=rec_q, v=rec_v, u=rec_u, q_ref=q_ref, v_ref=v_ref, a_ref=a_ref, e=e, s=rec_s,
        diverged=diverged, diverged_at=diverged_at, joint_names=tuple(joint_names),
        controller=controller.name, scenario=scenario, h=h,
        torque_limit=controller.torque_limit, tau=rec_tau,
    )
