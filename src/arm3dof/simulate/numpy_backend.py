"""The NumPy backend: the reference path of a :class:`~.problem.Problem`.

Each control period ``h`` the law (:meth:`~arm3dof.controllers.base.Controller.compute`) is
evaluated on the sampled (or sensed) state and its torque is held while the plant is
integrated by classic RK4 over ``substeps`` steps with the plant's batched forward
dynamics (:meth:`~arm3dof.model.plant.Plant.aba_kernel`) between NumPy stages; friction
acts inside every stage, an actuator lag is evaluated exactly at the stage times.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from ..exceptions import Diverged
from ..model.perturbations import subtract_friction
from ..model.plant import AbaKernel
from .blame import divergence_cause
from .problem import Problem, raise_diverged, result_of
from .result import SimResult

__all__ = ["run"]


def run(p: Problem, aba: AbaKernel, note: str = "", *, blame: bool = True) -> SimResult:
    """Simulate ``p`` with the forward dynamics ``aba`` (the plant's kernel for the batch);
    ``note``: why the native loop did not take it (recorded in the result); ``blame``:
    when a run diverges, find the input that caused it (:mod:`.blame`; recorded in
    ``SimResult.divergence_cause`` and said by :class:`Diverged`).

    Raises:
        Diverged: a run diverged and ``p.mode`` is ``"raise"``.
        ConfigError: Levant's differentiator would take too many steps
            (:meth:`~.sensor.Sensor.check_work`).
    """
    if p.sensor is not None:
        p.sensor.check_work(p.steps, p.q0.shape[0])
    cause = ""
    controller, t, h, substeps = p.controller, p.t, p.h, p.substeps
    batch, n = p.q0.shape
    steps, mode, max_speed = p.steps, p.mode, p.max_speed
    q_ref, v_ref, a_ref, moving = p.q_ref, p.v_ref, p.a_ref, p.moving
    tau_d = p.tau_d if p.tau_d is not None else np.zeros((t.size, n))
    # state as one (2, B, n) array: x[0] = q, x[1] = v (each C-contiguous for Pinocchio)
    x = np.empty((2, batch, n))
    x[0] = p.q0
    x[1] = p.v0
    x_start = x.copy()

    # recorded straight into the result's (B, T, n) layout: no time-major copy to transpose
    # (that copy was 40 % of a run's peak memory; docs/reliability.md, "Bounded work")
    q_out = np.empty((batch, t.size, n))
    v_out = np.empty((batch, t.size, n))
    u_out = np.empty((batch, t.size, n))
    s_out = np.empty((batch, t.size, n)) if controller.has_surface else None
    diverged = np.zeros(batch, dtype=bool)
    diverged_k = np.full(batch, t.size, dtype=int)

    fr = p.friction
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
    act = p.actuator
    sense = p.sensor.start(x[0], x[1], h) if p.sensor is not None else None
    tau_out = np.empty((batch, t.size, n)) if act is not None else None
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
        q_out[:, i] = x[0]
        v_out[:, i] = x[1]
        qm, vm = (x[0], x[1]) if sense is None else sense.measure(x[0], x[1])
        u, s = controller.compute(qm, vm, q_ref[i], v_ref[i], a_ref[i], bool(moving[i]))
        u_out[:, i] = u
        if s_out is not None and s is not None:
            s_out[:, i] = s
        if act is not None and tau_out is not None:
            tau_act = u.copy() if tau_act is None else tau_act
            tau_out[:, i] = tau_act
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
            if blame and not cause:
                q_seen, v_seen = (qm, vm) if sense is not None else (q_out[:, i], v_out[:, i])
                cause = divergence_cause(p, lambda q: run(q, aba, note, blame=False),
                                         int(runs[0]), i, q_seen, v_seen, u_out[:, i])
            if mode == "raise":
                if cause:
                    raise Diverged(f"{p.scenario or 'simulation'}: run {int(runs[0])} diverged "
                                   f"at t = {float(t[i + 1]):.4g} s: {cause}",
                                   time=float(t[i + 1]), runs=runs.tolist())
                raise_diverged(p, int(runs[0]), float(t[i + 1]), runs.tolist())
            diverged |= bad
            diverged_k[bad] = i + 1
        x[:, diverged] = x_start[:, diverged]  # park diverged runs; samples blanked below

    for b in np.flatnonzero(diverged):
        for arr in (q_out, v_out, u_out, s_out, tau_out):
            if arr is not None:
                arr[b, diverged_k[b]:] = np.nan
    result = result_of(p, q_out, v_out, u_out, s_out, tau_out, diverged, diverged_k, "numpy",
                       note)
    return replace(result, divergence_cause=cause) if cause else result
