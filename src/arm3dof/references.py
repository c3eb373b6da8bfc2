"""Reference trajectories ``θr(t), θ̇r(t), θ̈r(t)`` sampled on the control grid.

Every reference is a small frozen dataclass with ``sample(t) -> (q_r, v_r, a_r)``, each of
shape (T, n) for sample times ``t`` of shape (T,). References are shared by all runs of a
batch.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

from .exceptions import ConfigError

__all__ = ["Ramp", "Reference", "Setpoints", "Sine", "Step"]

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
