"""Model mismatch: plant changes, the changed model against the closed form, batches of
different plants, and a heavier payload degrading every controller."""

from __future__ import annotations

import argparse

import numpy as np
import pinocchio as pin
import pytest

from arm3dof import load_gains, load_scenario
from arm3dof.analysis.metrics import cost_j, iae
from arm3dof.cli.common import add_mismatch_arguments, plant_overrides
from arm3dof.controllers import get_controller
from arm3dof.exceptions import ConfigError
from arm3dof.model.batch import PlantBatch, stack_models
from arm3dof.model.dynamics import Dynamics
from arm3dof.model.mismatch import (
    PlantChange,
    parse_plant_table,
    plant_friction,
    plant_model,
)
from arm3dof.model.perturbations import Disturbance, Friction, Noise, Pulse
from arm3dof.robots import load_robot
from arm3dof.scenarios import resolve_scenario
from arm3dof.simulate import simulate
from arm3dof.thesis import analytic
from arm3dof.thesis.analytic import ArmParams


@pytest.fixture(scope="module")
def arm():
    return load_robot("arm3dof")


# -- PlantChange and the [plant] table -------------------------------------------------------
@pytest.mark.parametrize(
    ("kwargs", "words"),
    [
        ({"payload": -1.0}, "payload must be in"),
        ({"payload": 1e300}, "payload must be in"),
        ({"payload": float("nan")}, "payload [kg] must be finite"),
        ({"payload": True}, "payload [kg] must be a number"),
        ({"payload": "2"}, "must be a number"),
        ({"mass_scale": 0.0}, "mass_scale must be in"),
        ({"mass_scale": 1e-320}, "mass_scale must be in"),
        ({"friction_scale": 1e300}, "friction_scale must be in"),
        ({"mass_scale": float("inf")}, "mass_scale must be finite"),
        ({"friction_scale": -0.5}, "friction_scale must be in"),
        ({"payload_inertia": 0.01}, "needs a payload mass"),
        ({"payload": 1.0, "payload_inertia": [1.0, -1.0, 1.0]}, "positive semi-definite"),
        ({"payload": 1.0, "payload_inertia": [1.0, 1.0, 3.0]}, "triangle inequality"),
        ({"payload": 1.0, "payload_inertia": [1.0, 2.0]}, "3 principal moments"),
        ({"payload": 1.0, "payload_inertia": [[1, 0.5, 0], [0, 1, 0], [0, 0, 1]]},
         "symmetric"),
        ({"payload": 1.0, "payload_inertia": "heavy"}, "payload_inertia must be"),
    ],
)
def test_plant_change_rejects_bad_values(kwargs, words):
    with pytest.raises(ConfigError) as exc:
        PlantChange(**kwargs)
    assert words in str(exc.value)


def test_plant_change_defaults_and_forms():
    assert PlantChange().is_nominal
    assert not PlantChange(payload=0.5).is_nominal
    assert not PlantChange(friction_scale=2.0).is_nominal
    assert PlantChange(payload=1, payload_inertia=0.02).inertia_matrix()[1, 1] == 0.02
    diag = PlantChange(payload=1, payload_inertia=[0.01, 0.02, 0.025]).inertia_matrix()
    np.testing.assert_array_equal(np.diag(diag), [0.01, 0.02, 0.025])
    full = PlantChange(payload=1, payload_inertia=np.eye(3) * 0.1)
    assert full.payload_inertia == ((0.1, 0.0, 0.0), (0.0, 0.1, 0.0), (0.0, 0.0, 0.1))
    hash(full)  # frozen and hashable
    assert full.as_dict()["payload_inertia"] == [[0.1, 0, 0], [0, 0.1, 0], [0, 0, 0.1]]


def test_parse_plant_table():
    assert parse_plant_table(None) == PlantChange()
    c = parse_plant_table({"payload": 1.5, "mass_scale": 1.1, "friction_scale": 2,
                           "payload_inertia": [0.01, 0.01, 0.01]})
    assert (c.payload, c.mass_scale, c.friction_scale) == (1.5, 1.1, 2.0)
    with pytest.raises(ConfigError, match=r"unknown key\(s\) \['paylod'\].*allowed"):
        parse_plant_table({"paylod": 1.0})
    with pytest.raises(ConfigError, match="must be a table"):
        parse_plant_table([1.0])  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match="mass_scale must be in"):
        parse_plant_table({"mass_scale": -1})


# -- the changed model ---------------------------------------------------------------------
def test_plant_model_is_a_copy(arm):
    before = [arm.model.inertias[j].mass for j in range(arm.model.njoints)]
    m = plant_model(arm, PlantChange(payload=3.0, mass_scale=1.5))
    assert [arm.model.inertias[j].mass for j in range(arm.model.njoints)] == before
    assert m.inertias[3].mass == pytest.approx(5.0 * 1.5 + 3.0)
    nominal = plant_model(arm, PlantChange())
    for j in range(arm.model.njoints):
        assert nominal.inertias[j] == arm.model.inertias[j]


