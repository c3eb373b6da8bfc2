"""PD control with gravity compensation, as a plug-in controller for arm3dof.

    u = G(q) − Kp∘e − Kd∘ė        e = q − q_ref,  ė = q̇ − q̇_ref

the classic regulator whose set-point stability Takegaki and Arimoto proved with the
mechanical energy as a Lyapunov function (ASME J. Dyn. Syst. Meas. Control, 1981). Use it
in any command::

    arm3dof run step --controller examples/controllers/pd_gravity.py:PDGravity
    arm3dof tune examples/controllers/pd_gravity.py:PDGravity --robot ur5
"""

from __future__ import annotations

import numpy as np

from arm3dof import Controller, Design


class PDGravity(Controller):
    """PD + gravity compensation. Gains: ``kp`` [N·m/rad], ``kd`` [N·m·s/rad], >= 0."""

    name = "pd_gravity"
    summary = "PD with gravity compensation (Takegaki & Arimoto 1981)"
    gain_names = ("kp", "kd")
    gain_doc = {"kp": "proportional [N·m/rad]", "kd": "derivative [N·m·s/rad]"}

    @classmethod
    def default_gains(cls, design: Design) -> dict[str, np.ndarray]:
        m = design.inertia  # effective inertia per joint [kg·m²]
        return {"kp": m * design.wn**2, "kd": 2 * design.zeta * m * design.wn}

    def control(self, ops, g, state, q, v, q_ref, v_ref, a_ref):
        """The law, written once against ``ops`` (NumPy arrays, or CasADi symbols for the
        native loop): returns the torque, no sliding variable, no internal state."""
        u = ops.gravity(q) - g["kp"] * self.error(q, q_ref, ops) - g["kd"] * (v - v_ref)
        return self.saturate(u, ops), None, {}
