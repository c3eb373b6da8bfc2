"""An excitation trajectory for identification: per joint a finite Fourier series (Swevers,
Ganseman, Tükel, De Schutter & Van Brussel, "Optimal robot excitation and identification",
IEEE Trans. Robotics and Automation 13(5), 1997),

    θ_i(t) = c_i + Σ_{l=1..L} [ a_il sin(2π l f t) + b_il cos(2π l f t) ],

periodic with period 1/f, so the run can be averaged and its end joins its start; the
coefficients satisfy Σ_l l·a_il = 0 and Σ_l l²·b_il = 0, so each joint starts and ends at
rest (θ̇ = θ̈ = 0), as a run on any arm starts. The
coefficients are chosen (seeded) to minimise the condition number of the column-scaled base
regressor (:mod:`.regressor`, friction columns included) sampled over one period, subject
to the joint limits: every candidate is scaled down until it stays inside

* the position range: ``c ± margin·(upper − lower)/2`` with ``c`` the middle of the
  finite limits (the neutral value elsewhere), capped at :data:`MAX_EXCURSION` rad from c;
* the speed limit: ``speed_fraction`` × the URDF's ``velocity`` (``robot.model.velocityLimit``);
* the acceleration bound ``acceleration`` [rad/s²] (URDFs give none; default
  :data:`DEFAULT_ACCELERATION`).

The search: ``starts`` random coefficient sets (``numpy.random.default_rng(seed)``), the
best then refined by ``scipy.optimize.minimize`` (Powell, bounded evaluations). Same seed,
same trajectory.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ..exceptions import ConfigError
from ..robots.robot import Robot
from ..simulate.references import Fourier
from .regressor import base_parameters, stacked_regressor

__all__ = ["DEFAULT_ACCELERATION", "MAX_EXCURSION", "Excitation", "design_excitation",
           "excitation_scenario"]

#: Default bound on the joint accelerations [rad/s²] (the URDF has no acceleration limit).
DEFAULT_ACCELERATION = 8.0
#: Largest excursion from the centre [rad] (arms with very wide or no limits).
MAX_EXCURSION = 1.2
#: Samples per period the condition number is computed on.
SAMPLES = 120


@dataclass(frozen=True)
class Excitation:
    """An optimised excitation: ``reference`` (a :class:`~arm3dof.simulate.references.Fourier`),
    ``condition`` (condition number of the column-scaled base regressor over one period)."""

    reference: Fourier
    condition: float
    duration: float


def _limits(robot: Robot, margin: float, speed_fraction: float
            ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    lo, hi = robot.lower, robot.upper
    ok = np.isfinite(lo) & np.isfinite(hi) & (hi > lo)
    centre = np.where(ok, 0.5 * (np.where(ok, lo, 0) + np.where(ok, hi, 0)), robot.neutral())
    half = np.where(ok, margin * 0.5 * (np.where(ok, hi, 0) - np.where(ok, lo, 0)), np.inf)
    half = np.minimum(half, MAX_EXCURSION)
    vmax = np.asarray(robot.model.velocityLimit, dtype=float)
    vmax = np.where(np.isfinite(vmax) & (vmax > 0), vmax, 3.0) * speed_fraction
    return centre, half, vmax


def design_excitation(robot: Robot, *, harmonics: int = 5, period: float = 10.0,
                      seed: int = 0, acceleration: float = DEFAULT_ACCELERATION,
                      margin: float = 0.8, speed_fraction: float = 0.5, starts: int = 20,
                      evaluations: int = 1500) -> Excitation:
    """Optimise a Fourier excitation for ``robot`` (see the module docstring).

    Args:
        harmonics: L, harmonics per joint (2 to 20); period: 1/f [s]; seed: the search's seed;
        acceleration: bound on |θ̈| [rad/s²]; margin: fraction of the position range;
        speed_fraction: fraction of the URDF's speed limit; starts: random starts;
        evaluations: most objective evaluations of the refinement.

    Raises:
        ConfigError: a parameter out of range.
    """
    for name, val, ok in (("harmonics", harmonics, isinstance(harmonics, int) and
                           2 <= harmonics <= 20),
                          ("period", period, np.isfinite(period) and 0.5 <= period <= 600),
                          ("acceleration", acceleration, np.isfinite(acceleration) and
                           acceleration > 0),
                          ("margin", margin, 0 < margin <= 1),
                          ("speed_fraction", speed_fraction, 0 < speed_fraction <= 1)):
        if not ok:
            raise ConfigError(f"excitation {name} out of range: {val!r}")
    from scipy.optimize import minimize

    n, L = robot.nv, harmonics
    f = 1.0 / period
    centre, half, vmax = _limits(robot, margin, speed_fraction)
    base = base_parameters(robot, seed=seed)
    t = np.arange(SAMPLES) * (period / SAMPLES)
    w = 2 * np.pi * f * np.arange(1, L + 1)
    sn, cs = np.sin(np.outer(t, w)), np.cos(np.outer(t, w))
    data = robot.model.createData()

    def shaped(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        a, b = x[: n * L].reshape(n, L), x[n * L:].reshape(n, L)
        a, b = a / np.arange(1, L + 1), b / np.arange(1, L + 1)  # higher harmonics smaller
        # start (and end) at rest: θ̇(0) = Σ ω_l a_l = 0 and θ̈(0) = −Σ ω_l² b_l = 0
        a = a - np.outer(a @ w, w) / (w @ w)
        b = b - np.outer(b @ w**2, w**2) / (w**2 @ w**2)
        dq = sn @ a.T + cs @ b.T
        v = (cs * w) @ a.T - (sn * w) @ b.T
        acc = -(sn * w**2) @ a.T - (cs * w**2) @ b.T
        scale = np.minimum(
            np.minimum(half / np.maximum(np.abs(dq).max(0), 1e-12),
                       vmax / np.maximum(np.abs(v).max(0), 1e-12)),
            acceleration / np.maximum(np.abs(acc).max(0), 1e-12))
        return a * scale[:, None], b * scale[:, None]

    def cond(x: np.ndarray) -> float:
        a, b = shaped(x)
        q = centre + sn @ a.T + cs @ b.T
        v = (cs * w) @ a.T - (sn * w) @ b.T
        acc = -(sn * w**2) @ a.T - (cs * w**2) @ b.T
        Wb = base.columns(stacked_regressor(robot.model, q, v, acc, data))
        norms = np.linalg.norm(Wb, axis=0)
        if np.any(norms <= 0):
            return 1e12
        sv = np.linalg.svd(Wb / norms, compute_uv=False)
        return float(sv[0] / sv[-1]) if sv[-1] > 0 else 1e12

    def objective(x: np.ndarray) -> float:
        return float(np.log(cond(x)))

    rng = np.random.default_rng(seed)
    candidates = [rng.uniform(-1, 1, 2 * n * L) for _ in range(max(starts, 1))]
    scores = [objective(x) for x in candidates]
    x0 = candidates[int(np.argmin(scores))]
    sol = minimize(objective, x0, method="Powell",
                   options={"maxfev": evaluations, "xtol": 1e-3, "ftol": 1e-4})
    x = sol.x if sol.fun <= min(scores) else x0
    a, b = shaped(x)
    ref = Fourier(tuple(float(c) for c in centre), f,
                  tuple(tuple(float(v) for v in row) for row in a),
                  tuple(tuple(float(v) for v in row) for row in b))
    return Excitation(ref, float(np.exp(objective(x))), period)


def excitation_scenario(robot: Robot, exc: Excitation, *, h: float = 0.01,
                        friction: tuple[float, float] | None = None) -> dict[str, Any]:
    """A scenario table (for ``arm3dof run``) that tracks ``exc`` over one period from its
    start state: ``[initial]`` at the reference's value at t = 0, friction ``(Fv, Fs)``
    (default: the URDF's ``<dynamics>``, else none)."""
    ref = exc.reference
    q0, v0, _ = ref.sample(np.zeros(1))
    table: dict[str, Any] = {
        "description": f"identification excitation for {robot.name}: Fourier series, "
                       f"{len(ref.a[0])} harmonics of {ref.frequency:g} Hz, condition "
                       f"number {exc.condition:.4g}",
        "duration": exc.duration, "h": h,
        "initial": {"q": q0[0].tolist(), "v": v0[0].tolist()},
        "reference": {"kind": "fourier", "frequency": ref.frequency,
                      "centre": list(ref.centre), "a": [list(r) for r in ref.a],
                      "b": [list(r) for r in ref.b]},
        "any_arm": {"start": q0[0].tolist(), "friction": "scenario"},
    }
    if friction is None:
        fv = np.asarray(robot.model.damping, dtype=float)
        fs = np.asarray(robot.model.friction, dtype=float)
        if np.any(fv) or np.any(fs):
            table["friction"] = {"viscous": fv.tolist(), "coulomb": fs.tolist()}
    else:
        table["friction"] = {"viscous": float(friction[0]), "coulomb": float(friction[1])}
    return table
