"""Closed-form dynamics of the thesis arm (``docs/model.md``), the cross-check for Pinocchio.

The model is general enough for both bundled URDFs: link ``i`` (2, 3) has its mass ``m_i``
at distance ``r_i`` along the link and a rotational inertia ``I_i`` about the two axes normal
to the link (none about the link's own axis); link 1 turns about its own axis and adds
nothing. With ``α = m2 r2² + I2 + m3 l2²``, ``β = m3 l2 r3``, ``γ = m3 r3² + I3``::

    m11 = α C2² + 2 β C2 C23 + γ C23²          m22 = α + γ + 2 β C3
    m23 = γ + β C3                             m33 = γ,  m12 = m13 = 0

The point-mass model of the thesis's (3.54) is ``r2 = l2, r3 = l3, I2 = I3 = 0``; the
uniform rods are ``r = l/2, I = m l²/12``. ``C`` is the Christoffel matrix of this ``M``
(the appendix code's, ``docs/model.md``) and ``G`` the gradient of the potential energy.

All functions are batched: ``q``, ``v`` of shape (B, 3) or (3,); results (B, 3) or (B, 3, 3).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = [
    "THESIS_ARM",
    "ArmParams",
    "coriolis_matrix",
    "forward_dynamics",
    "gravity",
    "mass_matrix",
    "thesis_gravity_as_printed",
]


@dataclass(frozen=True)
class ArmParams:
    """Parameters of the thesis arm (Table 3.2) [m, kg, m/s², kg·m²]."""

    l1: float = 0.3
    l2: float = 0.5
    l3: float = 0.2
    m1: float = 5.0
    m2: float = 5.0
    m3: float = 5.0
    g: float = 9.81
    r2: float = 0.5  # centre of mass of link 2 from joint 2 [m]
    r3: float = 0.2  # centre of mass of link 3 from joint 3 [m]
    i2: float = 0.0  # inertia of link 2 about the axes normal to it, at its centre [kg·m²]
    i3: float = 0.0  # inertia of link 3 about the axes normal to it, at its centre [kg·m²]

    @classmethod
    def point_mass(cls) -> ArmParams:
        """The mass model the thesis's equations use (bundled ``arm3dof``)."""
        return cls()

    @classmethod
    def rods(cls) -> ArmParams:
        """Uniform rods: mid-link centre of mass, ``I = m l²/12`` (``arm3dof-rods``)."""
        p = cls()
        return cls(
            r2=p.l2 / 2, r3=p.l3 / 2, i2=p.m2 * p.l2**2 / 12, i3=p.m3 * p.l3**2 / 12
        )

    @property
    def alpha(self) -> float:
        return self.m2 * self.r2**2 + self.i2 + self.m3 * self.l2**2

    @property
    def beta(self) -> float:
        return self.m3 * self.l2 * self.r3

    @property
    def gamma(self) -> float:
        return self.m3 * self.r3**2 + self.i3


#: Table 3.2's arm with the point-mass model.
THESIS_ARM = ArmParams()


def _batch(x: np.ndarray) -> np.ndarray:
    x = np.asarray(x, dtype=float)
    x = x[None, :] if x.ndim == 1 else x
    if x.ndim != 2 or x.shape[1] != 3:
        raise ValueError(f"expected shape (B, 3) or (3,), got {x.shape}")
    return x


def mass_matrix(q: np.ndarray, p: ArmParams = THESIS_ARM) -> np.ndarray:
    """Inertia matrix ``M(q)`` [kg·m²], shape (B, 3, 3)."""
    q = _batch(q)
    c2, c3, c23 = np.cos(q[:, 1]), np.cos(q[:, 2]), np.cos(q[:, 1] + q[:, 2])
    a, b, g = p.alpha, p.beta, p.gamma
    m = np.zeros((q.shape[0], 3, 3))
    m[:, 0, 0] = a * c2**2 + 2 * b * c2 * c23 + g * c23**2
    m[:, 1, 1] = a + g + 2 * b * c3
    m[:, 1, 2] = m[:, 2, 1] = g + b * c3
    m[:, 2, 2] = g
    return m


