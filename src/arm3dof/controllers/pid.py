"""PID with model feed-forward (4.22): ``u = u_ff − Kp∘e − Kd∘ė − Ki∘∫e dt``.

The integral uses the trapezoid rule as the appendix code does, starting from a zero
previous sample: ``z_k = z_{k−1} + h/2 (e_k + e_{k−1})`` with ``e_{−1} = 0``. With torque
limits, an update that would push a saturated torque further out is skipped (anti-windup
by conditional integration, :meth:`Controller.winding_up`).
"""

from __future__ import annotations

import numpy as np

from .base import Controller, register

__all__ = ["PID"]


@register
class PID(Controller):
    """PID with feed-forward; the thesis shares Kp, Ki, Kd between the joints.

    Gains: ``kp`` [N·m/rad], ``ki`` [N·m/(rad·s)], ``kd`` [N·m·s/rad], all >= 0. The PSO
    vector is ``[Kp, Ki, Kd]`` (shared by all joints, Table 5.11).
    """

    name = "pid"
    gain_names = ("kp", "ki", "kd")
    gain_doc = {"kp": "proportional [N·m/rad]", "ki": "integral [N·m/(rad·s)]",
                "kd": "derivative [N·m·s/rad]"}
    has_surface = False
    shared_vector = True

    def reset(self, h: float, wrap: np.ndarray | None = None) -> None:
        super().reset(h, wrap)
        self._z = np.zeros((self.batch, self.n))
        self._e_prev = np.zeros((self.batch, self.n))

    def compute(self, q, v, q_ref, v_ref, a_ref, moving):  # type: ignore[override]
        e = self.error(q, q_ref)
        ed = v - v_ref
        dz = 0.5 * self.h * (e + self._e_prev)
        self._z += dz
        self._e_prev = e
        g = self.gains
        u = self.feedforward(q, v, v_ref, a_ref, moving)
        u -= g["kp"] * e + g["kd"] * ed + g["ki"] * self._z
        wind = self.winding_up(u, -g["ki"] * dz)
        if wind is not None and wind.any():  # anti-windup: undo this step's integration
            self._z -= np.where(wind, dz, 0.0)
            u += np.where(wind, g["ki"] * dz, 0.0)
        return self.saturate(u), None
