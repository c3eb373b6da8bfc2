"""Robust tuning: a particle's cost is the mean (or a quantile) of its J over sampled plants."""

from __future__ import annotations

import numpy as np
import pytest

from arm3dof import load_robot, load_scenario
from arm3dof.analysis.metrics import cost_j
from arm3dof.controllers.gains import tuning_bounds
from arm3dof.model.mismatch import PlantChange, plant_friction, plant_model
from arm3dof.simulate import simulate
from arm3dof.studies.pso import Objective, TuneConfig, tune

ARM = load_robot("arm3dof")
SC = load_scenario("step").with_options(duration=2.0)
PLANTS = [PlantChange(payload=0.0), PlantChange(payload=1.0, mass_scale=1.1),
          PlantChange(payload=0.5, friction_scale=2.0)]
THESIS = np.array([4.2638, 15, 18.7927, 0.10440, 0.1, 0.6321, 5.5, 5.5021, 14.7123])


def alone(x: np.ndarray, change: PlantChange) -> float:
    """J of gain vector x simulated by itself on one changed plant."""
    from arm3dof import Dynamics
    from arm3dof.controllers import STSMC

    ctrl = STSMC(Dynamics(ARM), STSMC.gains_from_vector(x, 3))
    res = simulate(Dynamics(plant_model(ARM, change)), ctrl, SC.reference, np.array(SC.q0),
                   duration=SC.duration, h=SC.h, friction=plant_friction(SC.friction, change),
                   on_divergence="mark", backend="numpy")
    return float(cost_j(res, 0.05)[0])


@pytest.mark.parametrize("statistic", ["mean", 0.5])
def test_cost_is_the_statistic_of_the_per_plant_costs(statistic):
    x = np.stack([THESIS, THESIS * 0.8])
    robust = Objective(ARM, SC, "stsmc", 0.05, backend="numpy", plants=PLANTS,
                       statistic=statistic)(x)
    for i in range(2):
        per = [alone(x[i], c) for c in PLANTS]
        expected = np.mean(per) if statistic == "mean" else np.quantile(per, statistic)
        assert robust[i] == pytest.approx(expected, rel=1e-12)
    nominal = Objective(ARM, SC, "stsmc", 0.05, backend="numpy")(x)
    assert np.all(robust > nominal)  # the payloads make every particle worse


def test_robust_tuning_runs_and_lowers_its_cost():
    lower, upper = tuning_bounds("stsmc", ARM)
    cfg = TuneConfig("stsmc", "step robust", 6, 3, 0, tuple(lower), tuple(upper), 0.05)
    result = tune(Objective(ARM, SC, "stsmc", 0.05, plants=PLANTS[:2]), cfg)
    assert result.history[-1] <= result.history[0]
    assert np.isfinite(result.cost)


def test_bad_statistic_is_refused():
    from arm3dof.exceptions import ConfigError

    with pytest.raises(ConfigError, match="quantile"):
        Objective(ARM, SC, "stsmc", 0.05, plants=PLANTS, statistic=1.5)
