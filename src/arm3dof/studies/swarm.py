"""The particle swarm of gain tuning: global-best PSO with an inertia weight, one iteration
at a time, on a generator the swarm owns.

The update is the canonical global-best (star topology) particle swarm of Kennedy &
Eberhart ("Particle swarm optimization", IEEE ICNN 1995) with the inertia weight of
Shi & Eberhart ("A modified particle swarm optimizer", IEEE ICEC 1998)::

    v ← w·v + c1·r1·(p − x) + c2·r2·(g − x),   x ← clip(x + v, lower, upper)

with ``p`` each particle's best position, ``g`` the swarm's, ``r1, r2`` uniform in [0, 1)
drawn per particle and gain, and positions outside the box moved to its nearest face.

It is written here, not driven through pyswarms, for two reasons. pyswarms 1.3's
velocity operator (``pyswarms.backend.operators.compute_velocity``) draws ``r1, r2`` from
NumPy's *global* RNG, so a reproducible run had to swap the process's RNG state in and out;
and any import of pyswarms (even ``pyswarms.backend.operators``) runs its package
``__init__``, which loads SciPy's spatial module, tqdm and yaml (about 0.3 s, a third of a
tuning command) and reconfigures the root logger. The arithmetic below is that of pyswarms
1.3's ``GlobalBestPSO`` operators (``compute_pbest``, the star topology's
``compute_gbest``, ``compute_velocity``, ``compute_position`` with ``nearest`` boundary
handling), in the same order on the same draws, so a seed gives the gains it gave when
pyswarms ran the swarm, bit for bit (``tests/test_swarm.py`` checks it against pyswarms).

The draws come from a private :class:`numpy.random.RandomState` (MT19937) seeded with the
run's seed: the stream pyswarms drew from, so the numbers stay those of earlier versions,
and its state is what a checkpoint stores. Initial positions are uniform in the box from a
PCG64 :class:`numpy.random.Generator` of the same seed; initial velocities are uniform in
[0, 1) from the MT19937 stream (pyswarms drew them twice when building its optimiser — the
first draw is skipped the same way, for the same numbers).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

__all__ = ["Swarm", "initial_swarm"]


@dataclass
class Swarm:
    """The state of a swarm of ``P`` particles over ``d`` gains.

    Attributes:
        position, velocity: (P, d). pbest_pos: (P, d) each particle's best position;
        pbest_cost: (P,) its cost (inf: none yet). best_pos: (d,) the swarm's best
        position, or (0,) before any finite cost; best_cost: its cost (inf: none yet).
        rng: the generator of ``r1, r2`` (its state is checkpointed).
    """

    position: np.ndarray
    velocity: np.ndarray
    pbest_pos: np.ndarray
    pbest_cost: np.ndarray
    best_pos: np.ndarray
    best_cost: float
    rng: np.random.RandomState

    def step(self, cost: np.ndarray, lower: np.ndarray, upper: np.ndarray,
             options: dict[str, float]) -> None:
        """One iteration, given the cost (P,) of the current positions: update the personal
        and global bests, then move every particle (``options``: ``c1``, ``c2``, ``w``)."""
        better = cost < self.pbest_cost
        self.pbest_pos = np.where(~better[:, np.newaxis], self.pbest_pos, self.position)
        self.pbest_cost = np.where(~better, self.pbest_cost, cost)
        best = int(np.argmin(self.pbest_cost))
        if np.min(self.pbest_cost) < self.best_cost:
            self.best_pos = self.pbest_pos[best]
            self.best_cost = np.min(self.pbest_cost)
        if np.size(self.best_pos) == 0:  # no finite cost yet: follow the first particle
            self.best_pos = self.pbest_pos[best].copy()
        shape = self.position.shape
        cognitive = (options["c1"] * self.rng.uniform(0, 1, shape)
                     * (self.pbest_pos - self.position))
        social = options["c2"] * self.rng.uniform(0, 1, shape) * (self.best_pos - self.position)
        self.velocity = options["w"] * self.velocity + cognitive + social
        moved = self.position + self.velocity
        moved = np.where(moved < lower, lower, moved)
        self.position = np.where(moved > upper, upper, moved)

    def rng_state(self) -> tuple[Any, ...]:
        """The generator's state, ``("MT19937", keys (624,), pos, has_gauss, cached)``."""
        return tuple(self.rng.get_state())


def initial_swarm(seed: int, particles: int, lower: np.ndarray,
                  upper: np.ndarray) -> Swarm:
    """The swarm of ``seed`` before its first iteration (see the module docstring)."""
    lower, upper = np.asarray(lower, dtype=float), np.asarray(upper, dtype=float)
    dims = lower.size
    gen = np.random.Generator(np.random.PCG64(seed))
    position = lower + (upper - lower) * gen.random((particles, dims))
    rng = np.random.RandomState(seed)
    rng.random_sample((particles, dims))  # the velocity pyswarms drew and then redrew
    velocity = rng.random_sample((particles, dims))
    return Swarm(position=position, velocity=velocity, pbest_pos=position,
                 pbest_cost=np.full(particles, np.inf), best_pos=np.array([]),
                 best_cost=np.inf, rng=rng)


def restored_swarm(arrays: dict[str, np.ndarray]) -> Swarm:
    """A swarm from a checkpoint's arrays (:func:`arm3dof.studies.pso.load_checkpoint`)."""
    rng = np.random.RandomState()
    rng.set_state(("MT19937", np.array(arrays["rng_keys"]), int(arrays["rng_pos"]),
                   int(arrays["rng_gauss"]), float(arrays["rng_cached"])))
    return Swarm(position=np.array(arrays["position"]), velocity=np.array(arrays["velocity"]),
                 pbest_pos=np.array(arrays["pbest_pos"]),
                 pbest_cost=np.array(arrays["pbest_cost"]),
                 best_pos=np.array(arrays["best_pos"]), best_cost=float(arrays["best_cost"]),
                 rng=rng)