def coriolis_matrix(q: np.ndarray, v: np.ndarray, p: ArmParams = THESIS_ARM) -> np.ndarray:
    """Christoffel Coriolis/centripetal matrix ``C(q, v)`` [N·m·s], shape (B, 3, 3).

    For the point-mass parameters this is the appendix code's matrix (``docs/model.md``).
    """
    q, v = _batch(q), _batch(v)
    s2, c2 = np.sin(q[:, 1]), np.cos(q[:, 1])
    s3 = np.sin(q[:, 2])
    s23, c23 = np.sin(q[:, 1] + q[:, 2]), np.cos(q[:, 1] + q[:, 2])
    a, b, g = p.alpha, p.beta, p.gamma
    # d2 = ½ ∂m11/∂θ2, d3 = ½ ∂m11/∂θ3
    d2 = -(a * c2 * s2 + b * (s2 * c23 + c2 * s23) + g * c23 * s23)
    d3 = -(b * c2 * s23 + g * c23 * s23)
    w1, w2, w3 = v[:, 0], v[:, 1], v[:, 2]
    c = np.zeros((q.shape[0], 3, 3))
    c[:, 0, 0] = d2 * w2 + d3 * w3
    c[:, 0, 1] = d2 * w1
    c[:, 0, 2] = d3 * w1
    c[:, 1, 0] = -d2 * w1
    c[:, 1, 1] = -b * s3 * w3
    c[:, 1, 2] = -b * s3 * (w2 + w3)
    c[:, 2, 0] = -d3 * w1
    c[:, 2, 1] = b * s3 * w2
    return c


def gravity(q: np.ndarray, p: ArmParams = THESIS_ARM) -> np.ndarray:
    """Gravity torque ``G(q)`` [N·m], the gradient of the potential energy, shape (B, 3).

    ``PE = m2 g (l1 + r2 S2) + m3 g (l1 + l2 S2 + r3 S23)``.
    """
    q = _batch(q)
    c2, c23 = np.cos(q[:, 1]), np.cos(q[:, 1] + q[:, 2])
    out = np.zeros_like(q)
    out[:, 1] = p.g * (p.m2 * p.r2 + p.m3 * p.l2) * c2 + p.m3 * p.g * p.r3 * c23
    out[:, 2] = p.m3 * p.g * p.r3 * c23
    return out


def thesis_gravity_as_printed(q: np.ndarray, p: ArmParams = THESIS_ARM) -> np.ndarray:
    """The thesis's (3.57) / appendix ``G``, kept for comparison only (erratum 2 of
    ``docs/model.md``).

    ``G = [0, −m3 g l3 S23 − (m2+m3) g l2 S2, −m3 g l3 S23]``: not the gradient of the
    thesis's own potential energy; it would need θ2 measured from the vertical.
    """
    q = _batch(q)
    s2, s23 = np.sin(q[:, 1]), np.sin(q[:, 1] + q[:, 2])
    out = np.zeros_like(q)
    out[:, 1] = -p.m3 * p.g * p.l3 * s23 - (p.m2 + p.m3) * p.g * p.l2 * s2
    out[:, 2] = -p.m3 * p.g * p.l3 * s23
    return out


def forward_dynamics(
    q: np.ndarray, v: np.ndarray, tau: np.ndarray, p: ArmParams = THESIS_ARM
) -> np.ndarray:
    """``a = M⁻¹ (tau − C v − G)`` [rad/s²], shape (B, 3)."""
    q, v, tau = _batch(q), _batch(v), _batch(tau)
    rhs = tau - np.einsum("bij,bj->bi", coriolis_matrix(q, v, p), v) - gravity(q, p)
    return np.linalg.solve(mass_matrix(q, p), rhs[..., None])[..., 0]