@pytest.mark.parametrize(("change", "params"), [
    (PlantChange(payload=2.0), ArmParams(m3=7.0)),  # the tool is at link 3's point mass
    (PlantChange(mass_scale=1.2), ArmParams(m1=6.0, m2=6.0, m3=6.0)),
    (PlantChange(payload=1.0, mass_scale=0.8), ArmParams(m1=4.0, m2=4.0, m3=5.0)),
])
def test_plant_model_matches_the_closed_form(arm, states, change, params):
    dyn = Dynamics(plant_model(arm, change))
    q = states.q[:200]
    np.testing.assert_allclose(dyn.mass_matrix(q), analytic.mass_matrix(q, params),
                               rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(dyn.gravity(q), analytic.gravity(q, params),
                               rtol=1e-12, atol=1e-11)


def test_payload_inertia_is_added_at_the_tool(arm):
    i_zz = 0.05
    m = plant_model(arm, PlantChange(payload=1.0, payload_inertia=[0.03, 0.04, i_zz]))
    point = plant_model(arm, PlantChange(payload=1.0))
    # joint 1 turns about z; with the arm horizontal (q2 = q3 = 0) the tool's z axis is
    # parallel to joint 1's, so M11 grows by exactly the payload's Izz
    q = np.array([0.3, 0.0, 0.0])
    m11 = pin.crba(m, m.createData(), q)[0, 0]
    m11_point = pin.crba(point, point.createData(), q)[0, 0]
    assert m11 - m11_point == pytest.approx(i_zz, abs=1e-12)


def test_payload_frame_must_exist(arm):
    with pytest.raises(ConfigError, match="no frame 'gripper'"):
        plant_model(arm, PlantChange(payload=1.0), frame="gripper")
    with pytest.raises(ConfigError, match="fixed to the world"):
        plant_model(arm, PlantChange(payload=1.0), frame="base_link")


def test_plant_friction():
    f = Friction(viscous=0.003, coulomb=(0.04, 0.05, 0.06))
    assert plant_friction(None, PlantChange(friction_scale=2)) is None
    assert plant_friction(f, PlantChange()) is f
    g = plant_friction(f, PlantChange(friction_scale=2.0))
    assert g.viscous == pytest.approx(0.006) and g.coulomb == pytest.approx((0.08, 0.1, 0.12))
    assert not plant_friction(f, PlantChange(friction_scale=0.0)).active


# -- batches of different plants -------------------------------------------------------------
def _changes(k: int) -> list[PlantChange]:
    rng = np.random.default_rng(7)
    return [PlantChange(payload=float(rng.uniform(0, 3)), mass_scale=float(rng.uniform(0.8, 1.2)),
                        payload_inertia=float(rng.uniform(0, 0.01)))
            for _ in range(k)]


def test_plant_batch_aba_is_bitwise_each_plant_alone(arm, states):
    changes = _changes(19)  # more than one forest (GROUP = 8) with a partial last one
    models = [plant_model(arm, c) for c in changes]
    frictions = [Friction(viscous=0.003 * (i + 1), coulomb=0.01 * i) for i in range(19)]
    batch = PlantBatch(models, frictions)
    q, v, tau = states.q[:19], states.v[:19], states.tau[:19]
    a = batch.aba(q, v, tau)
    for b, (m, f) in enumerate(zip(models, frictions, strict=True)):
        alone = Dynamics(m).aba(q[b], v[b], tau[b] - (f.coulomb * np.sign(v[b]))
                                - f.viscous * v[b])
        np.testing.assert_array_equal(a[b], alone[0])


def test_stack_models_checks_layouts(arm):
    other = load_robot("arm3dof", lock_joints=["joint3"])
    with pytest.raises(ConfigError, match="joint layout"):
        stack_models([arm.model, other.model])
    with pytest.raises(ConfigError, match="at least one"):
        stack_models([])
    with pytest.raises(ConfigError, match="share law and eps"):
        PlantBatch([arm.model] * 2, [Friction(law="sign"), Friction(law="smooth")])
    with pytest.raises(ConfigError, match="2 frictions for 3 plants"):
        PlantBatch([arm.model] * 3, [None, None])


def test_batched_plants_simulate_bitwise_like_each_plant_alone(arm):
    sc = load_scenario("step")
    changes = _changes(5)
    fr = Friction(viscous=0.003, coulomb=0.04)
    dist = Disturbance((Pulse(amplitude=2.0, start=0.5, end=0.7),), Noise(0.1, seed=3))
    nominal = Dynamics(arm)
    gains = load_gains("thesis", "stsmc")
    kw = {"duration": 2.0, "on_divergence": "mark", "backend": "numpy", "disturbance": dist}
    plant = PlantBatch([plant_model(arm, c) for c in changes],
                       [plant_friction(fr, c) for c in changes])
    tiled = {k: np.tile(np.asarray(v, dtype=float), (5, 1)) for k, v in gains.items()}
    res = simulate(plant, get_controller("stsmc")(nominal, tiled), sc.reference,
                   np.array(sc.q0), friction=None, **kw)
    for b, c in enumerate(changes):
        alone = simulate(Dynamics(plant_model(arm, c)), get_controller("stsmc")(nominal, gains),
                         sc.reference, np.array(sc.q0), friction=plant_friction(fr, c), **kw)
        np.testing.assert_array_equal(res.q[b], alone.q[0])
        np.testing.assert_array_equal(res.u[b], alone.u[0])
    with pytest.raises(ConfigError, match="5 plants"):
        simulate(plant, get_controller("stsmc")(nominal, gains), sc.reference,
                 np.array(sc.q0), friction=None, **kw)


# -- a heavier payload degrades every controller ---------------------------------------------
@pytest.mark.parametrize("name", ["pid", "smc", "stsmc"])
def test_heavier_payload_worsens_tracking(arm, name):
    """Step scenario, thesis gains, controller on the nominal model; plants with 0, 2 and
    4 kg at the tool in one batch. 20 RK4 substeps keep PID's runs from diverging where
    the arm folds onto joint 1's axis (with one substep PID diverges at 2 kg)."""
    sc = load_scenario("step")
    payloads = (0.0, 2.0, 4.0)
    changes = [PlantChange(payload=p) for p in payloads]
    plant = PlantBatch([plant_model(arm, c) for c in changes],
                       [plant_friction(sc.friction, c) for c in changes])
    gains = {k: np.tile(np.asarray(v, dtype=float), (3, 1)) if np.ndim(v) else np.full((3, 3), v)
             for k, v in load_gains("thesis", name).items()}
    ctrl = get_controller(name)(Dynamics(arm), gains)
    res = simulate(plant, ctrl, sc.reference, np.array(sc.q0), duration=sc.duration,
                   substeps=20, friction=None, on_divergence="mark", backend="numpy")
    assert not res.diverged.any()
    err = iae(res).sum(axis=1)
    assert err[0] < err[1] < err[2], f"{name}: IAE {err} for payloads {payloads} kg"
    if name != "pid":  # PID's J also weighs its torque swings, which a 4 kg payload damps
        j = cost_j(res)
        assert j[0] < j[1] < j[2]


# -- the run/compare options -----------------------------------------------------------------
def apply_mismatch(args, arm, sc):
    """The plant model and friction the options give (through the library's resolution)."""
    setup = resolve_scenario(arm, sc, plant_overrides(args))
    return setup.plant_model, setup.friction


def mismatch_change(args, sc):
    return resolve_scenario(load_robot("arm3dof"), sc, plant_overrides(args)).plant


def test_mismatch_options_over_the_plant_table(arm):
    parser = argparse.ArgumentParser()
    add_mismatch_arguments(parser)
    sc = load_scenario("step")
    args = parser.parse_args([])
    assert apply_mismatch(args, arm, sc) == (None, sc.friction)
    args = parser.parse_args(["--payload", "1.5", "--friction-scale", "2",
                              "--payload-inertia", "0.01,0.01,0.01"])
    model, fr = apply_mismatch(args, arm, sc)
    assert model.inertias[3].mass == pytest.approx(6.5)
    assert fr.viscous == pytest.approx((0.006,) * 3)
    args = parser.parse_args(["--friction-scale", "0.5"])
    model, fr = apply_mismatch(args, arm, sc)
    assert model is None and fr.coulomb == pytest.approx((0.02,) * 3)
    with pytest.raises(SystemExit):
        parser.parse_args(["--payload", "-1"])
    with pytest.raises(SystemExit):
        parser.parse_args(["--payload-inertia", "1,2"])
    # the scenario's [plant] table, with an option laid over it
    from dataclasses import replace

    table = replace(sc, data={**sc.data, "plant": {"payload": 1.0, "mass_scale": 1.2}})
    change = mismatch_change(parser.parse_args(["--mass-scale", "0.9"]), table)
    assert (change.payload, change.mass_scale) == (1.0, 0.9)
    with pytest.raises(ConfigError, match="unknown key"):
        mismatch_change(parser.parse_args([]),
                        replace(sc, data={**sc.data, "plant": {"load": 1}}))
