"""The closed-form model (thesis.analytic) against docs/model.md, and its own identities."""

from __future__ import annotations

import numpy as np
import pytest

from arm3dof.thesis import analytic
from arm3dof.thesis.analytic import ArmParams

P = ArmParams.point_mass()
BOTH = [ArmParams.point_mass(), ArmParams.rods()]
IDS = ["point_mass", "rods"]


def rel_close(actual: np.ndarray, desired: np.ndarray, rtol: float = 1e-12) -> None:
    """``max|actual − desired| <= rtol · max(1, max|desired|)``."""
    np.testing.assert_allclose(actual, desired, rtol=0, atol=rtol * max(1.0, np.abs(desired).max()))


def potential_energy(q: np.ndarray, p: ArmParams) -> np.ndarray:
    """docs/model.md: ``PE = m2 g (l1 + r2 S2) + m3 g (l1 + l2 S2 + r3 S23)`` [J], (B,)."""
    s2, s23 = np.sin(q[:, 1]), np.sin(q[:, 1] + q[:, 2])
    return p.m2 * p.g * (p.l1 + p.r2 * s2) + p.m3 * p.g * (p.l1 + p.l2 * s2 + p.r3 * s23)


def grad_fd(f, q: np.ndarray, h: float = 1e-5) -> np.ndarray:
    """Central-difference gradient of a batched scalar function, (B, 3)."""
    out = np.empty_like(q)
    for k in range(q.shape[1]):
        e = np.zeros(q.shape[1])
        e[k] = h
        out[:, k] = (f(q + e) - f(q - e)) / (2 * h)
    return out


def test_mass_matrix_is_spec_3_54(states):
    """M equals the entries of docs/model.md (3.54) written out literally, on 1000 states."""
    q = states.q
    m2, m3, l2, l3 = P.m2, P.m3, P.l2, P.l3
    c2, c3, c23 = np.cos(q[:, 1]), np.cos(q[:, 2]), np.cos(q[:, 1] + q[:, 2])
    want = np.zeros((len(q), 3, 3))
    want[:, 0, 0] = m3 * l3**2 * c23**2 + 2 * m3 * l2 * l3 * c2 * c23 + (m2 + m3) * l2**2 * c2**2
    want[:, 1, 1] = (m2 + m3) * l2**2 + 2 * m3 * l2 * l3 * c3 + m3 * l3**2
    want[:, 1, 2] = want[:, 2, 1] = m3 * l3**2 + m3 * l2 * l3 * c3
    want[:, 2, 2] = m3 * l3**2
    rel_close(analytic.mass_matrix(q, P), want)


def test_coriolis_is_the_appendix_matrix(states):
    """C equals the appendix code's matrix c11..c33 of docs/model.md, on 1000 states."""
    q, v = states.q, states.v
    m2, m3, l2, l3 = P.m2, P.m3, P.l2, P.l3
    s2, c2, s3 = np.sin(q[:, 1]), np.cos(q[:, 1]), np.sin(q[:, 2])
    s23, c23 = np.sin(q[:, 1] + q[:, 2]), np.cos(q[:, 1] + q[:, 2])
    d1, d2, d3 = v[:, 0], v[:, 1], v[:, 2]
    want = np.zeros((len(q), 3, 3))
    want[:, 0, 0] = (
        -m3 * l3**2 * c23 * s23 * (d2 + d3)
        - (m2 + m3) * l2**2 * c2 * s2 * d2
        - m3 * l2 * l3 * (s2 * c23 * d2 + c2 * s23 * (d2 + d3))
    )
    want[:, 0, 1] = (
        -(
            m3 * l3**2 * s23 * c23
            + m3 * l2 * l3 * s2 * c23
            + (m2 + m3) * l2**2 * s2 * c2
            + m3 * l2 * l3 * c2 * s23
        )
        * d1
    )
    want[:, 0, 2] = -(m3 * l3**2 * s23 * c23 + m3 * l2 * l3 * c2 * s23) * d1
    want[:, 1, 0] = -want[:, 0, 1]
    want[:, 1, 1] = -m3 * l2 * l3 * s3 * d3
    want[:, 1, 2] = -m3 * l2 * l3 * s3 * (d2 + d3)
    want[:, 2, 0] = -want[:, 0, 2]
    want[:, 2, 1] = m3 * l2 * l3 * s3 * d2
    rel_close(analytic.coriolis_matrix(q, v, P), want)


def test_gravity_is_spec_formula(states):
    """G = [0, (m2+m3) g l2 C2 + m3 g l3 C23, m3 g l3 C23] (docs/model.md)."""
    q = states.q
    c2, c23 = np.cos(q[:, 1]), np.cos(q[:, 1] + q[:, 2])
    want = np.zeros_like(q)
    want[:, 1] = (P.m2 + P.m3) * P.g * P.l2 * c2 + P.m3 * P.g * P.l3 * c23
    want[:, 2] = P.m3 * P.g * P.l3 * c23
    rel_close(analytic.gravity(q, P), want)


@pytest.mark.parametrize("p", BOTH, ids=IDS)
def test_gravity_is_gradient_of_potential_energy(states, p):
    """G = ∂PE/∂q with PE of docs/model.md (finite differences, 1000 states)."""
    q = states.q
    rel_close(analytic.gravity(q, p), grad_fd(lambda x: potential_energy(x, p), q), rtol=1e-8)


