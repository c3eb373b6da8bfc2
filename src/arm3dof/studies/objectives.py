"""What a tuning run weighs besides J: other objectives archived for a Pareto front, and a
certificate the swarm must satisfy.

:class:`StudyObjective` is the swarm cost of :class:`~arm3dof.studies.pso.Objective` (J of
(4.25)) that also

* records every particle it evaluates with its objectives — ``J``, ``tv`` (the torque's
  total variation per second summed over the joints [N·m/s],
  :func:`arm3dof.analysis.metrics.chattering`)
  and ``peak`` (the largest ``|u|`` [N·m]), each reduced over robust plants like J — in
  :attr:`archive`, from which :mod:`arm3dof.studies.pareto` takes the non-dominated set;
* with ``certified``, keeps the swarm inside the super-twisting law's certified region by a
  penalty: each particle's perturbation bound ``L`` and input gain ``b̲`` are estimated from
  its own runs (:func:`arm3dof.studies.certify.perturbation`), and a particle whose gains are
  outside the necessary-and-sufficient region at any joint costs
  ``J + PENALTY · (1 + v)``, with ``v`` how far outside it is (the worst half-turn ratio
  minus 1, or ``2 − κ2/L`` when ``κ2 <= L``). Every certified particle therefore beats every
  uncertified one, and among uncertified ones the swarm is pulled toward the region. It
  costs one extra pass over the recorded states per iteration.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ..analysis.metrics import chattering, cost_j
from ..exceptions import ConfigError
from ..theory.supertwisting import half_turn_ratio
from .certify import perturbation
from .pso import Objective, SwarmRun

__all__ = ["OBJECTIVES", "PENALTY", "StudyObjective"]

#: The objectives a tuning run can archive, with their units.
OBJECTIVES = {"J": "cost J (4.25)", "tv": "TV(u) [N·m/s]", "peak": "peak |u| [N·m]"}
#: The penalty added to an uncertified particle's J (``tune --certified``).
PENALTY = 1e3


class StudyObjective(Objective):
    """:class:`~arm3dof.studies.pso.Objective` with archived objectives and an optional
    certificate (module docstring).

    Args:
        objectives: names from :data:`OBJECTIVES`, ``"J"`` among them (the swarm minimises
            J; the others are recorded).
        certified: penalise particles outside the certified super-twisting region.
        *args, **kwargs: as for :class:`~arm3dof.studies.pso.Objective`.
    """

    def __init__(self, *args: Any, objectives: tuple[str, ...] = ("J",),
                 certified: bool = False, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        unknown = [o for o in objectives if o not in OBJECTIVES]
        if unknown or "J" not in objectives or len(set(objectives)) != len(objectives):
            raise ConfigError(f"objectives must name J and any of {', '.join(OBJECTIVES)} "
                              f"once each, got {', '.join(objectives) or 'none'}")
        if certified and self.cls.twisting_gains is None:
            raise ConfigError(f"--certified needs a super-twisting law; {self.cls.name} has no "
                              "twisting gains")
        self.objectives = tuple(objectives)
        self.certified = bool(certified)
        self.archive: list[np.ndarray] = []  # rows: gain vector, then the objectives

    def violation(self, run: SwarmRun, particles: int) -> np.ndarray:
        """How far outside the certified region each particle of ``run`` (:meth:`run` of
        ``particles`` gain vectors) is (0: inside), (P,)."""
        sc, res = self.scenario, run.result
        k = max(1, len(self.plants))
        tau_d = (sc.disturbance.sample(res.t, self.n)
                 if sc.disturbance is not None and sc.disturbance.active else None)
        friction = None if self.plants else self.setup.friction
        phi, b = perturbation(res, run.controller, run.plant, friction, tau_d)
        with np.errstate(invalid="ignore"):
            rate = np.abs(np.diff(phi, axis=1)) / sc.h  # (B, T-1, n)
            bound = np.nanmax(rate.reshape(particles, k, -1, self.n), axis=(1, 2))
            b_min = np.nanmin(b.reshape(particles, k, -1, self.n), axis=(1, 2))
        g1, g2 = self.cls.twisting_gains  # type: ignore[misc]
        gains = run.controller.gains
        k1 = gains[g1].reshape(particles, k, self.n)[:, 0]
        k2 = gains[g2].reshape(particles, k, self.n)[:, 0]
        out = np.zeros(particles)
        for i in range(particles):
            worst = 0.0
            for j in range(self.n):
                el, bj = float(bound[i, j]), float(b_min[i, j])
                if not (math.isfinite(el) and math.isfinite(bj)) or el <= 0:
                    worst = max(worst, 0.0 if el == 0 else 1.0)
                    continue
                alpha, beta = bj * k1[i, j] / math.sqrt(el), bj * k2[i, j] / el
                if beta <= 1.0:
                    worst = max(worst, 2.0 - beta)
                else:
                    r = half_turn_ratio(alpha, beta)
                    worst = max(worst, 0.0 if r < 1.0 else r - 1.0)
            out[i] = worst
        return out

    def __call__(self, x: np.ndarray) -> np.ndarray:
        x = np.atleast_2d(np.asarray(x, dtype=float))
        particles = x.shape[0]
        if self.objectives == ("J",) and not self.certified:  # J alone: nothing recorded
            cost = super().__call__(x)
            self.archive.append(np.column_stack([x, cost]))
            return cost
        run = self.run(x)
        res = run.result
        cost = self.reduce(cost_j(res, self.w), particles)
        values = {"J": cost}
        if "tv" in self.objectives:
            tv = np.where(res.diverged, np.inf, chattering(res).sum(axis=1))
            values["tv"] = self.reduce(tv, particles)
        if "peak" in self.objectives:
            with np.errstate(invalid="ignore"):
                peak = np.nanmax(np.abs(res.u), axis=(1, 2))
            values["peak"] = self.reduce(np.where(res.diverged, np.inf, peak), particles)
        self.archive.append(np.column_stack([x, *(values[o] for o in self.objectives)]))
        if not self.certified:
            return cost
        violation = self.violation(run, particles)
        return np.where(violation > 0, cost + PENALTY * (1.0 + violation), cost)
