"""The native loop remembers a plant batch's model signatures and parameters (a sweep's chunk
runs every controller on one batch): the results stay those of a fresh batch, a batch
with other kinematics is still refused, and nothing outlives the batch."""

from __future__ import annotations

import gc
import weakref

import numpy as np
import pinocchio as pin
import pytest

from _native import SHORT, arm, gains_for, make
from arm3dof.exceptions import ConfigError
from arm3dof.model.batch import PlantBatch
from arm3dof.model.mismatch import PlantChange, plant_model
from arm3dof.native import loop
from arm3dof.native.build import compiler
from arm3dof.simulate import simulate

pytestmark = pytest.mark.skipif(compiler() is None, reason="no C compiler")


def _batch(a, payloads=(0.0, 0.5, 1.0)):
    return PlantBatch([plant_model(a.robot, PlantChange(payload=p)) for p in payloads])


def _run(a, plant, law):
    rows = {g: np.tile(np.asarray(v, dtype=float), (plant.batch, 1))
            for g, v in gains_for(law, a).items()}
    sc = a.rs.scenario
    return simulate(plant, make(law, a, rows), sc.reference, a.rs.q0, duration=SHORT,
                    h=sc.h, wrap=a.wrap, backend="native")


def test_a_remembered_batch_gives_the_bits_of_a_fresh_one():
    a = arm("arm3dof")
    plant = _batch(a)
    first = {law: _run(a, plant, law) for law in ("pid", "stsmc")}
    assert plant in loop._facts  # remembered after its first controller
    for law, res in first.items():
        again, fresh = _run(a, plant, law), _run(a, _batch(a), law)
        for other in (again, fresh):
            for name in ("q", "v", "u"):
                assert np.array_equal(getattr(res, name), getattr(other, name), equal_nan=True)


def test_other_kinematics_are_refused_after_a_good_batch():
    a = arm("arm3dof")
    _run(a, _batch(a), "pid")
    models = [plant_model(a.robot, PlantChange()) for _ in range(2)]
    bent = pin.Model(models[1])
    placement = bent.jointPlacements[2]
    bent.jointPlacements[2] = pin.SE3(placement.rotation, placement.translation + 0.01)
    with pytest.raises(ConfigError, match="kinematics differ"):
        _run(a, PlantBatch([models[0], bent]), "pid")


def test_the_memo_goes_with_the_batch():
    a = arm("arm3dof")
    plant = _batch(a)
    _run(a, plant, "pid")
    assert plant in loop._facts
    gone = weakref.ref(plant)
    del plant
    gc.collect()
    assert gone() is None  # the memo does not keep the batch alive


def test_a_plant_that_cannot_be_remembered_still_runs():
    """A plant batch that cannot be hashed (it defines ``__eq__``) is simply not remembered."""
    a = arm("arm3dof")

    class Unhashable(PlantBatch):
        def __eq__(self, other):
            return self is other

        __hash__ = None  # type: ignore[assignment]

    plant = Unhashable([plant_model(a.robot, PlantChange(payload=p)) for p in (0.0, 0.5)])
    res = _run(a, plant, "pid")
    fresh = _run(a, _batch(a, (0.0, 0.5)), "pid")
    assert np.array_equal(res.q, fresh.q, equal_nan=True)