def test_thesis_gravity_as_printed_is_not_the_gradient(states):
    """Erratum §7.2: the printed (3.57) G differs from ∂PE/∂q on generic states, and equals
    the true G only with θ2 measured from the vertical (θ2 + π/2)."""
    q = states.q
    printed = analytic.thesis_gravity_as_printed(q, P)
    true = analytic.gravity(q, P)
    grad = grad_fd(lambda x: potential_energy(x, P), q)
    diff = np.abs(printed - true).max(axis=1)
    assert np.all(diff > 1e-3), "printed G coincides with the gradient somewhere generic"
    assert np.median(diff) > 1.0  # [N·m]: not a rounding difference
    assert np.abs(printed - grad).max() > 10.0
    np.testing.assert_array_equal(printed[:, 0], 0.0)
    rel_close(analytic.gravity(q + [0.0, np.pi / 2, 0.0], P), printed)


@pytest.mark.parametrize("p", BOTH, ids=IDS)
def test_coriolis_is_christoffel_of_mass_matrix(states, p):
    """C_ij = Σ_k ½ (∂M_ij/∂q_k + ∂M_ik/∂q_j − ∂M_jk/∂q_i) v_k, ∂M by finite differences."""
    q, v = states.q[:300], states.v[:300]
    h = 1e-5
    dm = np.empty((len(q), 3, 3, 3))  # dm[b, i, j, k] = ∂M_ij/∂q_k
    for k in range(3):
        e = np.zeros(3)
        e[k] = h
        dm[..., k] = (analytic.mass_matrix(q + e, p) - analytic.mass_matrix(q - e, p)) / (2 * h)
    gamma = 0.5 * (dm + dm.transpose(0, 1, 3, 2) - dm.transpose(0, 3, 2, 1))  # Γ[b, i, j, k]
    want = np.einsum("bijk,bk->bij", gamma, v)
    rel_close(analytic.coriolis_matrix(q, v, p), want, rtol=1e-8)


@pytest.mark.parametrize("p", BOTH, ids=IDS)
def test_mdot_minus_2c_is_skew(states, p):
    """Ṁ − 2C is skew-symmetric, with Ṁ = d/dt M(q + t v) by central differences."""
    q, v = states.q, states.v
    h = 1e-6
    mdot = (analytic.mass_matrix(q + h * v, p) - analytic.mass_matrix(q - h * v, p)) / (2 * h)
    n = mdot - 2 * analytic.coriolis_matrix(q, v, p)
    rel_close(n + n.transpose(0, 2, 1), np.zeros_like(n), rtol=1e-7)
    # and it is not trivially zero: C is not symmetric
    assert np.abs(n).max() > 1.0


@pytest.mark.parametrize("p", BOTH, ids=IDS)
def test_mass_matrix_positive_definite_off_the_vertical(states, p):
    """M is symmetric positive definite on random states (they miss the vertical pose)."""
    m = analytic.mass_matrix(states.q, p)
    np.testing.assert_array_equal(m, m.transpose(0, 2, 1))
    assert np.linalg.eigvalsh(m)[:, 0].min() > 0


@pytest.mark.parametrize("p", BOTH, ids=IDS)
def test_mass_matrix_singular_when_vertical(p):
    """m11 = 0 when the arm stands vertical (θ2 = π/2, θ3 = 0): nothing turns about joint 1."""
    m = analytic.mass_matrix(np.array([0.7, np.pi / 2, 0.0]), p)
    assert abs(m[0, 0, 0]) < 1e-30
    assert np.linalg.eigvalsh(m[0])[1] > 0.01  # the other two directions keep their inertia


@pytest.mark.parametrize("p", BOTH, ids=IDS)
def test_forward_dynamics_solves_equation_of_motion(states, p):
    """M a + C v + G = τ with a = forward_dynamics(q, v, τ)."""
    q, v, tau = states.q, states.v, states.tau
    a = analytic.forward_dynamics(q, v, tau, p)
    lhs = (
        np.einsum("bij,bj->bi", analytic.mass_matrix(q, p), a)
        + np.einsum("bij,bj->bi", analytic.coriolis_matrix(q, v, p), v)
        + analytic.gravity(q, p)
    )
    rel_close(lhs, tau, rtol=1e-9)


def test_rods_parameters():
    """Uniform rods: centre of mass mid-link, I = m l²/12; point masses at the link tips."""
    r = ArmParams.rods()
    assert (r.r2, r.r3) == (0.25, 0.1)
    assert r.i2 == pytest.approx(5.0 * 0.5**2 / 12) and r.i3 == pytest.approx(5.0 * 0.2**2 / 12)
    assert (P.r2, P.r3, P.i2, P.i3) == (P.l2, P.l3, 0.0, 0.0)


def test_single_state_and_shape_errors():
    """A (3,) state gives a batch of one; other shapes are refused."""
    q = np.array([0.1, 0.2, 0.3])
    assert analytic.mass_matrix(q).shape == (1, 3, 3)
    assert analytic.coriolis_matrix(q, q).shape == (1, 3, 3)
    assert analytic.gravity(q).shape == (1, 3)
    assert analytic.forward_dynamics(q, q, q).shape == (1, 3)
    with pytest.raises(ValueError, match="shape"):
        analytic.mass_matrix(np.zeros((2, 4)))
