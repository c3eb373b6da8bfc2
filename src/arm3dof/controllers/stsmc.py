"""Super-twisting sliding-mode control (4.13).

``u = u_ff − k1∘|s|^½∘sw(s) + w``, ``w = −∫ k2∘sw(s) dt``, ``s = c∘e + ė``. As in the
appendix code, ``sw(s) = tanh(s/0.6)`` by default and ``w`` is integrated by the trapezoid
rule from a zero previous sample. With torque limits, an update of ``w`` that would push a
saturated torque further out is skipped (anti-windup, :meth:`Controller.winding_up`).
"""

from __future__ import annotations

import numpy as np

from .base import Controller, register, switch

__all__ = ["STSMC"]


@register
class STSMC(Controller):
    """Super-twisting SMC with model feed-forward.

    Gains: ``k1`` [N·m/(rad/s)^½], ``k2`` [N·m/s], ``c`` [1/s], all >= 0. PSO vector
    ``[k11..k1n, k21..k2n, c1..cn]`` (Table 5.1).
    """

    name = "stsmc"
    gain_names = ("k1", "k2", "c")
    gain_doc = {"k1": "proportional twisting gain [N·m/(rad/s)^½]",
                "k2": "integral twisting gain [N·m/s]", "c": "sliding-surface slope [1/s]"}
    default_eps = 0.6

    def reset(self, h: float, wrap: np.ndarray | None = None) -> None:
        super().reset(h, wrap)
        self._w = np.zeros((self.batch, self.n))
        self._prev = np.zeros((self.batch, self.n))

    def compute(self, q, v, q_ref, v_ref, a_ref, moving):  # type: ignore[override]
        g = self.gains
        s = g["c"] * self.error(q, q_ref) + (v - v_ref)
        sw = switch(s, self.switching, self.eps)
        term = -g["k2"] * sw
        dw = 0.5 * self.h * (term + self._prev)
        self._w += dw
        self._prev = term
        u = self.feedforward(q, v, v_ref, a_ref, moving)
        u -= g["k1"] * np.sqrt(np.abs(s)) * sw
        u += self._w
        wind = self.winding_up(u, dw)
        if wind is not None and wind.any():  # anti-windup: undo this step's integration
            self._w -= np.where(wind, dw, 0.0)
            u -= np.where(wind, dw, 0.0)
        return self.saturate(u), s
