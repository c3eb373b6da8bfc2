"""Computed-torque control: ``u = M(q) (q̈r − Kd∘ė − Kp∘e) + C(q, q̇) q̇ + G(q)``.

The inverse-dynamics (computed-torque) law linearises and decouples the arm with its model:
if the model is exact the error obeys ``ë + Kd∘ė + Kp∘e = 0`` on every joint, whatever the
configuration, so its gains are joint *accelerations* per unit error, the same on every
arm. See Spong, Hutchinson & Vidyasagar, *Robot Modeling and Control* (Wiley, 2006),
section 8.4 ("inverse dynamics"), or Siciliano, Sciavicco, Villani & Oriolo, *Robotics:
Modelling, Planning and Control* (Springer, 2009), section 8.5.2.

Unlike the thesis's laws (whose feed-forward uses the reference velocity in ``C(q, q̇) q̇r``
and adds diagonal feedback torques), the Coriolis term here is ``C(q, q̇) q̇`` with the
measured velocity and the feedback goes through ``M(q)``; the whole torque is one RNEA call
``rnea(q, q̇, q̈r − Kd∘ė − Kp∘e)`` of the controller's model. It has no integral state (a
model error or a constant disturbance leaves a steady error ``Kp⁻¹ M⁻¹ τ_err``), hence no
anti-windup; torque limits clip the output.
"""

from __future__ import annotations

import numpy as np

from .base import Controller, Design
from .registry import register
from .schema import Gain, GainSchema

__all__ = ["CTC"]


@register
class CTC(Controller):
    """Computed torque (inverse dynamics) with PD outer loop.

    Gains: ``kp`` [1/s²] (rad/s² per rad) and ``kd`` [1/s] (rad/s² per rad/s), both >= 0:
    the outer loop is in joint-acceleration units because the law multiplies it by
    ``M(q)``. PSO vector ``[kp1..kpn, kd1..kdn]``.

    Defaults (:meth:`default_gains`), on the thesis arm as on any other: every joint
    critically damped at ``ωn = 10 rad/s`` (``kp = ωn²``, ``kd = 2 ωn``), with ``ωn`` lowered
    if needed so that ``kd h <= 0.5`` (the zero-order-held velocity loop of an exactly
    linearised joint is ``v_{k+1} = (1 − kd h) v_k``) and so that ``M_jj kp · reach`` stays
    within the torque limits (``M_jj`` the largest locked inertia along the path).
    """

    name = "ctc"
    label = "CTC"
    summary = "computed torque: M(q)(q̈r − Kd ė − Kp e) + C(q, q̇) q̇ + G(q)"
    schema = GainSchema((Gain("kp", "proportional [1/s² = (rad/s²)/rad]"),
                         Gain("kd", "derivative [1/s = (rad/s²)/(rad/s)]")))
    options = frozenset({"torque_limit"})
    cost_weight = 0.05
    iterations = 40
    color = "#9467bd"  # purple

    @classmethod
    def default_gains(cls, design: Design) -> dict[str, np.ndarray]:
        n = design.n
        wn = min(float(design.wn), 0.25 / design.h)  # kd h = 2 ωn h <= 0.5
        kp = np.full(n, wn * wn)
        if design.torque_limit is not None:
            locked = np.asarray(design.inertia if design.locked_max is None
                                else design.locked_max, dtype=float)
            lim = np.broadcast_to(np.asarray(design.torque_limit, dtype=float), (n,))
            kp = np.minimum(kp, lim / (locked * design.reach))
        return {"kp": kp, "kd": 2.0 * np.sqrt(kp)}

    @classmethod
    def default_caveat(cls, design: Design) -> str | None:
        """None: the law decouples the joints through ``M(q)``, so the coupling of the arm
        (which limits the diagonal laws' defaults) does not limit its own."""
        return None

    def control(self, ops, g, state, q, v, q_ref, v_ref, a_ref):  # type: ignore[override]
        acc = a_ref - g["kd"] * (v - v_ref) - g["kp"] * self.error(q, q_ref, ops)
        return self.saturate(ops.rnea(q, v, acc), ops), None, {}
