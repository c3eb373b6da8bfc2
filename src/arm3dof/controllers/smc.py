"""Sliding-mode control (4.20): ``u = u_ff − k∘s − η∘sw(s)``, ``s = c∘e + ė``.

The appendix code uses ``sw(s) = tanh(s/0.9)``; section 5.2.2 also shows ``sign`` (chattering).
"""

from __future__ import annotations

from .base import Controller, register, switch

__all__ = ["SMC"]


@register
class SMC(Controller):
    """SMC with model feed-forward.

    Gains: ``eta`` switching gain [N·m], ``k`` surface gain [N·m·s/rad], ``c`` surface slope
    [1/s], all >= 0. PSO vector ``[η1..ηn, k1..kn, c1..cn]`` (Table 5.6).
    """

    name = "smc"
    gain_names = ("eta", "k", "c")
    gain_doc = {"eta": "switching gain [N·m]", "k": "proportional surface gain [N·m·s/rad]",
                "c": "sliding-surface slope [1/s]"}
    default_eps = 0.9

    def compute(self, q, v, q_ref, v_ref, a_ref, moving):  # type: ignore[override]
        g = self.gains
        s = g["c"] * self.error(q, q_ref) + (v - v_ref)
        u = self.feedforward(q, v, v_ref, a_ref, moving)
        u -= g["k"] * s + g["eta"] * switch(s, self.switching, self.eps)
        return self.saturate(u), s
