"""Bounded work (issue 21): Levant's differentiator is bounded as a product (control
periods × observer steps × runs) before anything runs, the refusal says the estimate; and
a simulation's memory per recorded value is what docs/reliability.md says ("Bounded work")."""

from __future__ import annotations

import gc
import tracemalloc

import numpy as np
import pytest

from arm3dof import Dynamics, get_controller, load_gains, load_robot, load_scenario, simulate
from arm3dof.exceptions import ConfigError
from arm3dof.scenarios import scenario_from_dict
from arm3dof.simulate.sensor import MAX_OBSERVER_STEPS, Sensor

ARM = load_robot("arm3dof")
DYN = Dynamics(ARM)
STEP = load_scenario("step")


def _controller(name: str, batch: int):
    gains = {k: np.tile(np.asarray(v, dtype=float), (batch, 1))
             for k, v in load_gains("thesis", name).items()}
    return get_controller(name)(DYN, gains)


# -- Levant's differentiator ----------------------------------------------------------------
@pytest.mark.parametrize(("steps", "substeps", "batch"), [
    (1_000_000, 1000, 1),   # within the period bound, about 3 hours of observer steps
    (100_000, 201, 1),      # just over
    (10_000, 100, 21),      # each factor small, the product over
])
def test_the_observer_work_is_bounded_as_a_product(steps, substeps, batch):
    sen = Sensor(velocity="levant", substeps=substeps)
    assert steps * substeps * batch > MAX_OBSERVER_STEPS
    with pytest.raises(ConfigError, match=r"observer steps, about [0-9.e+]+ min; at most "
                                          r"2e\+07") as info:
        sen.check_work(steps, batch)
    assert f"{steps} control periods × {substeps} observer steps" in str(info.value)


def test_work_within_the_bound_or_without_levant_passes():
    Sensor(velocity="levant", substeps=1000).check_work(MAX_OBSERVER_STEPS // 1000)
    Sensor(velocity="difference", substeps=1000).check_work(10_000_000, 1000)
    Sensor(resolution=1e-3).check_work(10_000_000, 1000)


def test_a_scenario_with_too_much_observer_work_is_refused_when_read():
    data = {"initial": {"q": [0.0, 0.0, 0.0]},
            "reference": {"kind": "step", "target": [0.1, 0.1, 0.1]},
            "duration": 10_000.0, "h": 0.01,
            "sensor": {"velocity": "levant", "substeps": 1000}}
    with pytest.raises(ConfigError, match="Levant's differentiator: 1000000 control periods"):
        scenario_from_dict(data, "slow")
    data["sensor"]["substeps"] = 10  # 1e7 observer steps: allowed
    scenario_from_dict(data, "fine")


def test_simulate_refuses_a_batch_before_it_runs(monkeypatch):
    """The API checks the product with the batch: nothing is stepped."""
    from arm3dof.simulate.sensor import SensorState

    calls = []
    monkeypatch.setattr(SensorState, "measure",
                        lambda self, q, v: calls.append(1) or (q, v))
    ctrl = _controller("smc", 30)
    with pytest.raises(ConfigError, match="× 30 run"):
        simulate(DYN, ctrl, STEP.reference, np.array(STEP.q0), duration=100.0,
                 sensor=Sensor(velocity="levant", substeps=100), backend="numpy")
    assert calls == []


# -- memory per recorded value --------------------------------------------------------------
def _peak_per_value(backend: str, name: str, batch: int, duration: float) -> tuple[float, str]:
    ctrl = _controller(name, batch)
    simulate(DYN, ctrl, STEP.reference, np.array(STEP.q0), duration=0.1, backend=backend)
    gc.collect()
    tracemalloc.start()
    try:
        res = simulate(DYN, ctrl, STEP.reference, np.array(STEP.q0), duration=duration,
                       friction=STEP.friction, backend=backend)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    return peak / res.q.size, res.backend


@pytest.mark.parametrize("backend", ["numpy", "native"])
@pytest.mark.parametrize(("name", "batch", "bound"), [
    ("pid", 1, 70), ("stsmc", 1, 78),      # one run: the reference's (T, n) arrays add 24 B
    ("pid", 20, 38), ("stsmc", 20, 46),    # a batch: q, v, u, e (and s) alone, 8 B each
])
def test_memory_per_recorded_value_is_the_documented_figure(backend, name, batch, bound):
    """The peak traced memory of one ``simulate`` per value (runs × samples × joints): the
    result's arrays (8 bytes each of q, v, u, e and s) and the reference; the NumPy backend
    no longer holds a time-major copy of the state (before: 83–91 B for one run, 58–74 B
    for a batch)."""
    per_value, ran = _peak_per_value(backend, name, batch, 20.0 if batch == 1 else 5.0)
    if backend == "native" and ran != "native":
        pytest.skip("the native loop cannot run here (no compiler)")
    kept = 8 * (4 + (name != "pid"))
    assert kept <= per_value <= bound, per_value
