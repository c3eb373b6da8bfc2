"""What the controller measures: encoder quantisation, position noise, and the joint speed
from the true value, a finite difference, or Levant's robust exact differentiator (a
scenario's ``[sensor]`` table; off by default: the controller sees the true state).

At each control instant the position is measured as

    q_m = res · round((q + n) / res)        n ~ N(0, σ²), seeded, independent per joint

(resolution ``res`` [rad], noise ``σ`` [rad]; either may be 0), and the speed as

* ``"true"``: the plant's speed (no velocity sensor error);
* ``"difference"``: ``(q_m[k] − q_m[k−1]) / h``, the backward difference of the measured
  positions (the first sample uses the true speed);
* ``"levant"``: the first-order robust exact differentiator of Levant (Automatica 34(3),
  1998), a super-twisting observer of the measured position,

      ż0 = −λ0 L^½ |z0 − q_m|^½ sgn(z0 − q_m) + z1,    ż1 = −λ1 L sgn(z0 − q_m),

  with λ0 = 1.5, λ1 = 1.1 and ``L`` [rad/s²] a bound on |q̈|; ``z1`` is the speed. It is
  integrated by explicit Euler in ``substeps`` steps per control period, the measurement
  held, and starts at the true state.

The controller computes its error and sliding variable from ``(q_m, v_m)``; the result
records the true state. Quantisation and noise are what make a sliding-mode law chatter
at the sampling rate even without an actuator lag.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np

from ..exceptions import ConfigError

__all__ = [
    "MAX_LIPSCHITZ",
    "MAX_NOISE",
    "MAX_OBSERVER_STEPS",
    "MAX_RESOLUTION",
    "MIN_LIPSCHITZ",
    "MIN_RESOLUTION",
    "VELOCITY_SOURCES",
    "Sensor",
    "SensorState",
]

VELOCITY_SOURCES = ("true", "difference", "levant")
#: The finest encoder resolution [rad] (2π / 2⁴⁰ is 6e-12): below it ``q / res`` leaves
#: float64's range for a subnormal resolution (1e-320 rad gave inf) and says nothing more.
MIN_RESOLUTION = 1e-12
#: The coarsest resolution and the largest noise [rad]: one turn.
MAX_RESOLUTION = MAX_NOISE = 2 * math.pi
#: Levant's ``L`` [rad/s²]: the observer's gains ``1.5 √L`` and ``1.1 L`` stay finite and
#: its increments ``h L`` stay far from overflow.
MIN_LIPSCHITZ, MAX_LIPSCHITZ = 1e-9, 1e12
#: Most Euler steps of the differentiator in one simulation (periods × substeps × runs).
MAX_OBSERVER_STEPS = 20_000_000
#: Measured seconds per observer step (a Python loop of NumPy calls, 3 joints, one core of
#: a loaded machine: 12 µs for one run, 16 µs for a batch of 50): for the refusal's estimate.
OBSERVER_STEP_SECONDS = 1.2e-5


def _real(x: object) -> bool:
    """A finite int or float (not a bool)."""
    return (not isinstance(x, bool) and isinstance(x, int | float)
            and math.isfinite(float(x)))


@dataclass(frozen=True)
class Sensor:
    """Encoder and velocity estimate, the same on every joint.

    Attributes:
        resolution: encoder resolution [rad], >= 0 (0: exact).
        noise: standard deviation of the position noise [rad], >= 0.
        velocity: ``"true"``, ``"difference"`` or ``"levant"``.
        lipschitz: Levant's bound ``L`` on |q̈| [rad/s²], > 0.
        substeps: Euler steps of the differentiator per control period, >= 1.
        seed: seed of the noise.
    """

    resolution: float = 0.0
    noise: float = 0.0
    velocity: Literal["true", "difference", "levant"] = "true"
    lipschitz: float = 100.0
    substeps: int = 10
    seed: int = 0

    def __post_init__(self) -> None:
        for name, top in (("resolution", MAX_RESOLUTION), ("noise", MAX_NOISE)):
            x = getattr(self, name)
            if not (_real(x) and 0 <= x <= top):
                raise ConfigError(f"sensor.{name} must be a number in [0, {top:g}] rad, got "
                                  f"{x!r}")
        if 0 < self.resolution < MIN_RESOLUTION:  # q / res would overflow (1e-320: inf)
            raise ConfigError(f"sensor.resolution must be 0 (exact) or at least "
                              f"{MIN_RESOLUTION:g} rad, got {self.resolution!r}")
        if self.velocity not in VELOCITY_SOURCES:
            raise ConfigError(f"sensor.velocity must be one of {', '.join(VELOCITY_SOURCES)}, "
                              f"got {self.velocity!r}")
        if not (_real(self.lipschitz) and MIN_LIPSCHITZ <= self.lipschitz <= MAX_LIPSCHITZ):
            raise ConfigError(f"sensor.lipschitz must be a number in [{MIN_LIPSCHITZ:g}, "
                              f"{MAX_LIPSCHITZ:g}] rad/s², got {self.lipschitz!r}")
        if isinstance(self.substeps, bool) or not isinstance(self.substeps, int) \
                or not 1 <= self.substeps <= 1000:
            raise ConfigError(f"sensor.substeps must be an integer in [1, 1000], got "
                              f"{self.substeps!r}")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) \
                or not 0 <= self.seed < 2**64:
            raise ConfigError(f"sensor.seed must be an integer in [0, 2**64), got {self.seed!r}")

    def observer_steps(self, steps: int, batch: int = 1) -> int:
        """The differentiator's Euler steps over ``steps`` control periods of ``batch`` runs
        (0 unless ``velocity`` is ``"levant"``): what :func:`check_work` bounds."""
        return int(steps) * self.substeps * int(batch) if self.velocity == "levant" else 0

    def check_work(self, steps: int, batch: int = 1) -> None:
        """Refuse a run whose differentiator would take more than :data:`MAX_OBSERVER_STEPS`
        Euler steps (control periods × ``substeps`` × runs), saying the estimate.

        Raises:
            ConfigError: too many observer steps (the message says how long they would take).
        """
        work = self.observer_steps(steps, batch)
        if work > MAX_OBSERVER_STEPS:
            minutes = steps * self.substeps * OBSERVER_STEP_SECONDS * (1 + 0.007 * batch) / 60
            raise ConfigError(
                f"Levant's differentiator: {steps} control periods × {self.substeps} "
                f"observer steps (sensor.substeps) × {batch} run(s) is {work:.3g} observer "
                f"steps, about {minutes:.3g} min; at most "
                f"{MAX_OBSERVER_STEPS:.0e} are allowed (fewer sensor.substeps, a larger h, a "
                "shorter run or fewer runs)")

    @property
    def active(self) -> bool:
        """Whether the controller sees anything but the true state."""
        return self.resolution > 0 or self.noise > 0 or self.velocity != "true"

    def start(self, q0: np.ndarray, v0: np.ndarray, h: float) -> SensorState:
        """A measurement channel for a run starting at ``q0, v0`` [rad, rad/s], (B, n)."""
        return SensorState(self, np.array(q0, dtype=float), np.array(v0, dtype=float), h)


class SensorState:
    """The sensor's memory over one run (previous measurement, differentiator state)."""

    def __init__(self, sensor: Sensor, q0: np.ndarray, v0: np.ndarray, h: float) -> None:
        self.sensor, self.h = sensor, float(h)
        self.rng = np.random.Generator(np.random.PCG64(sensor.seed))
        self.q_prev: np.ndarray | None = None
        self.z0, self.z1 = q0.copy(), v0.copy()

    def _position(self, q: np.ndarray) -> np.ndarray:
        s = self.sensor
        qm = q + self.rng.normal(0.0, s.noise, q.shape) if s.noise > 0 else q.copy()
        if s.resolution > 0:
            qm = s.resolution * np.round(qm / s.resolution)
        return qm

    def measure(self, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The measured ``(q_m, v_m)`` at this control instant from the true ``q, v``."""
        s = self.sensor
        qm = self._position(q)
        if s.velocity == "true":
            vm = v.copy()
        elif s.velocity == "difference":
            vm = v.copy() if self.q_prev is None else (qm - self.q_prev) / self.h
        else:
            if self.q_prev is not None:  # advance the observer over the last period
                dt = self.h / s.substeps
                l0, l1 = 1.5 * math.sqrt(s.lipschitz), 1.1 * s.lipschitz
                for _ in range(s.substeps):
                    d = self.z0 - self.q_prev
                    z0 = self.z0 + dt * (-l0 * np.sqrt(np.abs(d)) * np.sign(d) + self.z1)
                    self.z1 = self.z1 - dt * l1 * np.sign(d)
                    self.z0 = z0
            vm = self.z1.copy()
        self.q_prev = qm
        return qm, vm
