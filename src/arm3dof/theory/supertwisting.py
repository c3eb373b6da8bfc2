"""Stability conditions of the super-twisting algorithm, from the literature, in one place.

The algorithm with a perturbation whose derivative is bounded by ``L``:

    ṡ = −κ1 |s|^½ sgn(s) + z,    ż = −κ2 sgn(s) + ρ̇,    |ρ̇| <= L.

Everything here is homogeneous: with ``α = κ1/√L`` and ``β = κ2/L`` each condition is a
region of the (α, β) plane, and each function also gives ``L_max``, the largest bound the
gains ``(κ1, κ2)`` tolerate under it (the certificate's margin is ``L_max/L − 1``). The
functions compute it in units where ``κ2 = 1`` (``L_max(κ1, κ2) = κ2 L_max(κ1/√κ2, 1)``), so
gains of any size (1e-300 or 1e300) give a number, never an overflow.

* **Levant's setting** (Levant, *Automatica* 34(3), 1998; *IJC* 76(9/10), 2003):
  ``κ1 = 1.5 √L, κ2 = 1.1 L`` — a recommended choice, not a region; gains *at or above* it
  in both entries are reported as meeting it (``α >= 1.5, β >= 1.1``, equality included:
  the setting itself is in). Seeber & Horn proved it stable ("Stability proof for a
  well-established super-twisting parameter setting", *Automatica* 84, 2017).
* **Levant's sufficient condition** (Levant, *IJC* 58(6), 1993):
  ``κ2 > L`` and ``κ1² >= 4 L (κ2 + L) / (κ2 − L)``.
* **Moreno & Osorio's quadratic Lyapunov function** (*IEEE TAC* 57(4), 2012), as the
  best bound any quadratic function gives (the LMI below, feasible for *some* ``P``), not
  the formula of the paper's fixed ``P``, which certifies less: with
  ``ζ = (|s|^½ sgn s, z)`` the system is ``ζ̇ = (A ζ + B ρ̃)/|ζ1|``, ``A = [[−κ1/2, ½],
  [−κ2, 0]]``, ``B = (0, 1)ᵀ``, ``ρ̃ = |ζ1| ρ̇``, ``|ρ̃| <= L |ζ1|``. A strict Lyapunov
  function ``V = ζᵀPζ`` proving finite-time stability exists iff the S-procedure LMI
  ``[[AᵀP + PA + ε L² CᵀC, PB], [BᵀP, −ε]] < 0`` (``C = (1, 0)``) is feasible, which by the
  bounded-real lemma is ``‖L C (sI − A)⁻¹ B‖∞ < 1`` with ``C (sI − A)⁻¹ B = 1/(2s² + κ1 s +
  κ2)``. Minimising ``|κ2 − 2ω² + jκ1ω|`` over ω gives the closed form (derived here):
  ``L < κ2`` if ``κ1² >= 4κ2``, else ``L² < κ1² (8κ2 − κ1²)/16``.
* **The necessary and sufficient boundary** of Seeber & Horn ("Necessary and sufficient
  stability criterion for the super-twisting algorithm", 15th International Workshop on
  Variable Structure Systems, VSS 2018, Graz): by homogeneity
  one half-turn of the worst-case trajectory from ``(0, z0)`` returns to ``(0, −r z0)``
  with a ratio ``r(α, β)`` that does not depend on ``z0``, and the algorithm is stable for
  every admissible perturbation iff ``r < 1``. :func:`half_turn_ratio` computes ``r``
  exactly, the worst perturbation chosen pointwise in the phase angle (derived there).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

__all__ = [
    "CONDITIONS",
    "Condition",
    "half_turn_ratio",
    "levant_setting",
    "levant_sufficient",
    "moreno_osorio",
    "seeber_horn",
    "worst_perturbation",
]


#: The phase angles of the half-turn, for the trapezoid rule of :func:`half_turn_ratio`.
_ANGLES = np.linspace(-math.pi / 2, math.pi / 2, 40_001)


def _rates(theta: float, alpha: float, beta: float, u: float) -> tuple[float, float]:
    """``(d ln ρ/dτ, dθ/dτ)`` of the worst-case system at angle ``theta`` under ``ρ̇ = u L``."""
    c, s = math.cos(theta), math.sin(theta)
    return (c * (s - alpha * c) / 2 + s * c * (u - beta),
            c * c * (u - beta) + (alpha * s * c - s * s) / 2)


def worst_perturbation(theta: float, alpha: float, beta: float) -> float | None:
    """The perturbation ``u = ρ̇/L`` in {−1, +1} that grows ``ρ`` most per turned angle at
    ``theta`` (None: no perturbation turns the trajectory further there)."""
    best, pick = -math.inf, None
    for u in (-1.0, 1.0):
        growth, turn = _rates(theta, alpha, beta, u)
        if turn < 0 and -growth / turn > best:
            best, pick = -growth / turn, u
    return pick


def half_turn_ratio(alpha: float, beta: float) -> float:
    """The worst-case ratio ``r``: ``|z|`` after one half-turn of the trajectory started at
    ``(s, z) = (0, 1)``, maximised over all perturbations ``|ρ̇| <= L``, for ``L = 1``,
    ``κ1 = α``, ``κ2 = β``; the algorithm is stable iff ``r < 1``.

    With ``ζ = (|s|^½ sgn s, z) = ρ (cos θ, sin θ)`` and the time ``dτ = dt/|ζ1|`` the
    system is linear for a fixed ``u = ρ̇/L`` (``ζ' = [[−α/2, ½], [−β + u, 0]] ζ`` for
    ``s > 0``), so ``d ln ρ / dθ`` depends on ``θ`` and ``u`` only: the half-turn from
    ``θ = π/2`` to ``−π/2`` gives ``ln r = ∫ (d ln ρ/dθ) dθ``, and the worst perturbation
    picks, at each angle independently, the ``u = ±1`` that maximises the integrand while
    the trajectory still turns (:func:`worst_perturbation`). ``r = 0`` when at some angle no
    perturbation can turn it further (it then reaches the origin without a twist);
    ``r = inf`` when ``β <= 1``. (``ρ̇ = L sgn(z)`` is the worst case in part of the
    plane only; this pointwise maximum is the exact one.)
    """
    if beta <= 1.0 or alpha <= 0.0:
        return math.inf
    c, s = np.cos(_ANGLES), np.sin(_ANGLES)
    best = np.full(_ANGLES.size, -np.inf)
    for u in (-1.0, 1.0):
        growth = c * (s - alpha * c) / 2 + s * c * (u - beta)
        turn = c * c * (u - beta) + (alpha * s * c - s * s) / 2
        with np.errstate(divide="ignore", invalid="ignore"):
            best = np.maximum(best, np.where(turn < 0, -growth / turn, -np.inf))
    if not np.all(np.isfinite(best)):
        return 0.0  # somewhere no perturbation turns it further: no twist
    return float(np.exp(np.sum(0.5 * (best[1:] + best[:-1]) * np.diff(_ANGLES))))


def _bisect(ok: Callable[[float], bool], hi: float) -> float:
    """The largest ``L`` in (0, hi) with ``ok(L)`` (``ok`` monotone: true below, false above),
    to 1e-6 relative (bisection in log L below ``hi``)."""
    if ok(hi):
        return hi
    lo, top = hi * 1e-9, hi
    if not ok(lo):
        return 0.0
    while top / lo > 1 + 1e-6:
        mid = math.sqrt(lo * top)
        lo, top = (mid, top) if ok(mid) else (lo, mid)
    return lo


#: the largest ``κ1/√κ2`` the conditions are evaluated at: beyond it every ``L_max`` is at
#: its limit ``κ2`` to far better than the bisection's 1e-6
_RATIO_MAX = 1e100


def _homogeneous(unit: Callable[[float], float]) -> Callable[[float, float], float]:
    """``L_max(κ1, κ2) = κ2 · unit(κ1/√κ2)`` (module docstring), 0 for gains that are not
    both > 0 and inf for infinite ones."""
    def l_max(k1: float, k2: float) -> float:
        k1, k2 = float(k1), float(k2)
        if not (k1 > 0 and k2 > 0):
            return 0.0
        if math.isinf(k1) and math.isinf(k2):
            return math.inf
        a = min(k1 / math.sqrt(k2), _RATIO_MAX)
        return k2 * unit(a)

    l_max.__doc__ = unit.__doc__
    return l_max


@_homogeneous
def levant_setting(a: float) -> float:
    """``L_max`` for Levant's setting: the largest L with ``k1 >= 1.5√L`` and ``k2 >= 1.1 L``."""
    return min((a / 1.5) ** 2, 1 / 1.1)


