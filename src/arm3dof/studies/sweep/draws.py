"""The uncertain plant parameters of a sweep and how sample ``i`` of seed ``s`` draws them
(see :mod:`arm3dof.studies.sweep`): a function of ``(s, i)`` only."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from ...exceptions import ConfigError
from ...model.mismatch import LIMITS, PlantChange

__all__ = ["Distributions", "Sample", "draw_sample", "draw_samples"]


@dataclass(frozen=True)
class Distributions:
    """Where the uncertain plant parameters are drawn from (see the module docstring).

    Attributes:
        payload_max: payload ~ Uniform[0, payload_max] [kg].
        mass_scale: (low, high) of mass_scale ~ Uniform[low, high].
        friction_scale: (low, high) of friction_scale ~ LogUniform[low, high].
    """

    payload_max: float = 2.0
    mass_scale: tuple[float, float] = (0.8, 1.2)
    friction_scale: tuple[float, float] = (0.5, 2.0)

    def __post_init__(self) -> None:
        p = self.payload_max
        if isinstance(p, bool) or not isinstance(p, int | float) or not (
                math.isfinite(p) and p >= 0):
            raise ConfigError(f"payload_max must be a finite number >= 0 kg, got {p!r}")
        if p > LIMITS["payload"][1]:  # every draw must be a plant change that is accepted
            raise ConfigError(f"payload_max must be <= {LIMITS['payload'][1]:g} kg, got {p!r}")
        object.__setattr__(self, "payload_max", float(p))
        for name, low_ok in (("mass_scale", "> 0"), ("friction_scale", "> 0")):
            value = getattr(self, name)
            try:
                lo, hi = (float(x) for x in value)
            except (TypeError, ValueError):
                raise ConfigError(f"{name} range must be (low, high), got {value!r}") from None
            if not (math.isfinite(lo) and math.isfinite(hi) and 0 < lo <= hi):
                raise ConfigError(f"{name} range must have 0 < low <= high ({low_ok}), "
                                  f"got ({lo}, {hi})")
            least, most = LIMITS[name]
            if lo < least or hi > most:
                raise ConfigError(f"{name} range must lie within [{least:g}, {most:g}], "
                                  f"got ({lo:g}, {hi:g})")
            object.__setattr__(self, name, (lo, hi))

    def as_dict(self) -> dict[str, Any]:
        return {"payload": {"law": "uniform", "low": 0.0, "high": self.payload_max,
                            "unit": "kg"},
                "mass_scale": {"law": "uniform", "low": self.mass_scale[0],
                               "high": self.mass_scale[1]},
                "friction_scale": {"law": "log-uniform", "low": self.friction_scale[0],
                                   "high": self.friction_scale[1]},
                "noise_seed": {"law": "uniform integer", "low": 0, "high": 2**32 - 1}}


@dataclass(frozen=True)
class Sample:
    """One draw: the sample's index, its plant and the seed of its disturbance noise."""

    index: int
    change: PlantChange
    noise_seed: int


def draw_sample(seed: int, index: int, dist: Distributions | None = None) -> Sample:
    """Sample ``index`` of the sweep with ``seed``: a function of ``(seed, index)`` only."""
    dist = dist or Distributions()
    rng = np.random.Generator(np.random.PCG64(np.random.SeedSequence(seed,
                                                                     spawn_key=(index,))))
    payload = float(rng.uniform(0.0, dist.payload_max))
    mlo, mhi = dist.mass_scale
    mass = float(rng.uniform(mlo, mhi))
    flo, fhi = dist.friction_scale
    u = float(rng.uniform(math.log(flo), math.log(fhi)))
    friction = flo if flo == fhi else min(max(math.exp(u), flo), fhi)
    noise_seed = int(rng.integers(0, 2**32))
    return Sample(index, PlantChange(payload=payload, mass_scale=mass,
                                     friction_scale=friction), noise_seed)


def draw_samples(seed: int, start: int, stop: int,
                 dist: Distributions | None = None) -> list[Sample]:
    """Samples ``start`` (inclusive) to ``stop`` (exclusive) of the sweep with ``seed``."""
    return [draw_sample(seed, i, dist) for i in range(start, stop)]

