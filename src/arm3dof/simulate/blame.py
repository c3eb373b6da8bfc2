"""Which input made a run diverge, where that can be told (the NumPy backend asks).

A run that diverges was reported as "try smaller gains" whatever the cause. At the control
instant before the divergence the state was finite, so three causes can be told apart:

* the **sensor** measured a non-finite position or speed from a finite state (an encoder
  resolution or a differentiator setting whose arithmetic overflows);
* the **law** computed a non-finite torque from a finite measurement (gains, or what the
  law computes from them, beyond float64's range);
* the **actuator or sensor** destabilises a loop that is stable without it: a batch of one
  is simulated again up to the divergence without each (the same gains, the same plant); if
  that run stays bounded, the actuator's lag or the sensor's measurement is the cause (a
  lag or a delay that the gains cannot tolerate; describing functions of the lag:
  :mod:`arm3dof.theory.describing`).

Otherwise nothing is blamed (the caller says "try smaller gains, a smaller h or more
substeps"). See docs/reliability.md, "Blame".
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import replace

import numpy as np

from .actuator import Actuator
from .problem import Problem
from .result import SimResult
from .sensor import Sensor

__all__ = ["actuator_words", "divergence_cause", "sensor_words"]


def sensor_words(s: Sensor) -> str:
    """The sensor's settings in words (what a message names)."""
    words = []
    if s.resolution > 0:
        words.append(f"resolution {s.resolution:g} rad")
    if s.noise > 0:
        words.append(f"noise {s.noise:g} rad")
    if s.velocity == "levant":
        words.append(f"Levant's differentiator with L = {s.lipschitz:g} rad/s², "
                     f"{s.substeps} substeps")
    elif s.velocity == "difference":
        words.append("speed by finite difference")
    return ", ".join(words)


def actuator_words(a: Actuator) -> str:
    """The actuator's settings in words."""
    words = []
    if a.tau > 0:
        words.append(f"lag tau = {a.tau:g} s")
    if math.isfinite(a.rate_limit):
        words.append(f"rate limit {a.rate_limit:g} N·m/s")
    return ", ".join(words)


def _finite(*arrays: np.ndarray) -> bool:
    return all(bool(np.all(np.isfinite(a))) for a in arrays)


def _truncated(p: Problem, samples: int, **change: object) -> Problem:
    """``p`` over its first ``samples`` samples, with ``change`` applied, divergences marked."""
    sl = slice(0, samples)
    return replace(p, t=p.t[sl], q_ref=p.q_ref[sl], v_ref=p.v_ref[sl], a_ref=p.a_ref[sl],
                   moving=p.moving[sl], tau_d=None if p.tau_d is None else p.tau_d[sl],
                   mode="mark", **change)  # type: ignore[arg-type]


def divergence_cause(p: Problem, rerun: Callable[[Problem], SimResult], run: int, i: int,
                     qm: np.ndarray, vm: np.ndarray, u: np.ndarray) -> str:
    """What made ``run`` of ``p`` diverge in control period ``i``, or "" (not told apart).

    Args:
        p: the problem. rerun: simulates a problem without blaming (the backend's run).
        run: the diverged run's index. i: the period at whose end it diverged.
        qm, vm: what the law saw at ``t[i]`` [rad], [rad/s], (B, n). u: its torque, (B, n).

    Returns:
        One clause naming the input and what to change (no trailing period).
    """
    if p.sensor is not None and not _finite(qm[run], vm[run]):
        return (f"the sensor's measurement was not finite at a finite state "
                f"({sensor_words(p.sensor)}): the sensor settings, not the gains; change them")
    if _finite(qm[run], vm[run]) and not _finite(u[run]):
        return (f"{p.controller.name or 'the law'} computed a non-finite torque from a finite "
                "measured state: its gains overflow float64 arithmetic; use smaller gains")
    if not p.extras or p.q0.shape[0] != 1:
        return ""
    candidates: list[tuple[str, dict[str, object], str]] = []
    if p.actuator is not None:
        candidates.append((f"the actuator ({actuator_words(p.actuator)})",
                           {"actuator": None}, "a faster actuator (smaller tau, higher rate "
                           "limit) or smaller gains"))
    if p.sensor is not None:
        candidates.append((f"the sensor ({sensor_words(p.sensor)})", {"sensor": None},
                           "a finer or less noisy sensor, another velocity estimate, or "
                           "smaller gains"))
    if len(candidates) == 2:
        candidates.append(("the actuator with the sensor",
                           {"actuator": None, "sensor": None}, "a faster actuator, a better "
                           "sensor, or smaller gains"))
    for what, change, remedy in candidates:
        p.controller.reset(p.h, p.wrap)
        if not bool(rerun(_truncated(p, i + 2, **change)).diverged[0]):
            return (f"{what} destabilises the loop (without it the same gains stay bounded "
                    f"to that time); try {remedy}")
    return ""
