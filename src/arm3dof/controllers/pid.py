"""PID with model feed-forward (4.22): ``u = u_ff − Kp∘e − Kd∘ė − Ki∘∫e dt``.

The integral uses the trapezoid rule as the appendix code does, starting from a zero
previous sample: ``z_k = z_{k−1} + h/2 (e_k + e_{k−1})`` with ``e_{−1} = 0``. With torque
limits, an update that would push a saturated torque further out is skipped (anti-windup
by conditional integration, :meth:`Controller.winding_up`).
"""

from __future__ import annotations

import numpy as np

from .base import Controller, Design
from .registry import register
from .schema import Gain, GainSchema

__all__ = ["PID"]


@register
class PID(Controller):
    """PID with feed-forward; the thesis shares Kp, Ki, Kd between the joints.

    Gains: ``kp`` [N·m/rad], ``ki`` [N·m/(rad·s)], ``kd`` [N·m·s/rad], all >= 0. The PSO
    vector is ``[Kp, Ki, Kd]`` (shared by all joints, Table 5.11).

    Defaults for any arm (:meth:`default_gains`): ``Kp``, ``Kd`` of the diagonal PD design
    :meth:`Design.pd_gains` (for one decoupled joint of inertia ``m``: ``Kp = m ωn²``,
    ``Kd = 2ζ m ωn``, ωn = 10 rad/s, ζ = 1.5; on a coupled arm set by its slowest and fastest
    modes at the control period), and ``Ki = 0.005 r Kp`` with ``r`` the slowest decay rate
    [1/s]: the integral of the error over a step, about ``e0 / r``, then adds an overshoot of
    at most 0.5 %, so the integral removes a constant load without slowing the step.
    """

    name = "pid"
    summary = "PID with model feed-forward (thesis 4.22)"
    schema = GainSchema((Gain("kp", "proportional [N·m/rad]"),
                         Gain("ki", "integral [N·m/(rad·s)]"),
                         Gain("kd", "derivative [N·m·s/rad]")), shared_vector=True)
    cost_weight = 0.1
    iterations = 20
    color = "#1f77b4"  # blue

    @classmethod
    def default_gains(cls, design: Design) -> dict[str, np.ndarray]:
        kp, kd = design.pd_gains()
        rate = np.minimum(design.slowest_rate(), kp / kd)  # the slowest decay [1/s]
        return {"kp": kp, "ki": 0.005 * rate * kp, "kd": kd}

    state_names = ("z", "e_prev")

    def control(self, ops, g, state, q, v, q_ref, v_ref, a_ref):  # type: ignore[override]
        e = self.error(q, q_ref, ops)
        ed = v - v_ref
        dz = 0.5 * self.h * (e + state["e_prev"])
        z = state["z"] + dz
        u = self.feedforward(ops, g, q, v, v_ref, a_ref)
        u = u - (g["kp"] * e + g["kd"] * ed + g["ki"] * z)
        wind = self.winding_up(u, -g["ki"] * dz, ops)
        if wind is not None:  # anti-windup: undo this step's integration
            undo = ops.where(wind, dz, 0.0)
            z, u = z - undo, u + g["ki"] * undo
        return self.saturate(u, ops), None, {"z": z, "e_prev": e}
