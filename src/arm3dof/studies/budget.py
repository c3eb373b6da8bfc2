"""The work a tuning run may ask for, bounded as a product before it starts.

Each factor of a tuning run passes its own bound (swarm, iterations, robust plants, control
periods), but their product can still be days of computing (1e7 simulations × 1e5
periods). :func:`check_work` bounds the products — simulations, joint-steps, plants and
recorded values per batch, the archive of a Pareto run — and says the estimate when it
refuses.
"""

from __future__ import annotations

from typing import Any

from ..exceptions import ConfigError
from ..model.batch import check_plants
from ..scenarios import ResolvedScenario
from ..simulate import MAX_RECORDED, check_batch, control_steps

__all__ = ["MAX_EVALUATIONS", "MAX_WORK", "WORK_RATE", "check_work"]

#: Most simulations (swarm × iterations × robust samples) one tuning run may ask for.
MAX_EVALUATIONS = 10_000_000
#: Most joint-steps (simulations × control periods × substeps × joints) one tuning run may
#: ask for: about 3 h at :data:`WORK_RATE`, far longer on the NumPy path.
MAX_WORK = 10**11
#: Joint-steps per second of the native loop, measured on 2 busy cores (the thesis arm's
#: ``tune stsmc``: 2,000 runs × 1,000 periods × 3 joints in about 0.5 s; Panda's 7 joints in
#: about 1.5 s); the estimate a refusal quotes.
WORK_RATE = 1e7


def check_work(config: Any, setup: ResolvedScenario, k: int) -> None:
    """Refuse a tuning run (its :class:`~arm3dof.studies.pso.TuneConfig`, on ``setup``, each
    particle on ``k`` robust plants or 0) whose work — simulations, joint-steps, plants per
    batch, recorded values per batch, archived values — passes its bound, before anything
    is drawn or built; the message says the estimate.

    Raises:
        ConfigError: one line with the product, its estimate and the bound.
    """
    sc, n = setup.scenario, setup.robot.nv
    runs = config.swarm * config.iters * max(1, k)
    factors = (f"{config.swarm} particles × {config.iters} iterations"
               + (f" × {k} plants" if k else ""))
    if k:
        check_plants(config.swarm * k, f"a robust swarm of {config.swarm} particles × {k} "
                     "plants (--samples)")
    if runs > MAX_EVALUATIONS:
        raise ConfigError(f"{factors} is {runs:.3g} simulations; at most "
                          f"{MAX_EVALUATIONS:.0e}")
    steps = control_steps(sc.duration, sc.h)
    work = runs * steps * sc.substeps * n
    if work > MAX_WORK:
        hours = work / WORK_RATE / 3600
        raise ConfigError(
            f"{factors} × {steps} control periods × {sc.substeps} substeps × {n} joints is "
            f"{work:.3g} joint-steps, about {_duration(hours)} on the native loop; at most "
            f"{MAX_WORK:.0e} (about {MAX_WORK / WORK_RATE / 3600:.0f} h): fewer particles, "
            "iterations or plants, or a shorter run")
    # one iteration is one batch: its trajectories must fit
    check_batch(config.swarm * max(1, k), steps, n,
                "particles × plants" if k else "particles")
    if len(config.objectives) > 1:  # every evaluated point is archived
        width = len(config.lower) + len(config.objectives)
        archived = config.swarm * config.iters * width
        if archived > MAX_RECORDED:
            raise ConfigError(f"{factors} archives {archived:.3g} values (gains and "
                              f"objectives of every point); at most {MAX_RECORDED:.0e}")


def _duration(hours: float) -> str:
    if hours >= 48:
        return f"{hours / 24:.3g} days"
    return f"{hours:.3g} h" if hours >= 1 else f"{hours * 60:.2g} min"
