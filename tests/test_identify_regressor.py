"""The regressor reproduces Pinocchio's RNEA; the base parameters reproduce the torques."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from _identify import ARMS, robot
from arm3dof.identify.fit import from_log_cholesky, pseudo_inertia, to_log_cholesky
from arm3dof.identify.regressor import base_parameters, nominal_parameters, stacked_regressor


def _states(r, count, seed):
    rng = np.random.default_rng(seed)
    q = rng.uniform(np.maximum(r.lower, -3), np.minimum(r.upper, 3), (count, r.nv))
    return q, rng.normal(size=(count, r.nv)), rng.normal(size=(count, r.nv))


@pytest.mark.parametrize("name", ARMS)
def test_regressor_reproduces_rnea_and_friction(name):
    r = robot(name)
    q, v, a = _states(r, 20, 1)
    fv, fs = np.linspace(0.01, 0.02, r.nv), np.linspace(0.1, 0.2, r.nv)
    W = stacked_regressor(r.model, q, v, a)
    pi = nominal_parameters(r.model, fv, fs)
    d = r.model.createData()
    tau = np.stack([pin.rnea(r.model, d, q[k], v[k], a[k]) for k in range(20)])
    tau = tau + fv * v + fs * np.sign(v)
    assert np.abs(W @ pi - tau.reshape(-1)).max() < 1e-10 * max(1.0, np.abs(tau).max())


@pytest.mark.parametrize("name", ARMS)
def test_base_parameters_reproduce_torques(name):
    r = robot(name)
    base = base_parameters(r)
    q, v, a = _states(r, 30, 2)  # other states than the ones the base was found on
    W = stacked_regressor(r.model, q, v, a)
    rng = np.random.default_rng(3)
    for pi in (nominal_parameters(r.model, 0.01, 0.1), rng.normal(size=W.shape[1])):
        full = W @ pi
        assert np.abs(base.columns(W) @ base.project(pi) - full).max() < 1e-8 * max(
            1.0, np.abs(full).max())
    assert base.rank < W.shape[1]  # every arm has unidentifiable or regrouped columns
    assert np.linalg.matrix_rank(base.columns(W)) == base.rank


def test_thesis_arm_point_mass_on_the_first_axis_is_not_identifiable():
    base = base_parameters(robot("arm3dof"))
    unid = {base.names[i] for i in base.unidentifiable}
    assert "joint1.m" in unid and "joint1.mcz" in unid


def _box(rng):
    """A random solid box's ten parameters (realisable)."""
    m, (x, y, z) = rng.uniform(0.5, 3), rng.uniform(0.05, 0.5, 3)
    rot = pin.exp3(rng.normal(size=3))
    inertia = rot @ np.diag([y * y + z * z, x * x + z * z, x * x + y * y]) @ rot.T * m / 12
    body = pin.Inertia(m, rng.normal(size=3) * 0.2, inertia)
    return np.asarray(body.toDynamicParameters()).ravel()


def test_log_cholesky_round_trip_and_jacobian():
    rng = np.random.default_rng(0)
    for _ in range(5):
        pi = _box(rng)
        theta = to_log_cholesky(pi)
        back, jac = from_log_cholesky(theta)
        assert np.allclose(back, pi, atol=1e-12)
        assert np.allclose(pseudo_inertia(pi),
                           pin.PseudoInertia.FromDynamicParameters(pi).toMatrix())
        step = 1e-6
        fd = np.stack([(from_log_cholesky(theta + step * e)[0]
                        - from_log_cholesky(theta - step * e)[0]) / (2 * step)
                       for e in np.eye(10)], axis=1)
        assert np.allclose(fd, jac, atol=1e-6)
        # any real log-Cholesky vector is a realisable body
        body, _ = from_log_cholesky(rng.normal(size=10))
        assert np.linalg.eigvalsh(pseudo_inertia(body))[0] > 0
