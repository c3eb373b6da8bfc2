"""Batched Pinocchio dynamics (model.dynamics) against the closed forms and the identities."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from arm3dof.model.dynamics import Dynamics
from arm3dof.robots import load_robot
from arm3dof.thesis import analytic

TOL = 1e-10  # relative


def rel_close(actual: np.ndarray, desired: np.ndarray, rtol: float = TOL) -> None:
    """``max|actual − desired| <= rtol · max(1, max|desired|)``."""
    np.testing.assert_allclose(actual, desired, rtol=0, atol=rtol * max(1.0, np.abs(desired).max()))


def mv(m: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Batched matrix-vector product, (B, n, n) · (B, n)."""
    return np.einsum("bij,bj->bi", m, x)


def mdot_fd(dyn: Dynamics, q: np.ndarray, v: np.ndarray, step: float = 1e-3) -> np.ndarray:
    """Ṁ = d/dt M(q + t v) by a 4th-order central difference of CRBA (not from C + Cᵀ)."""
    h = step / np.maximum(1.0, np.abs(v).max(axis=1))[:, None]

    def m(k: float) -> np.ndarray:
        return dyn.mass_matrix(q + k * h * v)

    return (-m(2) + 8 * m(1) - 8 * m(-1) + m(-2)) / (12 * h[:, :, None])


