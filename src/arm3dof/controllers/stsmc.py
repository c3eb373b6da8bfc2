"""Super-twisting sliding-mode control (4.13).

``u = u_ff − k1∘|s|^½∘sw(s) + w``, ``w = −∫ k2∘sw(s) dt``, ``s = c∘e + ė``. As in the
appendix code, ``sw(s) = tanh(s/0.6)`` by default and ``w`` is integrated by the trapezoid
rule from a zero previous sample. With torque limits, an update of ``w`` that would push a
saturated torque further out is skipped (anti-windup, :meth:`Controller.winding_up`).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from .base import Controller, Design, switch
from .registry import register
from .schema import Gain, GainSchema
from .theory import Theory

__all__ = ["STSMC"]


@register
class STSMC(Controller):
    """Super-twisting SMC with model feed-forward.

    Gains: ``k1`` [N·m/(rad/s)^½], ``k2`` [N·m/s], ``c`` [1/s], all >= 0. PSO vector
    ``[k11..k1n, k21..k2n, c1..cn]`` (Table 5.1).

    Defaults for any arm (:meth:`default_gains`), from the diagonal PD design of
    :meth:`Design.pd_gains` (``Kp``, ``Kd``) aimed at a slowest decay rate of at least
    ``RATE_MIN`` = 3/s (three times the linear laws': the smoothed law acts weaker than its
    linear design near the surface): ``c = Kp/Kd``, ``k1 = Kd sqrt(ε)/0.763`` (the
    largest gain ``|u|/|s|`` of ``k1 |s|^½ tanh(s/ε)``, reached at ``|s| ≈ 1.09 ε``, is then
    ``Kd``, so the fastest mode keeps the design's margin at the control period) and
    ``k2 = 0.01 k1`` [1/s]. Near the surface, ``tanh(s/ε)`` makes the ``k1 |s|^½`` term
    vanish like ``|s|^{3/2}`` while the ``k2`` integral acts like a spring, so a large ``k2``
    leaves ``s`` ringing; the thesis's own tuned gains have ``k2/k1`` of about 0.007–0.03.
    The same weakness near the surface is why the defaults may not settle an arm whose
    slowest mode is slow at the control period (:meth:`default_caveat`).
    """

    name = "stsmc"
    summary = "super-twisting sliding-mode control with model feed-forward (thesis 4.13)"
    schema = GainSchema((Gain("k1", "proportional twisting gain [N·m/(rad/s)^½]"),
                         Gain("k2", "integral twisting gain [N·m/s]"),
                         Gain("c", "sliding-surface slope [1/s]")))
    #: describing function ``k1 N_½(A) + k2 N_sw(A) / (jω)``: the describing functions of
    #: ``|s|^½ sw(s)`` and of the integrated ``sw(s)`` (Boiko & Fridman, IEEE TAC 2005)
    theory = Theory(surface="c", twisting=("k1", "k2"),
                    describing=(("k1", "root"), ("k2", "integral")))
    options = frozenset({"law", "switching", "eps", "torque_limit", "anti_windup"})
    default_eps = 0.6
    color = "#2ca02c"  # green

    @classmethod
    def default_gains(cls, design: Design) -> dict[str, np.ndarray]:
        kp, kd = replace(design, rate_min=cls.RATE_MIN).pd_gains()
        k1 = kd * np.sqrt(cls.default_eps) / 0.763
        return {"k1": k1, "k2": 0.01 * k1, "c": kp / kd}

    #: the slowest decay rate the default design aims at [1/s] (:attr:`Design.rate_min`)
    RATE_MIN: float = 3.0
    #: :meth:`Design.slowest_rate` [1/s] below which the defaults may not settle in 10 s
    SLOW_RATE: float = 1.5

    @classmethod
    def default_caveat(cls, design: Design) -> str | None:
        """Why the default gains may leave joints unsettled after a 10 s step, or None.

        With diagonal gains the slowest mode of a coupled arm decays at most at about
        ``RHO / (2 h κ)`` (:meth:`Design.pd_rates`); with the tanh-smoothed twisting term,
        whose gain vanishes near the surface, that mode takes longer than the run on arms
        such as Kinova (κ ≈ 120) at h = 0.01 s. A smaller h or tuned gains settle it.
        """
        rate = replace(design, rate_min=cls.RATE_MIN).slowest_rate()
        if rate >= cls.SLOW_RATE:
            return None
        return (f"with diagonal gains this arm's slowest mode decays at about {rate:.2g} 1/s "
                f"at h = {design.h:g} s (its joints are coupled: λ_max/λ_min = "
                f"{design.lam_max / design.lam_min:.0f}), and the tanh-smoothed twisting term "
                "is weak near the surface, so the default gains may leave joints unsettled "
                "after 10 s")

    state_names = ("w", "prev")

    def control(self, ops, g, state, q, v, q_ref, v_ref, a_ref):  # type: ignore[override]
        s = g["c"] * self.error(q, q_ref, ops) + (v - v_ref)
        sw = switch(s, self.switching, self.eps, ops)
        term = -g["k2"] * sw
        dw = 0.5 * self.h * (term + state["prev"])
        w = state["w"] + dw
        u = self.feedforward(ops, g, q, v, v_ref, a_ref)
        u = u - g["k1"] * ops.sqrt(ops.abs(s)) * sw + w
        wind = self.winding_up(u, dw, ops)
        if wind is not None:  # anti-windup: undo this step's integration
            undo = ops.where(wind, dw, 0.0)
            w, u = w - undo, u - undo
        return self.saturate(u, ops), s, {"w": w, "prev": term}
