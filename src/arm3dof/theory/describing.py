"""Describing-function prediction of a sliding-mode loop's limit cycle (chattering with a
cause: the lag between the law and the joint).

Near the sliding surface each joint of a feed-forward-compensated arm behaves like a double
integrator from torque to error, ``ë = b τ`` with ``b = (M⁻¹(q*))_jj`` at the settled pose
``q*``; the surface ``s = c e + ė`` adds a zero at ``−c``; the actuator a lag ``τa``; and
the zero-order hold of the digital controller a delay of about ``h/2``. So the linear part
seen by the law, from its torque to ``s``, is

    W(jω) = b (jω + c) e^{−jωh/2} / ((jω)² (1 + jωτa)).

The law is replaced by its describing function ``N(A, ω)``, the first-harmonic gain from
``s = A sin ωt`` to ``−u`` (a law's :meth:`harmonic_gain`), and a limit cycle of amplitude
``A`` [rad/s of s] and frequency ``ω`` is where the harmonic balance holds:

    1 + N(A, ω) W(jω) = 0

(Gelb & Vander Velde, *Multiple-Input Describing Functions and Nonlinear System Design*,
McGraw-Hill 1968; for sliding-mode chattering, Boiko & Fridman, IEEE TAC 50(9), 2005).
The sampling makes the measured chattering lock to frequencies ``1/(2kh)``; the prediction
is a continuous-time estimate beside it, not a bound.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np


class _Law(Protocol):
    """What :func:`predict` needs of a controller (:class:`~arm3dof.controllers.Controller`)."""

    n: int
    gains: dict[str, np.ndarray]
    model: Any

    def harmonic_gain(self, joint: int, amplitude: float, omega: float) -> complex | None: ...


__all__ = ["LimitCycle", "limit_cycle", "loop", "predict", "static_df"]

_THETA = (np.arange(512) + 0.5) * (math.pi / 512)  # midpoint rule on (0, π)
_SIN = np.sin(_THETA)


def static_df(f: Callable[[np.ndarray], np.ndarray], amplitude: float) -> float:
    """The describing function of an odd static nonlinearity ``f`` at ``amplitude`` ``A``:
    ``N(A) = (2 / (π A)) ∫₀^π f(A sin θ) sin θ dθ``."""
    return float(2.0 / (math.pi * amplitude) * np.mean(f(amplitude * _SIN) * _SIN) * math.pi)


def loop(omega: float, b: float, c: float, tau_a: float, h: float) -> complex:
    """``W(jω)`` of the module docstring (torque -> s) at ``omega`` [rad/s]."""
    jw = 1j * omega
    return complex(b * (jw + c) * np.exp(-jw * h / 2) / (jw**2 * (1 + jw * tau_a)))


@dataclass(frozen=True)
class LimitCycle:
    """A predicted limit cycle: amplitude of ``s`` [rad/s] and frequency [Hz]."""

    amplitude: float
    frequency: float


def limit_cycle(gain: Callable[[float, float], complex], b: float, c: float, tau_a: float,
                h: float) -> LimitCycle | None:
    """Solve the harmonic balance ``1 + N(A, ω) W(jω) = 0`` for ``(A, ω)``.

    Nested one-dimensional roots, so every solution is bracketed: for each ``ω`` the
    amplitude ``A(ω)`` with ``|N(A, ω) W(jω)| = 1`` (searched on ``A`` in [1e-9, 1e3]
    rad/s), then the ``ω`` where ``N(A(ω), ω) W(jω)`` is real and negative, up to the
    Nyquist frequency ``π/h``. The largest-amplitude solution is returned (the stable
    cycle of a relay loop).

    Args:
        gain: the law's describing function ``N(A, ω)``.
        b: the joint's input gain ``(M⁻¹)_jj`` [1/(kg·m²)]; c: the surface slope [1/s];
        tau_a: the actuator lag [s]; h: the control period [s].

    Returns:
        The cycle, or None when the balance has no solution (no limit cycle predicted).
    """
    from scipy.optimize import brentq

    amplitudes = np.geomspace(1e-9, 1e3, 121)

    def amplitude(w: float) -> float | None:
        lw = loop(w, b, c, tau_a, h)
        mag = [abs(gain(float(a), w) * lw) - 1.0 for a in amplitudes]
        for a0, a1, m0, m1 in zip(amplitudes[:-1], amplitudes[1:], mag[:-1], mag[1:],
                                  strict=True):
            if m0 > 0 >= m1:  # |N W| falls through 1 as A grows (N decreasing in A)
                return float(brentq(lambda a: abs(gain(a, w) * lw) - 1.0, a0, a1,
                                    xtol=1e-14, rtol=1e-10))
        return None

    def phase(w: float) -> float:
        a = amplitude(w)
        if a is None:
            return math.nan
        return float(np.angle(-gain(a, w) * loop(w, b, c, tau_a, h)))

    grid = np.geomspace(1e-1, math.pi / h, 240)
    values = [phase(float(w)) for w in grid]
    best: LimitCycle | None = None
    for w0, w1, p0, p1 in zip(grid[:-1], grid[1:], values[:-1], values[1:], strict=True):
        if not (math.isfinite(p0) and math.isfinite(p1)) or abs(p1 - p0) > math.pi / 2:
            continue
        if p0 == 0 or p0 * p1 < 0:
            w = float(w0 if p0 == 0 else brentq(phase, w0, w1, xtol=1e-12, rtol=1e-10))
            a = amplitude(w)
            if a is not None and (best is None or a > best.amplitude):
                best = LimitCycle(amplitude=a, frequency=w / (2 * math.pi))
    return best


def predict(controller: _Law, q_settled: np.ndarray, tau_a: float,
            h: float) -> list[LimitCycle | None] | None:
    """The predicted limit cycle of each joint of ``controller`` (row 0 of its batch) about
    the settled pose ``q_settled`` [rad] with an actuator lag ``tau_a`` [s], or None when
    the law has no describing function (:meth:`Controller.harmonic_gain`) or no sliding
    surface (the gain ``c`` of ``s = c∘e + ė`` its theory declares,
    :class:`~arm3dof.controllers.theory.Theory`)."""
    surface = getattr(getattr(controller, "theory", None), "surface", None)
    if controller.harmonic_gain(0, 1.0, 1.0) is None or surface not in controller.gains:
        return None
    m = controller.model.mass_matrix(np.asarray(q_settled, dtype=float))[0]
    b = np.diag(np.linalg.inv(m))
    out: list[LimitCycle | None] = []
    for j in range(controller.n):
        def gain(a: float, w: float, j: int = j) -> complex:
            return complex(controller.harmonic_gain(j, a, w))  # type: ignore[arg-type]

        out.append(limit_cycle(gain, float(b[j]), float(controller.gains[surface][0, j]),
                               tau_a, h))
    return out
