"""Adaptive-gain super-twisting sliding-mode control.

STSMC's law (4.13) with gains that adapt on line, after Shtessel, Taleb & Plestan, "A novel
adaptive-gain supertwisting sliding mode controller: methodology and application",
Automatica 48(5), 759–769, 2012::

    u = u_ff − k1(t) |s|^½ sw(s) + w,      ẇ = −k2(t) sw(s),      s = c∘e + ė
    k̇1 = +γ   while |s| > μ    (the gain grows until s is inside the band)
    k̇1 = −γ   while |s| <= μ   (and shrinks back inside it),   k1 >= k1(0)
    k2(t) = 2 ε k1(t),  2 ε = k2(0) / k1(0)

The paper's rate is ``ω1 sqrt(γ1/2)``, here one parameter ``γ`` per joint; its second gain
is ``β = 2 ε α + λ + 4 ε²``, a Lyapunov condition in normalised units whose constant part
``λ + 4 ε²`` has no physical scale in torque units, so here ``k2`` follows ``k1`` in
proportion (both start at, and never fall below, their given values: the paper's minimum
``α_m``). The gains then need no bound of the disturbance: they grow while the disturbance
keeps ``s`` out of the band and come back down once it is gone, instead of staying at a
worst-case value. The band does not bound the error of a run: ``|e| <= μ/c`` would hold only
once ``s`` had entered the band and stayed there, and under a persistent load the gain grows
at ``γ`` per second for as long as that takes, which can outlast a run (on the thesis arm
with a 5 kg payload at h = 0.01 s the error at 10 s is 0.0163 rad, 16 times ``μ/c``, with
``k1`` still growing; docs/controllers.md, payload sweep).

Everything else is STSMC's, so the two compare like for like: surface, feed-forward
(``law = "full"`` adds ``−M c∘ė``), switching ``sw`` (``tanh(s/0.6)`` by default, as the
thesis's code; the paper uses ``sign``), trapezoid integral of ``w`` and its anti-windup
under torque limits. The adaptation is explicit Euler at the control period and is frozen,
like ``w``, while the torque saturates and pushes outwards (a saturated actuator cannot use
a larger gain).
"""

from __future__ import annotations

import numpy as np

from .base import Controller, Design, switch
from .registry import register
from .schema import Gain, GainSchema
from .stsmc import STSMC
from .theory import Theory

__all__ = ["ASTA"]


@register
class ASTA(Controller):
    """Adaptive-gain super-twisting SMC with model feed-forward (see the module docstring).

    Gains (per joint, all >= 0; ``k1`` > 0):

    * ``k1``: the starting and smallest twisting gain [N·m/(rad/s)^½];
    * ``k2``: the starting and smallest integral gain [N·m/s] (``k2(t) = k2 k1(t)/k1``);
    * ``c``: sliding-surface slope [1/s];
    * ``gamma``: adaptation rate of ``k1`` [N·m/(rad/s)^½ per s];
    * ``mu``: the band of ``|s|`` inside which the gains shrink [rad/s].

    Defaults (:meth:`default_gains`): STSMC's ``k1, k2, c`` for the arm, ``γ = k1`` per
    second (the gain can double in a second outside the band), ``μ = c · 1 mrad`` (the band of
    ``|s|`` that a 1 mrad error with ``ė = 0`` would give; not a bound on the error of a run,
    see the module docstring). A faster adaptation drives
    the gains past what the control period allows (numerical chattering, then divergence,
    at h = 0.01 s on the thesis arm with ``γ = 3 k1`` under a 3 kg payload); the paper's law
    has no upper bound and this one adds none, since a bound below that limit also stops
    the growth that removes the steady error.
    """

    #: the position error [rad] whose ``|s| = c |e|`` is the default band's width
    STEADY_ERROR: float = 0.001

    name = "asta"
    label = "ASTA"
    summary = "adaptive-gain super-twisting SMC (Shtessel, Taleb & Plestan, Automatica 2012)"
    schema = GainSchema((
        Gain("k1", "starting (and smallest) twisting gain [N·m/(rad/s)^½]", positive=True),
        Gain("k2", "starting (and smallest) integral gain [N·m/s]"),
        Gain("c", "sliding-surface slope [1/s]"),
        Gain("gamma", "adaptation rate of k1 [N·m/(rad/s)^½ per s]"),
        Gain("mu", "band of |s| inside which the gains shrink [rad/s]")))
    #: certified with the twisting pair it adapts (:meth:`theory_gains`: their range)
    theory = Theory(surface="c", twisting=("k1", "k2"), adaptive=True)
    options = frozenset({"law", "switching", "eps", "torque_limit", "anti_windup"})
    default_eps = STSMC.default_eps
    cost_weight = STSMC.cost_weight
    iterations = STSMC.iterations
    color = "#d62728"  # red

    @classmethod
    def default_gains(cls, design: Design) -> dict[str, np.ndarray]:
        base = STSMC.default_gains(design)
        return {**base, "gamma": np.asarray(base["k1"], dtype=float).copy(),
                "mu": cls.STEADY_ERROR * np.asarray(base["c"], dtype=float)}

    state_names = ("w", "prev", "k1")

    def initial_state(self) -> dict[str, np.ndarray]:
        """``w`` and the previous integrand zero; the adapted gain ``k1`` at its floor."""
        return {**super().initial_state(), "k1": self.gains["k1"].copy()}

    @property
    def k1(self) -> np.ndarray:
        """The adapted twisting gain [N·m/(rad/s)^½], (B, n)."""
        return self.state["k1"]

    @property
    def k2(self) -> np.ndarray:
        """The adapted integral gain ``k2 k1(t) / k1`` [N·m/s], (B, n)."""
        return self.gains["k2"] * (self.k1 / self.gains["k1"])

    def theory_gains(self) -> dict[str, np.ndarray]:
        """The adapted pair ``k1(t)``, ``k2(t)`` (B, n) that certify checks."""
        return {"k1": self.k1, "k2": self.k2}

    def control(self, ops, g, state, q, v, q_ref, v_ref, a_ref):  # type: ignore[override]
        h, k1 = self.h, state["k1"]
        s = g["c"] * self.error(q, q_ref, ops) + (v - v_ref)
        sw = switch(s, self.switching, self.eps, ops)
        term = -(g["k2"] * (k1 / g["k1"])) * sw
        dw = 0.5 * h * (term + state["prev"])
        w = state["w"] + dw
        u = self.feedforward(ops, g, q, v, v_ref, a_ref)
        u = u - k1 * ops.sqrt(ops.abs(s)) * sw + w
        grow = ops.where(ops.abs(s) > g["mu"], h, -h) * g["gamma"]
        wind = self.winding_up(u, dw, ops)
        if wind is not None:  # anti-windup: undo this step's integration
            undo = ops.where(wind, dw, 0.0)
            w, u = w - undo, u - undo
            saturated = ops.abs(u) > ops.const(self.torque_limit)  # a larger gain would not act
            grow = ops.where(ops.logical_and(saturated, grow > 0), 0.0, grow)
        k1 = ops.maximum(g["k1"], k1 + grow)  # used from the next sample on
        return self.saturate(u, ops), s, {"w": w, "prev": term, "k1": k1}
