"""What default gains for an arm are derived from: :class:`Design` (effective inertia,
coupling range, control period, torque limits) and its diagonal PD design, which every
law's :meth:`~arm3dof.controllers.base.Controller.default_gains` starts from
(:mod:`arm3dof.controllers.gains` builds it for a robot; docs/controllers.md)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

__all__ = ["SLOW_RATE", "Design"]

#: The slowest decay rate [1/s] below which diagonal default gains are warned about: a
#: 2 % settling from a step takes about 4 / rate, 8 s at 0.5/s.
SLOW_RATE = 0.5


@dataclass(frozen=True)
class Design:
    """What default gains for an arm are derived from (see :mod:`arm3dof.controllers.gains`).

    The laws' feedback is diagonal (one gain per joint) while the arm is coupled: under a
    torque vector ``diag(d) x`` the joint accelerations are ``M⁻¹ diag(d) x``, whose modes
    respond ``λ`` times as fast as a lone joint of inertia ``d``, with ``λ`` between the
    extreme eigenvalues of ``diag(d)^½ M⁻¹(q) diag(d)^½`` over the configurations the arm
    passes. A diagonal law's slowest mode is then ``λ_min`` times slower than designed and its
    fastest ``λ_max`` times faster; the second must stay stable at the control period ``h``.
    :meth:`pd_rates` turns that into gains.

    Attributes:
        inertia: effective inertia of each joint ``d = 1 / (M⁻¹(q0))_jj`` at the start
            configuration [kg·m² or kg], shape (n,): the inertia a joint feels with the
            others free, the scale of every default gain.
        h: the control period [s].
        torque_limit: the torque limits [N·m], (n,), or None (no cap from them).
        wn: the closed-loop bandwidth the defaults aim at [rad/s].
        zeta: the damping ratio they aim at.
        lam_min, lam_max: the extreme eigenvalues of ``diag(d)^½ M⁻¹(q) diag(d)^½`` over the
            sampled configurations (1 and 1 for one decoupled joint of inertia ``d``).
        locked_max: the largest ``M_jj(q)`` over the sampled configurations [kg·m²], (n,),
            the inertia of joint j with the others locked (None: ``inertia``).
        reach: the position error the torque limits are checked against [rad] (the any-arm
            scenarios' step is 0.3 rad).
        rate_min: the slowest decay rate [1/s] the defaults accept before raising the
            velocity gain (1.5/s: a step settles to 2 % in about 3–3.5 s; at 1/s it took
            5.1 s on SO-100, over the 5 s every listed arm is asked to settle in —
            docs/controllers.md, "Defaults on every listed arm").
    """

    inertia: np.ndarray
    h: float = 0.01
    torque_limit: np.ndarray | None = None
    wn: float = 10.0
    zeta: float = 1.5
    lam_min: float = 1.0
    lam_max: float = 1.0
    locked_max: np.ndarray | None = None
    reach: float = 0.3
    rate_min: float = 1.5

    #: the largest ``λ_max b h`` the defaults allow, ``b`` the velocity gain per unit of
    #: inertia [1/s]: a zero-order-held velocity loop ``v_{k+1} = (1 − λ b h) v_k`` is stable
    #: below 2; 1.5 keeps a margin for the position loop and the model's variation.
    RHO: ClassVar[float] = 1.5

    @property
    def n(self) -> int:
        """Number of joints."""
        return int(np.asarray(self.inertia).size)

    def pd_rates(self) -> tuple[float, float]:
        """The per-unit-inertia gains ``(a [1/s²], b [1/s])`` of a diagonal PD law
        ``τ = −d (a e + b ė)`` (Kp = a d, Kd = b d) for this arm.

        A mode ``λ`` has the characteristic polynomial ``p² + λ b p + λ a``; its decay rate
        is at most ``λ b / 2``, and for ``λ → ∞`` it tends to ``a / b``. The velocity gain is
        the textbook ``b = 2 ζ ωn`` (for one decoupled joint, ``λ = 1``: ``Kp = d ωn²``,
        ``Kd = 2 ζ d ωn``), raised to ``2 rate_min / λ_min`` where that is too slow for the
        slowest mode, and capped at ``RHO / (λ_max h)`` so the fastest stays stable at the
        control period. Then ``a = min(ωn² / λ_min, b² λ_min / 2)``: the second puts the
        slowest mode at damping 1/√2, which maximises the slowest decay rate of all modes
        given ``b`` (``b λ_min / 2`` [1/s], at the cap about ``RHO / (2 h κ)`` with
        ``κ = λ_max / λ_min``).
        """
        lam_min, lam_max = float(self.lam_min), float(self.lam_max)
        b = max(2.0 * self.zeta * self.wn, 2.0 * self.rate_min / lam_min)
        b = min(b, self.RHO / (lam_max * self.h))
        a = min(self.wn**2 / lam_min, 0.5 * b * b * lam_min)
        return a, b

    def pd_gains(self) -> tuple[np.ndarray, np.ndarray]:
        """Per-joint ``(Kp [N·m/rad], Kd [N·m·s/rad])`` of :meth:`pd_rates`, with ``Kp`` capped
        so that ``Kp · reach`` stays within the torque limits."""
        d = np.asarray(self.inertia, dtype=float)
        a, b = self.pd_rates()
        kp = a * d
        if self.torque_limit is not None:
            lim = np.broadcast_to(np.asarray(self.torque_limit, dtype=float), d.shape)
            kp = np.where(lim > 0, np.minimum(kp, lim / self.reach), kp)
        return kp, b * d

    def slowest_rate(self) -> float:
        """A lower estimate of the decay rate of the slowest closed-loop mode of
        :meth:`pd_rates` [1/s]: ``min(a / b, b λ_min / 2)``."""
        a, b = self.pd_rates()
        return min(a / b, 0.5 * b * float(self.lam_min))

    def diagonal_caveat(self) -> str | None:
        """Why diagonal default gains may not settle this arm, or None: its slowest mode
        under them (:meth:`slowest_rate`) decays slower than :data:`SLOW_RATE` at the
        control period, as at a configuration where two joint axes line up."""
        rate = self.slowest_rate()
        if rate >= SLOW_RATE:
            return None
        return (f"with diagonal gains this arm's slowest mode decays at about {rate:.2g} 1/s "
                f"at h = {self.h:g} s (its joints are coupled: λ_max/λ_min = "
                f"{self.lam_max / self.lam_min:.0f}), so the default gains may leave "
                "joints unsettled after 10 s (computed torque, ctc, decouples the joints and "
                "does not depend on it)")
