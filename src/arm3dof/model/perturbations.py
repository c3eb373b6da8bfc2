"""What acts on the plant but not on the controller's model: friction and disturbances.

Friction (3.58) is ``F(θ̇) = Fv θ̇ + Fs sgn(θ̇)`` per joint, evaluated inside every RK4 stage.
``law="smooth"`` replaces ``sgn(θ̇)`` by ``tanh(θ̇/ε)``, which keeps RK4 smooth near rest.

Disturbances ``τd(t)`` are sampled on the control grid and held over each control period
(like the torque): a rectangular or half-sine pulse (the payload) plus seeded white noise.
Defaults (docs/model.md; the thesis does not give the pulse per joint or the noise law): a
10 N·m rectangular pulse on every joint from 2.0 s to 2.5 s, and noise drawn uniformly from
[−0.1, 0.1] N·m, independently per joint and per control period, from ``numpy``'s PCG64
generator with the given seed.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Literal

import numpy as np

from ..exceptions import ConfigError

__all__ = [
    "MAX_DISTURBANCE",
    "MAX_FRICTION",
    "BatchDisturbance",
    "Disturbance",
    "Friction",
    "Noise",
    "Pulse",
    "subtract_friction",
]


def subtract_friction(u: np.ndarray, v: np.ndarray, fv: np.ndarray, fs: np.ndarray,
                      smooth: bool, eps: float, out: np.ndarray,
                      buf: np.ndarray) -> np.ndarray:
    """The friction kernel: ``out = (u − fs∘sgn(v)) − fv∘v`` [N·m], in place.

    ``sgn`` is ``sign`` or, when ``smooth``, ``tanh(v/eps)``. Every friction evaluation of
    arm3dof (the simulator's RK4 stages, the stacked plants of a sweep, :meth:`Friction.torque`)
    goes through here, in this order of operations, which the generated native step repeats
    (it is compiled without floating-point contraction), so the paths agree to the bit.

    Args:
        u: applied torque [N·m], (B, n). v: joint speeds [rad/s], (B, n).
        fv, fs: viscous [N·m·s/rad] and Coulomb [N·m] coefficients, broadcastable to v.
        out, buf: (B, n) arrays written (``out`` may be ``u``).
    """
    if smooth:
        np.divide(v, eps, out=buf)
        np.tanh(buf, out=buf)
    else:
        np.sign(v, out=buf)
    np.multiply(buf, fs, out=buf)
    np.subtract(u, buf, out=out)
    np.multiply(v, fv, out=buf)
    np.subtract(out, buf, out=out)
    return out


#: The largest friction coefficient [N·m·s/rad or N·m] and disturbance amplitude [N·m]:
#: far above any arm's (the thesis: 0.003 and 0.04), far below where ``Fv θ̇`` or ``u − τd``
#: could leave float64's range at the divergence speed.
MAX_FRICTION = 1e9
MAX_DISTURBANCE = 1e9


def _real(x: object) -> bool:
    """A finite int or float (not a bool)."""
    return (not isinstance(x, bool) and isinstance(x, int | float | np.floating | np.integer)
            and bool(np.isfinite(float(x))))  # type: ignore[arg-type]


def _check_amplitude(what: str, amplitude: object) -> None:
    if not (_real(amplitude) and abs(float(amplitude)) <= MAX_DISTURBANCE):  # type: ignore[arg-type]
        raise ConfigError(f"{what} amplitude must be a finite number in [-{MAX_DISTURBANCE:g}, "
                          f"{MAX_DISTURBANCE:g}] N·m, got {amplitude!r}")


@dataclass(frozen=True)
class Friction:
    """Coulomb + viscous joint friction, on the plant only.

    Attributes:
        viscous: ``Fv`` [N·m·s/rad], scalar or per joint.
        coulomb: ``Fs`` [N·m], scalar or per joint.
        law: ``"sign"`` (the thesis) or ``"smooth"`` (``tanh(θ̇/eps)``).
        eps: velocity scale of the smooth law [rad/s].
    """

    viscous: float | tuple[float, ...] = 0.003
    coulomb: float | tuple[float, ...] = 0.04
    law: Literal["sign", "smooth"] = "sign"
    eps: float = 1e-3

    def __post_init__(self) -> None:
        if self.law not in ("sign", "smooth"):
            raise ConfigError(f"friction law must be 'sign' or 'smooth', got {self.law!r}")
        if not (_real(self.eps) and self.eps > 0):  # NaN passed ``eps <= 0``: tanh(v/nan)
            raise ConfigError(f"friction eps must be a finite number > 0 rad/s, got "
                              f"{self.eps!r}")
        for what, value in (("viscous", self.viscous), ("coulomb", self.coulomb)):
            try:
                arr = np.asarray(value, dtype=float)
            except (TypeError, ValueError):
                raise ConfigError(f"friction {what} must be numbers, got {value!r}") from None
            # NaN passed ``< 0`` and made every run diverge; inf · 0 is NaN at rest
            if arr.ndim > 1 or not np.all((arr >= 0) & (arr <= MAX_FRICTION)):
                raise ConfigError(f"friction {what} coefficients must be finite numbers in "
                                  f"[0, {MAX_FRICTION:g}], got {value!r}")

    @property
    def active(self) -> bool:
        return bool(np.any(np.asarray(self.viscous) != 0) or np.any(np.asarray(self.coulomb) != 0))

    def torque(self, v: np.ndarray) -> np.ndarray:
        """Friction torque ``Fv θ̇ + Fs sgn(θ̇)`` [N·m] at joint speeds ``v`` [rad/s], same
        shape as ``v`` (through :func:`subtract_friction`)."""
        v = np.asarray(v, dtype=float)
        out = np.zeros(np.broadcast_shapes(v.shape, np.shape(self.viscous),
                                           np.shape(self.coulomb)))
        subtract_friction(out, v, np.asarray(self.viscous, dtype=float),
                          np.asarray(self.coulomb, dtype=float), self.law == "smooth",
                          self.eps, out, np.empty_like(out))
        return np.negative(out, out=out) + 0.0

    def scaled(self, factor: float) -> Friction:
        """The same law with both coefficients multiplied by ``factor``."""

        def scale(x: float | tuple[float, ...]) -> float | tuple[float, ...]:
            if isinstance(x, tuple):
                return tuple(float(c) * factor for c in x)
            return float(x) * factor

        return replace(self, viscous=scale(self.viscous), coulomb=scale(self.coulomb))


@dataclass(frozen=True)
class Pulse:
    """A torque pulse [N·m] on ``joints`` (0-based; empty = all) from ``start`` to ``end`` [s]."""

    amplitude: float = 10.0
    start: float = 2.0
    end: float = 2.5
    joints: tuple[int, ...] = ()
    shape: Literal["rect", "half-sine"] = "rect"

    def __post_init__(self) -> None:
        _check_amplitude("pulse", self.amplitude)
        if not (_real(self.start) and _real(self.end)):
            raise ConfigError(f"pulse start and end must be finite numbers [s], got "
                              f"{self.start!r}, {self.end!r}")

    def sample(self, t: np.ndarray, n: int) -> np.ndarray:
        if self.end <= self.start:
            raise ConfigError(f"pulse end ({self.end} s) must be after its start ({self.start} s)")
        if self.shape not in ("rect", "half-sine"):
            raise ConfigError(f"pulse shape must be 'rect' or 'half-sine', got {self.shape!r}")
        inside = (t >= self.start) & (t < self.end)
        if self.shape == "rect":
            level = inside.astype(float)
        else:
            level = np.where(inside, np.sin(np.pi * (t - self.start) / (self.end - self.start)), 0)
        out = np.zeros((t.size, n))
        out[:, _joints(self.joints, n)] = self.amplitude * level[:, None]
        return out


@dataclass(frozen=True)
class Noise:
    """White noise [N·m], uniform in [−amplitude, amplitude] or Gaussian with std = amplitude."""

    amplitude: float = 0.1
    seed: int = 0
    joints: tuple[int, ...] = ()
    kind: Literal["uniform", "gaussian"] = "uniform"

    def __post_init__(self) -> None:
        _check_amplitude("noise", self.amplitude)
        if not float(self.amplitude) >= 0:
            raise ConfigError(f"noise amplitude must be >= 0 N·m, got {self.amplitude!r}")

    def sample(self, t: np.ndarray, n: int) -> np.ndarray:
        rng = np.random.Generator(np.random.PCG64(self.seed))
        if self.kind == "uniform":
            draw = rng.uniform(-self.amplitude, self.amplitude, (t.size, n))
        elif self.kind == "gaussian":
            draw = rng.normal(0.0, self.amplitude, (t.size, n))
        else:
            raise ConfigError(f"noise kind must be 'uniform' or 'gaussian', got {self.kind!r}")
        out = np.zeros((t.size, n))
        cols = _joints(self.joints, n)
        out[:, cols] = draw[:, cols]
        return out


@dataclass(frozen=True)
class Disturbance:
    """The sum of pulses and noise acting on the plant, ``τd`` in (3.60) [N·m]."""

    pulses: tuple[Pulse, ...] = ()
    noise: Noise | None = None

    @property
    def active(self) -> bool:
        return bool(self.pulses) or self.noise is not None

    def sample(self, t: np.ndarray, n: int) -> np.ndarray:
        """``τd`` at the control instants ``t`` [s], shape (T, n), held over each period."""
        t = np.asarray(t, dtype=float)
        out = np.zeros((t.size, n))
        for p in self.pulses:
            out += p.sample(t, n)
        if self.noise is not None:
            out += self.noise.sample(t, n)
        return out


def _joints(joints: tuple[int, ...], n: int) -> list[int]:
    if not joints:
        return list(range(n))
    bad = [j for j in joints if not 0 <= j < n]
    if bad:
        raise ConfigError(f"disturbance joints {bad} out of range: allowed 0..{n - 1}")
    return list(joints)


class BatchDisturbance:
    """Disturbance torques that differ per run of the batch (one :class:`Disturbance` per
    run, e.g. each with its own noise seed): ``sample(t, n)`` has shape (T, B, n), which the
    simulator subtracts from the held torque like a shared (T, n) one."""

    def __init__(self, disturbances: Sequence[Disturbance]) -> None:
        self.disturbances = list(disturbances)
        self.active = True

    def sample(self, t: np.ndarray, n: int) -> np.ndarray:
        return np.ascontiguousarray(np.stack([d.sample(t, n) for d in self.disturbances],
                                             axis=1))

