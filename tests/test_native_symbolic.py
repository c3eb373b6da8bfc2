"""Symbolic rigid-body dynamics (CasADi SX, inertias as inputs) against Pinocchio."""

from __future__ import annotations

from typing import NamedTuple

import casadi as ca
import numpy as np
import pinocchio as pin
import pytest

from arm3dof import load_robot
from arm3dof.model.mismatch import PlantChange, plant_model
from arm3dof.model.symbolic import (
    PARAMS_PER_BODY,
    Structure,
    functions,
    inertial_params,
)
from arm3dof.robots import Robot

ROBOTS = ["arm3dof", "arm3dof-rods", "ur5", "panda", "double_pendulum", "z1", "kinova",
          "so100"]
STATES = 20
RTOL = 1e-10


class Built(NamedTuple):
    """A model, its symbolic dynamics as Functions and its nominal parameters."""

    model: pin.Model
    fns: dict[str, ca.Function]
    p: np.ndarray
    robot: Robot | None


def _mixed_model() -> pin.Model:
    """A branched tree of every supported joint kind, random placements, inertias, gravity."""
    rng = np.random.default_rng(11)

    def unit() -> np.ndarray:
        x = rng.normal(size=3)
        return x / np.linalg.norm(x)

    # depth-first, as Pinocchio's crba and computeCoriolisMatrix assume
    joints = [(0, pin.JointModelRY()), (1, pin.JointModelPX()),
              (2, pin.JointModelRevoluteUnaligned(unit())), (3, pin.JointModelRZ()),
              (2, pin.JointModelPZ()), (1, pin.JointModelPrismaticUnaligned(unit())),
              (6, pin.JointModelRX()), (7, pin.JointModelPY())]
    model = pin.Model()
    for parent, joint in joints:
        placement = pin.SE3(pin.exp3(rng.normal(size=3)), 0.3 * rng.normal(size=3))
        jid = model.addJoint(parent, joint, placement, f"j{model.njoints}")
        a = 0.1 * rng.normal(size=(3, 3))
        inertia = pin.Inertia(rng.uniform(0.5, 2.0), 0.1 * rng.normal(size=3),
                              a @ a.T + 0.01 * np.eye(3))
        model.appendBodyToJoint(jid, inertia, pin.SE3.Identity())
    model.gravity.linear = 9.81 * unit()
    return model


def _build(model: pin.Model, robot: Robot | None = None) -> Built:
    return Built(model, functions(model), inertial_params(model), robot)


@pytest.fixture(scope="module", params=[*ROBOTS, "mixed-tree"])
def built(request: pytest.FixtureRequest) -> Built:
    if request.param == "mixed-tree":
        return _build(_mixed_model())
    robot = load_robot(request.param)
    return _build(robot.model, robot)


def _states(n: int, seed: int = 0):
    rng = np.random.default_rng(seed)
    for _ in range(STATES):
        yield rng.uniform(-np.pi, np.pi, n), *rng.normal(size=(3, n))


def _mass(model: pin.Model, data: pin.Data, q: np.ndarray) -> np.ndarray:
    m = pin.crba(model, data, q)
    return np.triu(m) + np.triu(m, 1).T


def _assert_close(got, want, what: str) -> None:
    got = np.asarray(got, dtype=float).reshape(np.shape(want))
    err = np.linalg.norm(got - want)
    assert err <= RTOL * max(np.linalg.norm(want), 1e-12), (what, err, np.linalg.norm(want))


def _compare(fns: dict[str, ca.Function], p: np.ndarray, model: pin.Model, seed: int) -> None:
    """Every Function at seeded random states against Pinocchio on ``model``."""
    data = model.createData()
    for q, v, a, w in _states(model.nv, seed):
        tau = a  # normal, as torques
        _assert_close(fns["rnea"](q, v, a, p), pin.rnea(model, data, q, v, a), "rnea")
        _assert_close(fns["aba"](q, v, tau, p), pin.aba(model, data, q, v, tau), "aba")
        _assert_close(fns["gravity"](q, p), pin.computeGeneralizedGravity(model, data, q),
                      "gravity")
        c = pin.computeCoriolisMatrix(model, data, q, v)
        _assert_close(fns["coriolis_times"](q, v, w, p), c @ w, "coriolis_times")
        m = _mass(model, data, q)
        _assert_close(fns["mass_matrix"](q, p), m, "mass_matrix")
        _assert_close(fns["solve_mass"](q, w, p), np.linalg.solve(m, w), "solve_mass")


def test_matches_pinocchio(built: Built) -> None:
    _compare(built.fns, built.p, built.model, seed=0)