def random_states(robot, n: int, seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """q within the finite joint limits (else ±π), v and w in ±3 rad/s, each (n, nv)."""
    rng = np.random.default_rng(seed)
    lo, hi = np.maximum(robot.lower, -np.pi), np.minimum(robot.upper, np.pi)
    q = rng.uniform(lo, hi, (n, robot.nq))
    return q, rng.uniform(-3, 3, (n, robot.nv)), rng.uniform(-3, 3, (n, robot.nv))


@pytest.fixture(scope="module", params=["ur5", "panda"])
def erd_robot(request):
    """Two example-robot-data arms (6 and 7 joints) for the model-independent identities."""
    return load_robot(request.param)


# -- Pinocchio == closed forms (issue 2: 1000 seeded states, both URDFs, 1e-10 relative) --
def test_pinocchio_matches_analytic(thesis_arm, states):
    """M, C, C·θ̇ (both from RNEA and from C) and G equal the analytic model to 1e-10."""
    robot, p = thesis_arm
    dyn = Dynamics(robot)
    q, v = states.q, states.v
    c_an = analytic.coriolis_matrix(q, v, p)
    rel_close(dyn.mass_matrix(q), analytic.mass_matrix(q, p))
    rel_close(dyn.coriolis_matrix(q, v), c_an)
    rel_close(dyn.gravity(q), analytic.gravity(q, p))
    g = dyn.gravity(q)
    rel_close(dyn.rnea(q, v, np.zeros_like(v)) - g, mv(c_an, v))
    rel_close(dyn.coriolis_times(q, v, v), mv(c_an, v))


def test_aba_matches_analytic_forward_dynamics(thesis_arm, states):
    """ABA equals M⁻¹(τ − Cθ̇ − G) of the closed forms (random states are far from singular)."""
    robot, p = thesis_arm
    q, v, tau = states.q, states.v, states.tau
    rel_close(Dynamics(robot).aba(q, v, tau), analytic.forward_dynamics(q, v, tau, p))


def test_rnea_inverts_aba(thesis_arm, states):
    """rnea(q, v, aba(q, v, τ)) = τ."""
    dyn = Dynamics(thesis_arm.robot)
    q, v, tau = states.q, states.v, states.tau
    rel_close(dyn.rnea(q, v, dyn.aba(q, v, tau)), tau)


def test_gravity_is_gradient_of_pinocchio_potential_energy(thesis_arm, states):
    """G = ∂PE/∂q with PE from pin.computePotentialEnergy, finite differences."""
    robot = thesis_arm.robot
    data = robot.model.createData()
    q = states.q[:200]

    def pe(x: np.ndarray) -> float:
        return float(pin.computePotentialEnergy(robot.model, data, x))

    grad = np.array([[(pe(qb + e) - pe(qb - e)) / 2e-6 for e in 1e-6 * np.eye(3)] for qb in q])
    rel_close(Dynamics(robot).gravity(q), grad, rtol=1e-7)


# -- structural properties --------------------------------------------------------------
def test_mass_matrix_symmetric_positive_definite(thesis_arm, states):
    """M is symmetric and its Cholesky factorisation exists on 1000 random states."""
    m = Dynamics(thesis_arm.robot).mass_matrix(states.q)
    np.testing.assert_array_equal(m, m.transpose(0, 2, 1))
    assert np.linalg.eigvalsh(m)[:, 0].min() > 0
    np.linalg.cholesky(m)


def test_mass_matrix_from_rnea_columns_is_symmetric(thesis_arm, states):
    """M e_i = rnea(q, 0, e_i) − G builds M without symmetrising: it is symmetric and = CRBA."""
    dyn = Dynamics(thesis_arm.robot)
    q = states.q[:300]
    g = dyn.gravity(q)
    cols = [dyn.rnea(q, np.zeros_like(q), np.tile(e, (len(q), 1))) - g for e in np.eye(3)]
    m = np.stack(cols, axis=2)  # m[b, :, i] = M e_i
    rel_close(m, m.transpose(0, 2, 1))
    rel_close(dyn.mass_matrix(q), m)


def test_mdot_minus_2c_is_skew(thesis_arm, states):
    """Ṁ − 2C is skew-symmetric (Ṁ by finite differences of CRBA along v)."""
    dyn = Dynamics(thesis_arm.robot)
    q, v = states.q, states.v
    n = mdot_fd(dyn, q, v) - 2 * dyn.coriolis_matrix(q, v)
    rel_close(n + n.transpose(0, 2, 1), np.zeros_like(n), rtol=1e-8)


def test_mdot_minus_2c_is_skew_on_erd_arms(erd_robot):
    """The same property on UR5 and Panda (no closed form)."""
    dyn = Dynamics(erd_robot)
    q, v, _ = random_states(erd_robot, 300, seed=3)
    n = mdot_fd(dyn, q, v) - 2 * dyn.coriolis_matrix(q, v)
    rel_close(n + n.transpose(0, 2, 1), np.zeros_like(n), rtol=1e-8)
    m = dyn.mass_matrix(q)
    assert np.linalg.eigvalsh(m)[:, 0].min() > 0


def test_polarisation_matches_coriolis_matrix(thesis_arm, states):
    """Dynamics.coriolis_times: [h(q, v+w) − h(q, v−w)]/4 = computeCoriolisMatrix(q, v) · w."""
    dyn = Dynamics(thesis_arm.robot)
    q, v, w = states.q, states.v, states.w
    rel_close(dyn.coriolis_times(q, v, w), mv(dyn.coriolis_matrix(q, v), w))


def test_polarisation_on_erd_arms(erd_robot):
    """The polarisation identity on UR5 and Panda."""
    dyn = Dynamics(erd_robot)
    q, v, w = random_states(erd_robot, 500, seed=4)
    rel_close(dyn.coriolis_times(q, v, w), mv(dyn.coriolis_matrix(q, v), w))


# -- batching ---------------------------------------------------------------------------
def per_state(dyn: Dynamics, q: np.ndarray, v: np.ndarray, x: np.ndarray) -> dict[str, np.ndarray]:
    """Reference results from Pinocchio's serial functions, one state at a time."""
    model, data = dyn.model, dyn.model.createData()
    return {
        "aba": np.array([pin.aba(model, data, *s) for s in zip(q, v, x, strict=True)]),
        "rnea": np.array([pin.rnea(model, data, *s) for s in zip(q, v, x, strict=True)]),
        "gravity": np.array([pin.computeGeneralizedGravity(model, data, qb) for qb in q]),
        "coriolis": np.array(
            [
                pin.computeCoriolisMatrix(model, data, qb, vb) @ xb
                for qb, vb, xb in zip(q, v, x, strict=True)
            ]
        ),
    }


@pytest.mark.parametrize("batch", [1, 3, 6, 7, 50])
@pytest.mark.parametrize("name", ["arm3dof", "ur5"])
def test_batch_equals_single_calls(name, batch):
    """A batch gives the same as one call per state, including B == nq (3 for the arm, 6 for
    the UR5), where a (B, nq) array handed to Pinocchio untransposed would be silently wrong."""
    robot = load_robot(name)
    dyn = Dynamics(robot)
    q, v, x = random_states(robot, batch, seed=batch)
    ref = per_state(dyn, q, v, x)
    got = {
        "aba": dyn.aba(q, v, x),
        "rnea": dyn.rnea(q, v, x),
        "gravity": dyn.gravity(q),
        "coriolis": dyn.coriolis_times(q, v, x),
    }
    for key, value in got.items():
        assert value.shape == (batch, robot.nv), key
        rel_close(value, ref[key], rtol=1e-12)
    for b in range(batch):  # each row equals the batch-of-one call
        rel_close(dyn.aba(q[b], v[b], x[b])[0], got["aba"][b], rtol=1e-14)
        rel_close(dyn.mass_matrix(q[b])[0], pin.crba(robot.model, robot.model.createData(), q[b]))


def test_batch_of_one_shapes():
    """B = 1: a (n,) or (1, n) input gives a (1, n) output (not Pinocchio's (n,))."""
    robot = load_robot("arm3dof")
    dyn = Dynamics(robot)
    q, v, tau = np.array([0.1, 0.7, -0.4]), np.array([0.5, -1.0, 2.0]), np.array([1.0, 2.0, 3.0])
    for args in [(q, v, tau), (q[None], v[None], tau[None])]:
        assert dyn.aba(*args).shape == (1, 3)
        assert dyn.rnea(*args).shape == (1, 3)
        assert dyn.coriolis_times(*args).shape == (1, 3)
    assert dyn.gravity(q).shape == (1, 3)
    assert dyn.mass_matrix(q).shape == (1, 3, 3)
    assert dyn.coriolis_matrix(q, v).shape == (1, 3, 3)
    data = robot.model.createData()
    rel_close(dyn.aba(q, v, tau)[0], pin.aba(robot.model, data, q, v, tau), rtol=1e-14)


def test_two_threads_equal_one():
    """abaInParallel with two threads gives the same as one."""
    robot = load_robot("arm3dof")
    q, v, tau = random_states(robot, 64, seed=8)
    np.testing.assert_array_equal(
        Dynamics(robot, threads=2).aba(q, v, tau), Dynamics(robot, threads=1).aba(q, v, tau)
    )


def test_out_argument_and_errors():
    """``out=`` is filled in place; wrong shapes and thread counts are refused."""
    robot = load_robot("arm3dof")
    dyn = Dynamics(robot)
    q, v, tau = random_states(robot, 5, seed=9)
    out = np.empty((5, 3))
    assert dyn.aba(q, v, tau, out=out) is out
    rel_close(out, dyn.aba(q, v, tau), rtol=0)
    with pytest.raises(ValueError, match="out"):
        dyn.aba(q, v, tau, out=np.empty((3, 5)))
    with pytest.raises(ValueError, match="shape"):
        dyn.aba(q[:, :2], v, tau)
    with pytest.raises(ValueError, match="threads"):
        Dynamics(robot, threads=0)


# -- property test over states ----------------------------------------------------------
angles = arrays(np.float64, 3, elements=st.floats(-7.0, 7.0, allow_nan=False))
speeds = arrays(np.float64, 3, elements=st.floats(-5.0, 5.0, allow_nan=False))


@settings(max_examples=60, deadline=None)
@given(q=angles, v=speeds, w=speeds)
def test_property_dynamics_identities(thesis_arm, q, v, w):
    """For any state: Pinocchio = closed forms, M is positive semi-definite (definite unless the
    arm is vertical), Ṁ − 2C is skew, and the polarisation identity holds."""
    robot, p = thesis_arm
    dyn = Dynamics(robot)
    m, c = dyn.mass_matrix(q)[0], dyn.coriolis_matrix(q, v)[0]
    rel_close(m, analytic.mass_matrix(q, p)[0])
    rel_close(c, analytic.coriolis_matrix(q, v, p)[0])
    rel_close(dyn.gravity(q)[0], analytic.gravity(q, p)[0])
    rel_close(dyn.coriolis_times(q, v, w)[0], c @ w)
    eig = np.linalg.eigvalsh(m)
    assert eig[0] >= -1e-12 * eig[-1]
    n = mdot_fd(dyn, q[None], v[None])[0] - 2 * c
    rel_close(n + n.T, np.zeros((3, 3)), rtol=1e-8)
