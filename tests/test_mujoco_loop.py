"""The closed loop on the MuJoCo plant: the same trajectory as the Pinocchio plant without
friction (1e-6 rad over the 10 s step), the thesis's friction's small difference, batches,
threads, divergence, and what armature, damping, dry friction, limits and a lag change."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pinocchio as pin
import pytest

from arm3dof.controllers import OpenLoop
from arm3dof.exceptions import ConfigError, Diverged
from arm3dof.model.batch import PlantBatch
from arm3dof.model.dynamics import Dynamics
from arm3dof.model.mismatch import PlantChange, plant_friction, plant_model
from arm3dof.model.perturbations import BatchDisturbance, Friction
from arm3dof.robots import available_robots
from arm3dof.simulate import simulate
from arm3dof.simulate.actuator import Actuator
from arm3dof.simulate.sensor import Sensor

pytest.importorskip("mujoco")

from _mujoco_cases import both, run_kwargs, setup  # noqa: E402
from arm3dof.simulate.mujoco import MujocoOptions, simulate_mujoco  # noqa: E402

#: the issue's agreement target [rad] over the 10 s step, without friction
AGREE = 1e-6


@pytest.mark.parametrize(("robot", "law"), [("arm3dof", "stsmc"), ("ur5", "pid"),
                                            ("arm3dof", "smc"), ("arm3dof", "ctc")])
def test_same_trajectory_as_pinocchio_without_friction(robot, law):
    ref, res = both(robot, law, friction=False)
    assert res.t.size == 1001 and not res.diverged.any()
    assert np.ptp(res.q[0], axis=0).max() > 0.25  # the arm moves: not a trivial agreement
    assert np.abs(res.q - ref.q).max() < AGREE
    np.testing.assert_allclose(res.u, ref.u, rtol=0, atol=1e-4)
    assert res.controller == ref.controller and res.joint_names == ref.joint_names


@pytest.mark.slow
@pytest.mark.parametrize("robot", [r for r in available_robots() if r not in ("ur5",)])
def test_every_listed_arm_agrees_with_pid(robot):
    ref, res = both(robot, "pid", friction=False)
    assert np.ptp(res.q[0], axis=0).max() > 0.25
    assert np.abs(res.q - ref.q).max() < AGREE


def test_viscous_friction_is_exact_and_coulomb_is_held_over_the_substep():
    ref, res = both("arm3dof", "stsmc", friction=Friction(viscous=0.003, coulomb=0.0))
    assert np.abs(res.q - ref.q).max() < AGREE  # dof_damping: at every RK4 stage
    ref, res = both("arm3dof", "stsmc")  # the thesis's friction, Fs = 0.04 N·m
    gap = np.abs(res.q - ref.q).max()
    assert 1e-6 < gap < 3e-3  # Fs sgn(θ̇) at the substep's start, not at every stage
    ref4, res4 = both("arm3dof", "stsmc", substeps=16)
    assert np.abs(res4.q - ref4.q).max() < gap  # smaller with a shorter step


def test_disturbance_agrees_without_friction():
    ref, res = both("arm3dof", "stsmc", friction=False, scenario="disturbance")
    assert np.abs(ref.q[0, 250] - ref.q[0, 150]).max() > 1e-4  # the pulse moved the arm
    assert np.abs(res.q - ref.q).max() < AGREE


def test_motor_lag_tends_to_the_closed_form_lag():
    ref, res = both("arm3dof", "pid", friction=False, actuator=Actuator(tau=0.02),
                    substeps=4)
    assert res.tau is not None and ref.tau is not None
    assert np.abs(res.q - ref.q).max() < 1e-5
    np.testing.assert_allclose(res.tau[:, 0], res.u[:, 0])  # starts at the first command
    robot, setup_, plant, controller = setup("arm3dof")
    kw = {**run_kwargs(robot, setup_), "actuator": Actuator(tau=0.02, rate_limit=100.0)}
    with pytest.raises(ConfigError, match="rate limit"):
        simulate_mujoco(plant, controller("pid"), setup_.scenario.reference, setup_.q0, **kw)


def test_batch_rows_and_threads_give_the_single_runs():
    robot, res, plant, controller = setup("arm3dof", friction=True)
    sc = res.scenario
    kw = {**run_kwargs(robot, res), "duration": 2.0}
    singles = [simulate_mujoco(plant, controller("pid"), sc.reference, res.q0, **kw)
               for _ in range(1)]
    ctrl = controller("pid")
    kp = np.asarray(ctrl.gains["kp"])
    scales = np.array([1.0, 0.7, 1.3, 0.5])[:, None]
    cls = type(ctrl)

    def batch_ctrl():
        gains = {g: np.asarray(a) for g, a in controller("pid").gains.items()}
        gains["kp"] = kp * scales
        return cls(plant, gains)

    one = simulate_mujoco(plant, batch_ctrl(), sc.reference, res.q0, threads=1, **kw)
    two = simulate_mujoco(plant, batch_ctrl(), sc.reference, res.q0, threads=2, **kw)
    np.testing.assert_array_equal(one.q, two.q)
    np.testing.assert_allclose(one.q[0], singles[0].q[0], rtol=0, atol=1e-12)
    assert np.abs(one.q[1] - one.q[2]).max() > 1e-3  # the rows differ


def test_plant_batch_of_different_plants_agrees_with_pinocchios():
    robot, res, plant, controller = setup("arm3dof", friction=False)
    sc = res.scenario
    models = [plant_model(robot, PlantChange(payload=p)) for p in (0.0, 1.0, 3.0)]
    batch = PlantBatch(models)
    kw = {**run_kwargs(robot, res), "duration": 3.0}

    def ctrl3():
        c = controller("stsmc")
        return type(c)(Dynamics(robot), {g: np.broadcast_to(a, (3, 3)).copy()
                                         for g, a in c.gains.items()}, switching="tanh")

    ref = simulate(batch, ctrl3(), sc.reference, res.q0, backend="numpy", **kw)
    got = simulate_mujoco(batch, ctrl3(), sc.reference, res.q0, **kw)
    assert np.abs(got.q - ref.q).max() < AGREE
    assert np.abs(got.q[0] - got.q[2]).max() > 1e-3  # the payload changes the run


def test_divergence_is_raised_or_marked():
    robot, res, plant, controller = setup("arm3dof", friction=False)
    sc = res.scenario
    c = controller("pid")
    big = {g: np.asarray(a) * (1e4 if g == "kd" else 1.0) for g, a in c.gains.items()}
    kw = {**run_kwargs(robot, res), "duration": 1.0}
    with pytest.raises(Diverged, match="MuJoCo"):
        simulate_mujoco(plant, type(c)(plant, big), sc.reference, res.q0, **kw)
    rows = {g: np.stack([np.asarray(c.gains[g])[0], np.asarray(a)[0]])
            for g, a in big.items()}
    out = simulate_mujoco(plant, type(c)(plant, rows), sc.reference, res.q0, **kw)
    assert out.diverged.tolist() == [False, True]
    k = int(round(out.diverged_at[1] / sc.h))
    assert np.isnan(out.q[1, k:]).all() and np.isfinite(out.q[1, :k]).all()
    assert np.isfinite(out.q[0]).all()


def _fall(options: MujocoOptions, plant=None) -> float:
    """How far the thesis arm falls open-loop in 1 s [rad] (largest joint)."""
    robot, res, dyn, _ = setup("arm3dof", scenario="openloop", friction=False)
    plant = dyn if plant is None else plant
    kw = {**run_kwargs(robot, res), "duration": 1.0}
    out = simulate_mujoco(plant, OpenLoop(dyn), res.scenario.reference, res.q0,
                          options=options, **kw)
    return float(np.abs(out.q[0, -1] - res.q0).max())


def test_damping_armature_and_dry_friction_hold_the_arm_back():
    free = _fall(MujocoOptions())
    assert free > 1.0
    assert _fall(MujocoOptions(damping=1.0)) < 0.9 * free
    assert _fall(MujocoOptions(armature=0.5)) < 0.9 * free
    assert _fall(MujocoOptions(frictionloss=200.0)) < 0.1  # more than gravity's torque


def test_limits_hold_the_joints():
    robot, res, dyn, _ = setup("arm3dof", scenario="openloop", friction=False)
    model = pin.Model(robot.model)
    model.lowerPositionLimit = res.q0 - 0.2
    model.upperPositionLimit = res.q0 + 0.2
    kw = {**run_kwargs(robot, res), "duration": 2.0}
    out = simulate_mujoco(Dynamics(model), OpenLoop(dyn), res.scenario.reference, res.q0,
                          options=MujocoOptions(limits=True), **kw)
    assert np.abs(out.q[0] - res.q0).max() < 0.2 + 0.05  # soft constraints: a little past
    assert _fall(MujocoOptions(), Dynamics(model)) > 1.0  # without them the arm falls


def test_refuses_what_it_cannot_take():
    robot, res, plant, controller = setup("arm3dof")
    sc = res.scenario
    kw = run_kwargs(robot, res)
    with pytest.raises(ConfigError, match="Dynamics, PlantBatch"):
        simulate_mujoco(object(), controller("pid"), sc.reference, res.q0, **kw)
    with pytest.raises(ConfigError, match="two motor lags"):
        simulate_mujoco(plant, controller("pid"), sc.reference, res.q0,
                        options=MujocoOptions(motor_lag=0.01),
                        **{**kw, "actuator": Actuator(tau=0.02)})
    with pytest.raises(ConfigError, match="threads"):
        simulate_mujoco(plant, controller("pid"), sc.reference, res.q0, threads=0, **kw)


def test_coulomb_at_every_stage_closes_the_gap():
    """The thesis's friction's whole gap is when Coulomb friction is evaluated."""
    robot, res, plant, controller = setup("arm3dof")
    sc = res.scenario
    kw = run_kwargs(robot, res)
    ref = simulate(plant, controller("stsmc"), sc.reference, res.q0, backend="numpy", **kw)
    got = simulate_mujoco(plant, controller("stsmc"), sc.reference, res.q0,
                          options=MujocoOptions(coulomb="stage"), **kw)
    assert np.abs(got.q - ref.q).max() < AGREE
    c = controller("stsmc")
    pair = type(c)(plant, {g: np.broadcast_to(a, (2, 3)).copy() for g, a in c.gains.items()},
                   switching="tanh")
    two = simulate_mujoco(plant, pair, sc.reference, res.q0, coulomb="stage", threads=2,
                          **kw)  # one chunk per thread, the callback in each
    np.testing.assert_allclose(two.q, np.concatenate([got.q, got.q]), rtol=0, atol=1e-12)
    import mujoco

    assert mujoco.get_mjcb_passive() is None  # removed after the run
    with pytest.raises(ConfigError, match="coulomb"):
        simulate_mujoco(plant, controller("stsmc"), sc.reference, res.q0, coulomb="rk4", **kw)


def test_a_sensor_measures_the_mujoco_state():
    sensor = Sensor(velocity="difference")
    ref, res = both("arm3dof", "pid", friction=False, sensor=sensor)
    clean = both("arm3dof", "pid", friction=False)[1]
    assert np.abs(res.q - ref.q).max() < AGREE
    assert np.abs(res.q - clean.q).max() > 1e-4  # the estimate changes the run


def test_a_sweeps_chunk_per_run_plants_friction_and_noise():
    """What a Monte-Carlo sweep's chunk passes (studies/sweep/chunk.py): one plant and one
    friction per run in a PlantBatch, noise seeded per run, friction=None."""
    robot, res, _, controller = setup("arm3dof", scenario="disturbance")
    sc = res.scenario
    changes = [PlantChange(payload=p, mass_scale=m, friction_scale=f)
               for p, m, f in ((0.0, 1.0, 1.0), (1.5, 0.9, 2.0), (3.0, 1.2, 0.5))]
    batch = PlantBatch([plant_model(robot, c) for c in changes],
                       [plant_friction(res.friction, c) for c in changes])
    base = sc.disturbance
    assert base is not None and base.noise is not None
    noise = BatchDisturbance([replace(base, noise=replace(base.noise, seed=s))
                              for s in (1, 2, 3)])
    kw = {**run_kwargs(robot, res), "friction": None, "disturbance": noise, "duration": 3.0,
          "on_divergence": "mark"}

    def ctrl3():
        c = controller("stsmc")
        return type(c)(Dynamics(robot), {g: np.broadcast_to(a, (3, 3)).copy()
                                         for g, a in c.gains.items()}, switching="tanh")

    ref = simulate(batch, ctrl3(), sc.reference, res.q0, backend="numpy", **kw)
    got = simulate_mujoco(batch, ctrl3(), sc.reference, res.q0, coulomb="stage", **kw)
    assert np.abs(got.q - ref.q).max() < AGREE
    held = simulate_mujoco(batch, ctrl3(), sc.reference, res.q0, **kw)
    assert 1e-6 < np.abs(held.q - ref.q).max() < 3e-3
    with pytest.raises(ConfigError, match="its own friction"):
        simulate_mujoco(batch, ctrl3(), sc.reference, res.q0,
                        **{**kw, "friction": res.friction})


def test_damping_and_armature_slow_the_closed_loop_step():
    """The controllers keep the rigid-body model; the plant's extra inertia and damping
    slow its step (the error 0.3 s in is larger)."""
    base = both("arm3dof", "pid", friction=False)[1]
    k = 30  # t = 0.3 s
    for opts in (MujocoOptions(damping=5.0), MujocoOptions(armature=0.5)):
        slowed = both("arm3dof", "pid", friction=False, options=opts)[1]
        assert np.abs(slowed.e[0, k]).sum() > 1.3 * np.abs(base.e[0, k]).sum(), opts
