"""Reference trajectories ``θr(t), θ̇r(t), θ̈r(t)`` sampled on the control grid.

Every reference is a small frozen dataclass with ``sample(t) -> (q_r, v_r, a_r)``, each of
shape (T, n) for sample times ``t`` of shape (T,). References are shared by all runs of a
batch.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

from ..exceptions import ConfigError

__all__ = ["Fourier", "Ramp", "Reference", "Setpoints", "Sine", "Step"]

Samples = tuple[np.ndarray, np.ndarray, np.ndarray]


class Reference(Protocol):
    """Anything that samples ``(θr, θ̇r, θ̈r)`` [rad, rad/s, rad/s²] at times ``t`` [s]."""

    def sample(self, t: np.ndarray) -> Samples: ...


def _vec(x: object, what: str) -> np.ndarray:
    arr = np.atleast_1d(np.asarray(x, dtype=float))
    if arr.ndim != 1 or not np.all(np.isfinite(arr)):
        raise ConfigError(f"{what} must be a finite list of numbers, got {x!r}")
    return arr


@dataclass(frozen=True)
class Setpoints:
    """Piecewise-constant targets: ``targets[i]`` [rad] holds from ``times[i]`` [s] on.

    ``times[0]`` must be 0. A single target is the step of the thesis.
    """

    times: tuple[float, ...]
    targets: tuple[tuple[float, ...], ...]

    def __post_init__(self) -> None:
        if not self.times or self.times[0] != 0.0:
            raise ConfigError("setpoint times must start at 0 s")
        if any(b <= a for a, b in zip(self.times, self.times[1:], strict=False)):
            raise ConfigError(f"setpoint times must increase, got {list(self.times)}")
        if len(self.times) != len(self.targets):
            raise ConfigError("give one target per setpoint time")
        if len({len(tg) for tg in self.targets}) != 1:
            raise ConfigError("every setpoint target must have the same number of joints")

    @property
    def n(self) -> int:
        return len(self.targets[0])

    def sample(self, t: np.ndarray) -> Samples:
        t = np.asarray(t, dtype=float)
        idx = np.searchsorted(np.asarray(self.times), t, side="right") - 1
        q = np.asarray(self.targets, dtype=float)[idx]
        return q, np.zeros_like(q), np.zeros_like(q)


def Step(target: object) -> Setpoints:  # noqa: N802 - reads as a constructor
    """A constant target [rad] from t = 0 on (the thesis's step)."""
    return Setpoints((0.0,), (tuple(_vec(target, "step target")),))


@dataclass(frozen=True)
class Ramp:
    """``θr = start + slope · max(t − t0, 0)`` [rad], slope [rad/s]."""

    start: tuple[float, ...]
    slope: tuple[float, ...]
    t0: float = 0.0

    def sample(self, t: np.ndarray) -> Samples:
        t = np.asarray(t, dtype=float)[:, None]
        start, slope = np.asarray(self.start), np.asarray(self.slope)
        tau = np.maximum(t - self.t0, 0.0)
        q = start + slope * tau
        v = np.where(t >= self.t0, slope, 0.0) * np.ones_like(q)
        return q, v, np.zeros_like(q)


@dataclass(frozen=True)
class Sine:
    """``θr = centre + amplitude · sin(2π f t + phase)`` [rad], f [Hz], phase [rad]."""

    centre: tuple[float, ...]
    amplitude: tuple[float, ...]
    frequency: tuple[float, ...]
    phase: tuple[float, ...] = ()

    def sample(self, t: np.ndarray) -> Samples:
        t = np.asarray(t, dtype=float)[:, None]
        c, a = np.asarray(self.centre), np.asarray(self.amplitude)
        w = 2 * np.pi * np.asarray(self.frequency)
        ph = np.asarray(self.phase) if self.phase else np.zeros_like(c)
        arg = w * t + ph
        return c + a * np.sin(arg), a * w * np.cos(arg), -a * w**2 * np.sin(arg)


@dataclass(frozen=True)
class Fourier:
    """A finite Fourier series per joint (the periodic excitation of Swevers, Ganseman,
    Tükel, De Schutter & Van Brussel, IEEE Trans. Robotics and Automation 13(5), 1997):

        θr_i(t) = centre_i + Σ_l [ a_il sin(2π l f t) + b_il cos(2π l f t) ]   [rad]

    with base frequency ``f`` [Hz], harmonics l = 1..L, and ``a``, ``b`` of shape (n, L)
    [rad] (position amplitudes). The period is 1/f.
    """

    centre: tuple[float, ...]
    frequency: float
    a: tuple[tuple[float, ...], ...]
    b: tuple[tuple[float, ...], ...]

    def __post_init__(self) -> None:
        n = len(self.centre)
        try:
            a, b = np.asarray(self.a, dtype=float), np.asarray(self.b, dtype=float)
        except (TypeError, ValueError):
            raise ConfigError(f"fourier a and b must both be {n} rows (one per joint) of "
                              "the same number of harmonic amplitudes [rad]") from None
        if a.ndim != 2 or a.shape != b.shape or a.shape[0] != n or a.shape[1] < 1:
            raise ConfigError(f"fourier a and b must both be {n} rows (one per joint) of the "
                              f"same number >= 1 of harmonics, got shapes {a.shape}, {b.shape}")
        if not (np.all(np.isfinite(a)) and np.all(np.isfinite(b))):
            raise ConfigError("fourier a and b must be finite numbers [rad]")
        if not (np.isfinite(self.frequency) and self.frequency > 0):
            raise ConfigError(f"fourier frequency must be > 0 Hz, got {self.frequency}")

    def sample(self, t: np.ndarray) -> Samples:
        t = np.asarray(t, dtype=float)
        a, b = np.asarray(self.a, dtype=float), np.asarray(self.b, dtype=float)
        w = 2 * np.pi * self.frequency * np.arange(1, a.shape[1] + 1)  # (L,)
        arg = t[:, None] * w  # (T, L)
        sn, cs = np.sin(arg), np.cos(arg)
        q = np.asarray(self.centre) + sn @ a.T + cs @ b.T
        v = (cs * w) @ a.T - (sn * w) @ b.T
        acc = -(sn * w**2) @ a.T - (cs * w**2) @ b.T
        return q, v, acc
