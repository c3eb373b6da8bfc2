"""Default gains are designed over the configurations the run's reference passes.

A law's defaults cap the velocity gain so that the fastest coupled mode stays stable at the
control period, ``λ_max b h <= 1.5``, with ``λ_max`` taken over the sampled configurations.
Sampling only the default path (0.3 rad from the start) left a step from ``[5, 0.5, 1]`` to
``[6, 2, 3]`` rad on the 3-DOF arm outside the design: ASTA's defaults diverged there at
0.26 s (found by the fuzz test of initial states under another seed).
"""

from __future__ import annotations

import numpy as np
import pytest

from arm3dof.controllers import get_controller
from arm3dof.controllers.gains import default_gains, design_for, design_path
from arm3dof.exceptions import Diverged
from arm3dof.model.dynamics import Dynamics
from arm3dof.robots import load_robot
from arm3dof.scenarios import load_scenario
from arm3dof.scenarios.resolve import resolve_scenario
from arm3dof.simulate import simulate

ARM = load_robot("arm3dof")

STEP_FROM = """
description = "the thesis's step target from another start"
duration = 1.0
h = 0.01
[initial]
q = [5.0, 0.5, 1.0]
[reference]
kind = "step"
target = [6.0, 2.0, 3.0]
[friction]
viscous = 0.003
coulomb = 0.04
"""


def test_the_path_starts_at_q0_and_contains_the_default_path_and_the_passes():
    q0 = np.array([5.0, 0.5, 1.0])
    passes = np.array([[6.0, 2.0, 3.0]] * 4 + [[5.5, 1.0, 2.0]])
    path = design_path(ARM, q0, passes=passes)
    assert np.array_equal(path[0], q0)
    assert np.array_equal(path[:11], design_path(ARM, q0))
    for p in (passes[0], passes[-1], (q0 + passes[0]) / 2):
        assert np.min(np.abs(path - p).max(axis=1)) < 1e-12
    # repeated samples (a step's) add one leg, not one per sample
    assert len(path) == 11 + 2 * 10


def test_a_reference_on_the_default_path_changes_no_default_gain():
    """The any-arm step (start + 0.3 rad on every joint) is the default path itself."""
    robot = load_robot("ur5")
    setup = resolve_scenario(robot, load_scenario("step"))
    for law in ("pid", "smc", "stsmc", "asta"):
        assert (default_gains(law, robot, setup.q0, passes=setup.passes)
                == default_gains(law, robot, setup.q0))


def test_defaults_for_the_run_s_own_path_do_not_diverge(tmp_path):
    (tmp_path / "from.toml").write_text(STEP_FROM)
    setup = resolve_scenario(ARM, load_scenario(tmp_path / "from.toml"))
    sc, dyn = setup.scenario, Dynamics(ARM)
    assert (design_for(ARM, setup.q0, passes=setup.passes).lam_max
            > 2 * design_for(ARM, setup.q0).lam_max)

    def run(passes):
        gains = default_gains("asta", ARM, setup.q0, h=sc.h, passes=passes)
        ctrl = get_controller("asta")(dyn, gains)
        return simulate(dyn, ctrl, sc.reference, setup.q0, setup.v0, duration=sc.duration,
                        h=sc.h, friction=setup.friction, backend="numpy")

    with pytest.raises(Diverged):  # designed on the default path alone: the old answer
        run(None)
    res = run(setup.passes)
    assert np.all(np.isfinite(res.q)) and np.abs(res.v).max() < 100.0


def test_a_periodic_reference_is_not_sampled_on_one_phase():
    """A review: 51 evenly spaced samples of a 0.2 Hz sine over 250 s all fell on one phase,
    so the design saw a reference that never moved (the gains doubled at that duration)."""
    from dataclasses import replace

    robot = load_robot("panda")
    base = resolve_scenario(robot, load_scenario("sine"))
    spread = {}
    for duration in (10.0, 245.0, 250.0):
        setup = replace(base, scenario=replace(base.scenario, duration=duration))
        spread[duration] = np.ptp(setup.passes, axis=0).max()
    assert min(spread.values()) > 0.9 * max(spread.values())
