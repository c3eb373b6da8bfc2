"""What sits between the control law and the joint: an actuator with a first-order lag and
a rate limit (a scenario's ``[actuator]`` table; off by default).

The controller's torque ``u`` [N·m] is held over each control period (zero-order hold);
the actuator's torque ``τ`` follows it as

    τa dτ/dt = u − τ,    |dτ/dt| <= R

(time constant ``τa`` [s], rate limit ``R`` [N·m/s]). With ``u`` constant over a period the
response has a closed form, so the simulator evaluates ``τ`` exactly at every RK4 stage
time; nothing is integrated numerically. While the lag would ask for more than ``R``
the torque ramps at ``R``; from ``|u − τ| = R τa`` on it relaxes exponentially::

    t1 = (|u − τ0| − R τa) / R              (0 if the lag never asks for more than R)
    τ(t) = τ0 + sgn(u − τ0) R t              for t <= t1
    τ(t) = u − sgn(u − τ0) R τa e^{−(t−t1)/τa}   for t > t1

With ``τa = 0`` the actuator is a pure rate limiter, ``τ(t) = τ0 + sgn(u − τ0) min(R t,
|u − τ0|)``. An actuator lag is what turns a sliding-mode law's switching into a limit
cycle of finite frequency (chattering with a cause, see :mod:`arm3dof.theory.describing`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..exceptions import ConfigError

__all__ = ["Actuator"]


@dataclass(frozen=True)
class Actuator:
    """A first-order lag with a rate limit, the same on every joint.

    Attributes:
        tau: time constant ``τa`` [s], >= 0 (0: no lag).
        rate_limit: rate limit ``R`` [N·m/s], > 0 (inf: none).
    """

    tau: float = 0.0
    rate_limit: float = math.inf

    def __post_init__(self) -> None:
        if not (isinstance(self.tau, int | float) and not isinstance(self.tau, bool)
                and math.isfinite(self.tau) and self.tau >= 0):
            raise ConfigError(f"actuator.tau must be a finite number >= 0 s, got {self.tau!r}")
        # any tau >= 0 and rate > 0 keep response() finite (tests/test_blame.py): a
        # subnormal tau or rate overflows t / tau or |d| / R to inf, which exp and min absorb
        if not (isinstance(self.rate_limit, int | float)
                and not isinstance(self.rate_limit, bool) and self.rate_limit > 0):
            raise ConfigError(f"actuator.rate_limit must be > 0 N·m/s, got "
                              f"{self.rate_limit!r}")

    @property
    def active(self) -> bool:
        """Whether the actuator changes anything (a lag or a finite rate limit)."""
        return self.tau > 0 or math.isfinite(self.rate_limit)

    def response(self, tau0: np.ndarray, u: np.ndarray, t: float) -> np.ndarray:
        """The torque ``t`` seconds after it was ``tau0`` under the held command ``u``.

        Args:
            tau0: the actuator's torque at the start [N·m], (B, n).
            u: the held command [N·m], (B, n).
            t: time since the start [s], >= 0.

        Returns:
            ``τ(t)`` [N·m], (B, n).
        """
        d = u - tau0
        if t <= 0:
            return tau0.copy()
        rate = self.rate_limit
        if self.tau == 0:
            if not math.isfinite(rate):
                return u.copy()
            return tau0 + np.sign(d) * np.minimum(rate * t, np.abs(d))
        if not math.isfinite(rate):
            return u - d * math.exp(-t / self.tau)
        with np.errstate(over="ignore"):  # R τa or (t − t1)/τa past float64: inf, absorbed
            t1 = np.maximum((np.abs(d) - rate * self.tau) / rate, 0.0)
            ramp = tau0 + np.sign(d) * rate * np.minimum(t, t1)
            start = np.where(t1 > 0, np.sign(d) * rate * self.tau, d)  # u − τ at t1
            relax = u - start * np.exp(-np.maximum(t - t1, 0.0) / self.tau)
        return np.where(t <= t1, ramp, relax)
