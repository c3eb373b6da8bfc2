"""The MuJoCo plant's model: the same dynamics as Pinocchio's on every listed arm, plant
changes carried over, the options validated, and the one-line error without MuJoCo."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from arm3dof.exceptions import ConfigError
from arm3dof.model.dynamics import Dynamics
from arm3dof.model.mismatch import PlantChange, plant_model
from arm3dof.model.mujoco_options import MujocoOptions, parse_mujoco_keys
from arm3dof.robots import available_robots, load_robot

mujoco = pytest.importorskip("mujoco")

from arm3dof.simulate.mujoco.model import (  # noqa: E402
    build_model,
    joint_addresses,
)


def _mass_and_bias(m, pin_model, q, v):
    """MuJoCo's M(q) (through mj_mulM, which every version has) and C(q, v) v + G(q)."""
    d = mujoco.MjData(m)
    qadr, dadr = joint_addresses(m, 1, pin_model)
    d.qpos[qadr[0]] = q
    d.qvel[dadr[0]] = v
    mujoco.mj_forward(m, d)
    full = np.zeros((m.nv, m.nv))
    for i in range(m.nv):
        e = np.zeros(m.nv)
        e[i] = 1.0
        col = np.zeros(m.nv)
        mujoco.mj_mulM(m, d, col, e)
        full[:, i] = col
    return full[np.ix_(dadr[0], dadr[0])], d.qfrc_bias[dadr[0]].copy()


@pytest.mark.parametrize("name", available_robots())
def test_mass_matrix_and_bias_forces_equal_pinocchios(name):
    robot = load_robot(name)
    dyn = Dynamics(robot)
    m = build_model([robot.model], timestep=0.01)
    assert m.ngeom == 0 and m.nu == 0
    np.testing.assert_array_equal(m.opt.gravity, robot.model.gravity.linear)
    rng = np.random.default_rng(7)
    n = robot.model.nv
    lo = np.maximum(robot.model.lowerPositionLimit, -np.pi)
    hi = np.minimum(robot.model.upperPositionLimit, np.pi)
    for _ in range(10):
        q, v = rng.uniform(lo, hi), rng.uniform(-3, 3, n)
        mass, bias = _mass_and_bias(m, robot.model, q, v)
        m_pin = dyn.mass_matrix(q[None])[0]
        b_pin = dyn.rnea(q[None], v[None], np.zeros((1, n)))[0]
        # the point masses' 1e-12 kg·m² bound is the only change: about 1e-12
        np.testing.assert_allclose(mass, m_pin, rtol=0, atol=1e-10 * max(1, abs(m_pin).max()))
        np.testing.assert_allclose(bias, b_pin, rtol=0, atol=1e-10 * max(1, abs(b_pin).max()))


@pytest.mark.parametrize("name", ["arm3dof", "ur5"])
def test_plant_changes_reach_the_mujoco_model(name):
    robot = load_robot(name)
    change = PlantChange(payload=2.0, payload_inertia=0.01, mass_scale=1.3)
    changed = plant_model(robot, change)
    m = build_model([changed], timestep=0.01)
    q = np.full(robot.model.nv, 0.4)
    v = np.full(robot.model.nv, -0.5)
    mass, bias = _mass_and_bias(m, changed, q, v)
    dyn = Dynamics(changed)
    np.testing.assert_allclose(mass, dyn.mass_matrix(q[None])[0], rtol=0, atol=1e-9)
    np.testing.assert_allclose(bias, dyn.rnea(q[None], v[None], 0 * v[None])[0], rtol=0,
                               atol=1e-9)
    nominal, _ = _mass_and_bias(build_model([robot.model], timestep=0.01), robot.model, q, v)
    assert mass[0, 0] > nominal[0, 0] + 0.1  # heavier, as the Pinocchio plant


def test_stacked_runs_are_independent_copies():
    robot = load_robot("arm3dof")
    models = [robot.model, plant_model(robot, PlantChange(mass_scale=2.0))]
    m = build_model(models, timestep=0.01)
    assert m.nv == 6 and m.nbody == 7
    qadr, dadr = joint_addresses(m, 2, robot.model)
    assert sorted(qadr.ravel()) == list(range(6)) and sorted(dadr.ravel()) == list(range(6))
    d = mujoco.MjData(m)
    d.qpos[qadr] = [[1.0, 0.5, 0.2], [1.0, 0.5, 0.2]]
    mujoco.mj_forward(m, d)
    g = d.qfrc_bias[dadr]
    np.testing.assert_allclose(g[1], 2 * g[0], rtol=1e-12)  # gravity scales with the masses


def test_options_reach_the_model():
    robot = load_robot("arm3dof")
    opts = MujocoOptions(armature=(0.1, 0.2, 0.3), damping=0.5, frictionloss=0.2, limits=True,
                         motor_lag=0.02)
    m = build_model([robot.model], timestep=0.01, options=opts, viscous=[np.full(3, 0.003)])
    np.testing.assert_allclose(m.dof_armature, [0.1, 0.2, 0.3])
    np.testing.assert_allclose(np.asarray(m.dof_damping).reshape(3, -1)[:, 0], 0.503)
    np.testing.assert_allclose(m.dof_frictionloss, 0.2)
    assert m.jnt_limited.all()
    np.testing.assert_allclose(m.jnt_range, [[-20, 20]] * 3)
    assert m.nu == 3 and m.na == 3
    np.testing.assert_allclose(m.actuator_dynprm[:, 0], 0.02)


@pytest.mark.parametrize("bad", [{"damping": -1}, {"armature": "x"}, {"limits": 1},
                                 {"motor_lag": -0.1}, {"frictionloss": [0.1, float("nan")]},
                                 {"motor_lag": True}, {"coulomb": "rk4"}])
def test_options_refuse_bad_values(bad):
    with pytest.raises(ConfigError, match=next(iter(bad))):
        MujocoOptions(**bad)


def test_per_joint_option_needs_one_value_per_joint():
    with pytest.raises(ConfigError, match="3 joints"):
        MujocoOptions(damping=(0.1, 0.2)).vector("damping", 3)


def test_mujoco_keys_refused_with_another_engine():
    assert parse_mujoco_keys({"payload": 1.0, "armature": 0.1}).armature == 0.1
    with pytest.raises(ConfigError, match=r"armature, limits: only the MuJoCo plant"):
        parse_mujoco_keys({"armature": 0.1, "limits": True}, engine="pinocchio")
    assert parse_mujoco_keys({"payload": 1.0}, engine="pinocchio").is_ideal
    opts = parse_mujoco_keys({"coulomb": "stage", "damping": [0.1, 0.2, 0.3]})
    assert opts.coulomb == "stage" and opts.damping == (0.1, 0.2, 0.3)
    assert MujocoOptions(**opts.as_dict()) == opts


def test_without_mujoco_the_import_says_which_extra_to_install():
    code = ("import sys; sys.modules['mujoco'] = None\n"
            "import arm3dof.model.mujoco_options\n"
            "try:\n"
            "    import arm3dof.simulate.mujoco\n"
            "except Exception as exc:\n"
            "    print(type(exc).__name__, exc, sep='|')\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout.strip()
    kind, message = out.split("|")
    assert kind == "ConfigError"
    assert 'pip install "arm3dof[mujoco]"' in message and "\n" not in message