def test_coriolis_is_bilinear_and_zero_for_zero_w(built: Built) -> None:
    ct = built.fns["coriolis_times"]
    zero = np.zeros(built.model.nv)
    for q, v, _, w in _states(built.model.nv, seed=1):
        assert np.all(np.asarray(ct(q, v, zero, built.p)) == 0.0)
        assert np.all(np.asarray(ct(q, zero, w, built.p)) == 0.0)
        cw = np.asarray(ct(q, v, w, built.p)).ravel()
        np.testing.assert_allclose(np.asarray(ct(q, 2 * v, -3 * w, built.p)).ravel(), -6 * cw,
                                   rtol=1e-12, atol=1e-12 * np.linalg.norm(cw))
        # C v is the velocity term of the inverse dynamics
        _assert_close(ct(q, v, v, built.p),
                      np.asarray(built.fns["rnea"](q, v, zero, built.p)
                                 - built.fns["gravity"](q, built.p)).ravel(), "C v")


def test_coriolis_zero_for_zero_w_symbolically() -> None:
    s = Structure(load_robot("arm3dof").model)
    q, v = ca.SX.sym("q", s.n), ca.SX.sym("v", s.n)
    p = ca.SX.sym("p", PARAMS_PER_BODY * s.n)
    out = s.coriolis_times(q, v, ca.SX.zeros(s.n, 1), p)
    assert all(out[i].is_zero() for i in range(s.n))


def test_changed_inertias_without_rebuilding(built: Built) -> None:
    if built.robot is None:
        rng = np.random.default_rng(3)
        changed = pin.Model(built.model)
        for j in range(1, changed.njoints):
            changed.inertias[j] = changed.inertias[j] + pin.Inertia(
                rng.uniform(0.1, 1.0), 0.1 * rng.normal(size=3), 0.01 * np.eye(3))
    else:
        change = PlantChange(payload=3.0, payload_inertia=[0.01, 0.02, 0.025], mass_scale=1.3)
        changed = plant_model(built.robot, change)
    p = inertial_params(changed)
    assert np.linalg.norm(p - built.p) > 0.1
    _compare(built.fns, p, changed, seed=2)


def test_inertial_params_layout() -> None:
    model = load_robot("ur5").model
    p = inertial_params(model)
    assert p.shape == (PARAMS_PER_BODY * model.nv,)
    inert = model.inertias[2]
    body = p[PARAMS_PER_BODY:2 * PARAMS_PER_BODY]
    assert body[0] == inert.mass
    np.testing.assert_array_equal(body[1:4], inert.lever)
    i3 = inert.inertia
    np.testing.assert_array_equal(body[4:], [i3[0, 0], i3[0, 1], i3[1, 1], i3[0, 2],
                                             i3[1, 2], i3[2, 2]])


def test_structure_shapes() -> None:
    s = Structure(load_robot("panda").model)
    n = s.n
    assert n == 7
    q, v, a = (ca.SX.sym(x, n) for x in "qva")
    p = ca.SX.sym("p", PARAMS_PER_BODY * n)
    assert s.rnea(q, v, a, p).shape == (n, 1)
    assert s.aba(q, v, a, p).shape == (n, 1)
    assert s.gravity(q, p).shape == (n, 1)
    assert s.coriolis_times(q, v, a, p).shape == (n, 1)
    assert s.solve_mass(q, a, p).shape == (n, 1)
    m = s.mass_matrix(q, p)
    assert m.shape == (n, n)
    assert all(ca.is_equal(m[i, j], m[j, i]) for i in range(n) for j in range(n))


def _tiny(joint: pin.JointModel) -> pin.Model:
    model = pin.Model()
    jid = model.addJoint(0, pin.JointModelRZ(), pin.SE3.Identity(), "base")
    model.appendBodyToJoint(jid, pin.Inertia.FromSphere(1.0, 0.1), pin.SE3.Identity())
    jid = model.addJoint(jid, joint, pin.SE3.Identity(), "odd")
    model.appendBodyToJoint(jid, pin.Inertia.FromSphere(1.0, 0.1), pin.SE3.Identity())
    return model


@pytest.mark.parametrize(("joint", "kind"), [
    (pin.JointModelFreeFlyer(), "JointModelFreeFlyer"),
    (pin.JointModelSpherical(), "JointModelSpherical"),
    (pin.JointModelRUBZ(), "JointModelRUBZ"),
])
def test_unsupported_joint(joint: pin.JointModel, kind: str) -> None:
    with pytest.raises(ValueError, match=kind) as exc:
        Structure(_tiny(joint))
    assert "\n" not in str(exc.value)
    assert "'odd'" in str(exc.value)


def test_armature_refused() -> None:
    model = _tiny(pin.JointModelRY())
    model.armature = np.array([0.0, 0.1])
    with pytest.raises(ValueError, match="armature") as exc:
        Structure(model)
    assert "\n" not in str(exc.value)
