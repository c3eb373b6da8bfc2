"""Implicit (backward-Euler) super-twisting sliding-mode control.

The super-twisting law of STSMC (4.13), ``v = −k1 |s|^½ sgn(s) + w``, ``ẇ = −k2 sgn(s)``,
discretised implicitly as Brogliato, Polyakov & Efimov propose ("The implicit discretization
of the super-twisting sliding-mode control algorithm", IEEE Transactions on Automatic
Control 65(8), 2020; also Brogliato & Polyakov, "Digital implementation of sliding-mode
control via the implicit method: a tutorial", Int. J. Robust Nonlinear Control 31(9),
2021): the control of each sample is the one that the *next* sliding variable, predicted by
the controller's model, makes consistent with the law. The explicit law evaluates
``|s|^½ sgn(s)`` at the sampled ``s`` and holds it for ``h``; where the joint's inertia is
small that overshoots the surface and chatters (numerical chattering). The implicit law
cannot overshoot the predicted surface, and on it the set-valued sign takes exactly the
value that keeps it there.

Derivation, per joint and sample (``h`` the control period). Between samples the
controller's model predicts ``ṡ = d + b v``: ``b`` the joint's acceleration per unit torque
(below) and ``d`` the drift the feed-forward leaves, ``d = c∘ė − M⁻¹ C(q, q̇) ė`` for the
thesis's law (``u_ff`` holds ``C(q, q̇) q̇r``, not ``C(q, q̇) q̇``, and no ``−M c∘ė``) and
``d = −M⁻¹ C(q, q̇) ė`` for the ``full`` law. Backward Euler of the law on that model::

    s⁺ = s + h d + h b (−k1 |s⁺|^½ sgn(s⁺) + w⁺),     w⁺ = w − h k2 σ,   σ ∈ Sgn(s⁺)

with ``Sgn`` the set-valued sign (``[−1, 1]`` at 0). Eliminating ``w⁺``, with
``z = s + h d + h b w`` [rad/s], ``α = h b k1`` [(rad/s)^½] and ``β = h² b k2`` [rad/s]::

    s⁺ + α |s⁺|^½ sgn(s⁺) + β σ = z

The left side is a maximal monotone function of ``s⁺``, so there is one solution:

* ``|z| <= β`` (the dead zone): ``s⁺ = 0`` and ``σ = z / β``, so ``w⁺ = w − z / (h b)`` and
  ``v = w⁺ = −(s + h d) / (h b)``: the torque that lands on the surface in one step.
* ``|z| > β``: ``sgn(s⁺) = sgn(z)`` and ``r = |s⁺|^½ >= 0`` solves the quadratic
  ``r² + α r − (|z| − β) = 0``, ``r = 2 (|z| − β) / (α + sqrt(α² + 4 (|z| − β)))``; then
  ``w⁺ = w − h k2 sgn(z)`` and ``v = −k1 r sgn(z) + w⁺``.

As ``h → 0``, ``s⁺ → s`` and the law tends to the explicit one. The torque is
``u = u_ff + v`` with STSMC's feed-forward and surface ``s = c∘e + ė`` (the ``full`` law's
``−M c∘ė`` included). Where it differs from STSMC: the discretisation; the prediction,
which anticipates the drift ``d`` that STSMC leaves to its switching term (on the thesis
arm that drift is large where joint 1's inertia dips and the arm's motion spins it up, the
``Ṁ q̇`` part of ``C q̇``; without it the implicit law brakes too late there); the switching
function, the exact set-valued sign (the point of the implicit law, so it takes no
``switching``/``eps`` option; STSMC's default ``tanh(s/0.6)`` weakens the law near the
surface); and the integral of ``w``, backward Euler where STSMC uses the trapezoid rule.

The input gain comes from the controller's model at the sample:
``b_j = Σ_i |(M⁻¹(q))_ji|`` [rad/(s²·N·m)], the largest acceleration of joint j per unit
torque on every joint (equal to ``(M⁻¹)_jj`` on a decoupled joint, such as joint 1 of the
thesis arm). The one-step model ignores the coupling of ``v``; with this ``b`` the dead-zone
correction ``s⁺ = (I − M⁻¹ diag(b)⁻¹) s`` still contracts every mode, because
``diag(b)⁻¹ M⁻¹`` has absolute row sums 1 and real positive eigenvalues (it is similar to a
symmetric positive definite matrix), hence eigenvalues in (0, 1].

With torque limits, an update of ``w`` that would push a saturated torque further out is
skipped (anti-windup, :meth:`Controller.winding_up`). The one-step prediction assumes the
torque it computes is applied; a saturated torque is not, so under limits that bind for long
the law loses its advantage (on the thesis's step with limits [6, 30, 10] N·m joint 2
overshoots by about 265 % before it settles). Back-calculating ``w`` to the saturated torque
instead was tried and is worse (the integral then holds the gravity torque's excess and the
error stalls). Seeber & Andritsch, "Proper implicit discretization of the super-twisting
controller — without and with actuator saturation" (Automatica 173, 2025), give an implicit
law with saturation built in; it is not implemented here.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .base import Controller, Design
from .ops import Ops
from .registry import register
from .stsmc import STSMC
from .theory import Theory

__all__ = ["ISTSMC"]


def implicit_twist(z: Any, alpha: Any, beta: Any, ops: Ops | None = None) -> tuple[Any, Any]:
    """Solve ``x + α |x|^½ sgn(x) + β Sgn(x) ∋ z`` for ``x``; also the selected sign ``σ``.

    Args:
        z: the predicted sliding variable without the law's own terms [rad/s], any shape.
        alpha: ``h b k1`` [(rad/s)^½], >= 0, broadcastable to ``z``.
        beta: ``h² b k2`` [rad/s], >= 0, broadcastable to ``z``.
        ops: the array namespace (:mod:`arm3dof.controllers.ops`); NumPy by default.

    Returns:
        ``(r, σ)``: ``r = |x|^½`` [(rad/s)^½] and ``σ ∈ Sgn(x)`` (``z/β`` in the dead zone),
        so that ``x = sgn(z) r²``.
    """
    xp: Any = np if ops is None else ops
    excess = xp.abs(z) - beta
    outside = excess > 0
    room = xp.where(outside, excess, 0.0)
    root = xp.sqrt(alpha * alpha + 4.0 * room)
    denom = alpha + root
    r = xp.where(outside, 2.0 * room / xp.where(denom > 0, denom, 1.0), 0.0)
    inside = xp.where(beta > 0, z / xp.where(beta > 0, beta, 1.0), 0.0)
    sigma = xp.where(outside, xp.sign(z), xp.clip(inside, -1.0, 1.0))
    return r, sigma


@register
class ISTSMC(Controller):
    """Implicit super-twisting SMC with model feed-forward (see the module docstring).

    Gains: ``k1`` [N·m/(rad/s)^½], ``k2`` [N·m/s], ``c`` [1/s], all >= 0, as STSMC's. PSO
    vector ``[k11..k1n, k21..k2n, c1..cn]``, searched within the thesis's STSMC bounds on
    its arm (Table 5.1).

    Defaults: STSMC's. On the thesis arm they are the thesis's STSMC gains (Table 4.1):
    the thesis never ran this law, but with the same gains the difference from STSMC is the
    discretisation alone, which is what this law is for.
    """

    name = "istsmc"
    label = "ISTSMC"
    summary = "implicit (backward-Euler) super-twisting SMC (Brogliato et al., IEEE TAC 2020)"
    schema = STSMC.schema
    theory = Theory(surface="c", twisting=("k1", "k2"))
    options = frozenset({"law", "torque_limit", "anti_windup"})
    cost_weight = STSMC.cost_weight
    iterations = STSMC.iterations
    color = "#17becf"  # cyan

    @classmethod
    def default_gains(cls, design: Design) -> dict[str, np.ndarray]:
        return STSMC.default_gains(design)

    state_names = ("w",)

    def prediction(self, ops: Ops, g: Any, q: Any, v: Any, ed: Any) -> tuple[Any, Any]:
        """The model's ``ṡ = d + b v`` at the sample: ``(d [rad/s²], b [rad/(s²·N·m)])``,
        each (B, n), with ``ed = ė`` [rad/s] (module docstring)."""
        minv = ops.inverse_inertia(q)
        b = ops.abs_row_sum(minv)
        d = -ops.matvec(minv, ops.coriolis_times(q, v, ed))
        if self.law == "thesis":
            d = d + g["c"] * ed
        return d, b

    def control(self, ops, g, state, q, v, q_ref, v_ref, a_ref):  # type: ignore[override]
        h, w = self.h, state["w"]
        ed = v - v_ref
        s = g["c"] * self.error(q, q_ref, ops) + ed
        d, b = self.prediction(ops, g, q, v, ed)
        z = s + h * (d + b * w)
        r, sigma = implicit_twist(z, h * b * g["k1"], h * h * b * g["k2"], ops)
        dw = -h * g["k2"] * sigma
        u = self.feedforward(ops, g, q, v, v_ref, a_ref)
        u = u + (-g["k1"] * r * ops.sign(z) + w + dw)
        wind = self.winding_up(u, dw, ops)
        if wind is not None:  # anti-windup: keep w where it would wind up
            u = u - ops.where(wind, dw, 0.0)
            dw = ops.where(wind, 0.0, dw)
        return self.saturate(u, ops), s, {"w": w + dw}