@_homogeneous
def levant_sufficient(a: float) -> float:
    """``L_max`` of Levant's 1993 sufficient condition (``k2 > L``, ``k1² >= 4L(k2+L)/(k2−L)``)."""
    return _bisect(lambda el: el < 1.0 and a * a * (1.0 - el) >= 4 * el * (1.0 + el), 1.0)


@_homogeneous
def moreno_osorio(a: float) -> float:
    """``L_max`` of the best quadratic Lyapunov function of Moreno & Osorio's form (the LMI's
    bound, module docstring)."""
    if a * a >= 4.0:
        return 1.0
    return a * math.sqrt(8.0 - a * a) / 4


@_homogeneous
def seeber_horn(a: float) -> float:
    """``L_max`` of Seeber & Horn's necessary and sufficient condition (``r < 1``)."""
    return _bisect(lambda el: half_turn_ratio(a / math.sqrt(el), 1.0 / el) < 1.0, 1 - 1e-9)


@dataclass(frozen=True)
class Condition:
    """A named stability condition: ``l_max(κ1, κ2)`` and how to cite it."""

    key: str
    name: str
    source: str
    l_max: Callable[[float, float], float]
    exact: bool  # necessary and sufficient (True) or sufficient/recommended (False)
    short: str = ""  # a table heading
    #: whether ``L = L_max`` itself meets it (a setting: ``k2 = 1.1 L`` is in), else strict
    inclusive: bool = False

    def holds(self, bound: float, l_max: float) -> bool:
        """Whether a bound ``L`` [same units] is inside: ``L < L_max`` (``<=`` when
        :attr:`inclusive`, to a relative 1e-12 for the rounding of ``1.1 L``)."""
        if self.inclusive:
            return bool(bound <= l_max * (1 + 1e-12))
        return bool(bound < l_max)


#: The conditions the certificate checks, the decisive (necessary and sufficient) one first.
CONDITIONS: tuple[Condition, ...] = (
    Condition("seeber_horn", "necessary and sufficient (Seeber & Horn)",
              "R. Seeber, M. Horn, 15th Int. Workshop on Variable Structure Systems "
              "(VSS 2018)", seeber_horn, True, "N&S (Seeber-Horn)"),
    Condition("moreno_osorio", "Moreno & Osorio (best quadratic Lyapunov function, LMI)",
              "J. A. Moreno, M. Osorio, IEEE TAC 57(4) (2012)", moreno_osorio, False,
              "Moreno-Osorio"),
    Condition("levant_1993", "Levant's sufficient condition",
              "A. Levant, Int. J. Control 58(6) (1993)", levant_sufficient, False,
              "Levant 1993"),
    Condition("levant_setting", "Levant's setting k1 = 1.5√L, k2 = 1.1L",
              "A. Levant, Automatica 34(3) (1998); proved stable by R. Seeber, M. Horn, "
              "Automatica 84 (2017)", levant_setting, False, "Levant setting",
              inclusive=True),
)
