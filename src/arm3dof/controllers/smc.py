"""Sliding-mode control (4.20): ``u = u_ff − k∘s − η∘sw(s)``, ``s = c∘e + ė``.

The appendix code uses ``sw(s) = tanh(s/0.9)``; section 5.2.2 also shows ``sign`` (chattering).
"""

from __future__ import annotations

import numpy as np

from .base import Controller, Design, switch
from .registry import register
from .schema import Gain, GainSchema
from .theory import Theory

__all__ = ["SMC"]


@register
class SMC(Controller):
    """SMC with model feed-forward.

    Gains: ``eta`` switching gain [N·m], ``k`` surface gain [N·m·s/rad], ``c`` surface slope
    [1/s], all >= 0. PSO vector ``[η1..ηn, k1..kn, c1..cn]`` (Table 5.6).

    Defaults for any arm (:meth:`default_gains`), from the diagonal PD design
    :meth:`Design.pd_gains` (``Kp``, ``Kd``): near the surface the law is PD with
    ``Kp = (k + η/ε) c`` and ``Kd = k + η/ε``, so ``c = Kp/Kd``, ``k = 0.8 Kd`` and
    ``η = 0.2 Kd ε`` (a fifth of the gain in the switching term).

    Describing function (its :attr:`theory`): ``k + η N_sw(A)``, the linear term and the
    switching function's describing function (``4/(πA)`` for sign; computed for tanh, sat).
    """

    name = "smc"
    summary = "sliding-mode control with model feed-forward (thesis 4.20)"
    schema = GainSchema((Gain("eta", "switching gain [N·m]"),
                         Gain("k", "proportional surface gain [N·m·s/rad]"),
                         Gain("c", "sliding-surface slope [1/s]")))
    theory = Theory(surface="c", reaching="eta", describing=(("k", "linear"),
                                                             ("eta", "switch")))
    options = frozenset({"law", "switching", "eps", "torque_limit", "anti_windup"})
    default_eps = 0.9
    color = "#ff7f0e"  # orange

    @classmethod
    def default_gains(cls, design: Design) -> dict[str, np.ndarray]:
        kp, kd = design.pd_gains()
        eps = cls.default_eps
        return {"eta": 0.2 * kd * eps, "k": 0.8 * kd, "c": kp / kd}

    def control(self, ops, g, state, q, v, q_ref, v_ref, a_ref):  # type: ignore[override]
        s = g["c"] * self.error(q, q_ref, ops) + (v - v_ref)
        u = self.feedforward(ops, g, q, v, v_ref, a_ref)
        u = u - (g["k"] * s + g["eta"] * switch(s, self.switching, self.eps, ops))
        return self.saturate(u, ops), s, {}
