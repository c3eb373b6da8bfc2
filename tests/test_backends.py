"""One problem, two backends: what ran is recorded, why the native loop did not is said.

:func:`arm3dof.simulate.simulate` builds one problem and hands it to the native or the
NumPy backend; the result names the backend and, when the native loop did not take the
problem, why. A law the native loop cannot take is logged once as a warning; a choice
(``backend="numpy"``) or a NumPy-only feature (a sensor) is recorded, not warned. The cost
path checks the problem as :func:`simulate` does. A plant batch's per-run friction is
declared through :class:`~arm3dof.model.plant.RunFriction`.
"""

from __future__ import annotations

import functools
import logging
from typing import Any

import numpy as np
import pytest

from arm3dof import load_robot, load_scenario
from arm3dof.controllers import SMC, get_controller
from arm3dof.controllers.gains import resolve_gains
from arm3dof.exceptions import ConfigError
from arm3dof.model.batch import PlantBatch
from arm3dof.model.dynamics import Dynamics
from arm3dof.model.perturbations import Friction
from arm3dof.model.plant import FrictionRows, RunFriction
from arm3dof.native.build import compiler
from arm3dof.scenarios import resolve_scenario
from arm3dof.simulate import make_problem, native_backend, simulate, simulate_cost
from arm3dof.simulate.sensor import Sensor

DURATION = 0.1


@functools.cache
def _arm() -> tuple[Any, Dynamics, Any]:
    robot = load_robot("arm3dof")
    return robot, Dynamics(robot), resolve_scenario(robot, load_scenario("step"))


def make(law: Any = "smc", batch: int = 1) -> Any:
    r, dyn, rs = _arm()
    cls = get_controller(law) if isinstance(law, str) else law
    gains = resolve_gains(cls, r, rs.q0, None, h=0.01)
    if batch > 1:
        gains = {k: np.tile(np.asarray(v, float), (batch, 1)) for k, v in gains.items()}
    return cls(_arm()[1], gains)


def run(law: Any = "smc", **kw: Any):
    _, dyn, rs = _arm()
    opts: dict[str, Any] = dict(duration=DURATION, friction=rs.friction)
    opts.update(kw)
    return simulate(dyn, make(law), rs.scenario.reference, rs.q0, rs.v0, **opts)


class Branching(SMC):
    """SMC with a Python ``if`` on a value: it does not trace on symbols."""

    name = "branching_backend_test"

    def control(self, ops, g, state, q, v, q_ref, v_ref, a_ref):
        u, s, new = super().control(ops, g, state, q, v, q_ref, v_ref, a_ref)
        if s[0, 0] > 1e9:
            u = u * 0.5
        return u, s, new


def test_numpy_asked_for_is_recorded_not_warned(caplog):
    with caplog.at_level(logging.WARNING):
        res = run(backend="numpy")
    assert res.backend == "numpy" and "'numpy' asked for" in res.backend_note
    assert res.run(0).backend == "numpy"
    assert caplog.records == []


@pytest.mark.skipif(compiler() is None, reason="no C compiler here")
def test_native_is_recorded():
    res = run(backend="auto")
    assert (res.backend, res.backend_note) == ("native", "")
    frame = res.to_frame()
    assert frame.attrs["backend"] == "native"


@pytest.mark.skipif(compiler() is None, reason="no C compiler here")
def test_a_law_that_cannot_run_natively_is_said_once(caplog, monkeypatch):
    monkeypatch.setattr(native_backend, "_said", set())
    with caplog.at_level(logging.WARNING, logger="arm3dof.simulate"):
        first = run(Branching, backend="auto")
        second = run(Branching, backend="auto")
    assert first.backend == second.backend == "numpy"
    assert "does not trace" in first.backend_note
    lines = [r.getMessage() for r in caplog.records]
    assert len(lines) == 1 and Branching.name in lines[0] and "NumPy" in lines[0]
    assert "\n" not in lines[0]
    ref = run(Branching, backend="numpy")
    assert first.q.tobytes() == ref.q.tobytes()


def test_a_sensor_runs_on_numpy_recorded_not_warned(caplog):
    with caplog.at_level(logging.WARNING):
        res = run(sensor=Sensor(resolution=1e-4), backend="auto")
    assert res.backend == "numpy" and "sensor" in res.backend_note
    assert caplog.records == []


def test_the_cost_path_checks_the_problem_as_simulate_does():
    _, dyn, rs = _arm()
    for bad in ({"q0": np.zeros(4)}, {"q0": np.full(3, np.nan)}, {"h": 0.0},
                {"max_speed": -1.0}, {"substeps": 0}):
        kw: dict[str, Any] = {"duration": DURATION, "h": 0.01, "substeps": 1,
                              "max_speed": 1e3}
        q0 = bad.pop("q0", rs.q0)
        kw.update(bad)
        with pytest.raises(ConfigError) as sim:
            simulate(dyn, make(), rs.scenario.reference, q0, **kw)
        with pytest.raises(ConfigError) as cost:
            simulate_cost(dyn, make(), rs.scenario.reference, q0, w=0.05, **kw)
        assert str(sim.value) == str(cost.value)
    # numpy asked for: the caller simulates; nothing is checked twice
    assert simulate_cost(dyn, make(), rs.scenario.reference, rs.q0, w=0.05,
                         backend="numpy") is None


def test_one_problem_for_record_and_cost():
    _, dyn, rs = _arm()
    common = dict(duration=DURATION, h=0.01, substeps=2, friction=rs.friction,
                  disturbance=None, max_speed=1e3, backend="auto", wrap=None)
    rec = make_problem(dyn, make(), rs.scenario.reference, rs.q0, None,
                       on_divergence="auto", **common)
    cost = make_problem(dyn, make(), rs.scenario.reference, rs.q0, None,
                        on_divergence="auto", cost_weight=0.05, **common)
    assert rec.cost_weight is None and cost.cost_weight == 0.05
    assert rec.mode == "raise" and cost.mode == "mark"  # J of a diverged run is inf
    for name in ("t", "q_ref", "v_ref", "a_ref", "q0", "v0"):
        assert getattr(rec, name).tobytes() == getattr(cost, name).tobytes(), name
    assert rec.q0.shape == (1, 3) and np.all(rec.v0 == 0) and rec.steps == 10


def test_per_run_friction_is_declared_by_the_plant():
    _, dyn, _ = _arm()
    models = [dyn.model, dyn.model]
    frictions = [Friction(viscous=0.1, coulomb=0.2), Friction(viscous=0.3, coulomb=0.4)]
    batch = PlantBatch(models, frictions)
    assert isinstance(batch, RunFriction)
    rows = batch.run_friction
    assert isinstance(rows, FrictionRows)
    np.testing.assert_array_equal(rows.viscous, [[0.1] * 3, [0.3] * 3])
    np.testing.assert_array_equal(rows.coulomb, [[0.2] * 3, [0.4] * 3])
    assert PlantBatch(models).run_friction is None
    assert not isinstance(dyn, RunFriction)  # the simulator's friction argument applies
