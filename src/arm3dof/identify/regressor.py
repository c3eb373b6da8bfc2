"""The joint-torque regressor and the base parameters of an arm.

The inverse dynamics of a rigid arm with viscous and Coulomb joint friction is linear in
its dynamic parameters (Khalil & Dombre, *Modeling, Identification and Control of
Robots*, 2002):

    τ = Y(q, θ̇, θ̈) π + diag(θ̇) Fv + diag(sgn θ̇) Fs,

with ``Y`` Pinocchio's ``computeJointTorqueRegressor`` (nv × 10·nb for nb moving bodies)
and, per body, ``π_b = (m, m·cx, m·cy, m·cz, Ixx, Ixy, Iyy, Ixz, Iyz, Izz)`` [kg, kg·m,
kg·m²] (rotational inertia about the joint frame's origin, in its axes: Pinocchio's
``Inertia.toDynamicParameters``). The friction columns follow, viscous then Coulomb per
joint. :func:`stacked_regressor` stacks ``Y`` over samples, (T·nv, p) with p = 10·nb + 2·nv
(row ``k·nv + i`` is joint i at sample k).

Not every column is identifiable: some never act (a mass on a joint's axis), others act
only in fixed combinations. :func:`base_parameters` finds a set of *base parameters* by
QR with column pivoting of the regressor on random states (Gautier, "Numerical
calculation of the base inertial parameters of robots", IEEE ICRA 1990): the first r
pivoted columns are independent, the rest are combinations of them, and

    β = π_1 + K π_2,   K = R11⁻¹ R12

reproduces every torque: Y π = Y_1 β. :func:`check_excitation` then checks that the data
excite every base parameter (a trajectory that leaves a joint still does not).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from ..exceptions import ConfigError
from ..robots.robot import Robot

__all__ = [
    "INERTIAL_NAMES",
    "BaseParameters",
    "base_parameters",
    "check_excitation",
    "nominal_parameters",
    "parameter_names",
    "stacked_regressor",
]

#: The ten inertial parameters of a body, in Pinocchio's order.
INERTIAL_NAMES = ("m", "mcx", "mcy", "mcz", "Ixx", "Ixy", "Iyy", "Ixz", "Iyz", "Izz")
#: Relative tolerance on |R_ii| / |R_00| below which a pivoted column counts as dependent.
RANK_TOL = 1e-8
#: Condition number (column-scaled) above which the data are said not to excite a base
#: parameter.
MAX_CONDITION = 1e6


def parameter_names(robot: Robot) -> list[str]:
    """Names of the p columns: ``<joint>.<m|mcx|…|Izz>`` per body, then ``<joint>.fv``,
    ``<joint>.fs`` per joint (the body of joint j is named by the joint)."""
    joints = robot.joint_names
    out = [f"{j}.{p}" for j in joints for p in INERTIAL_NAMES]
    return out + [f"{j}.fv" for j in joints] + [f"{j}.fs" for j in joints]


def nominal_parameters(model: pin.Model, viscous: np.ndarray | None = None,
                       coulomb: np.ndarray | None = None) -> np.ndarray:
    """The model's parameter vector π (p,), friction ``viscous``/``coulomb`` (nv,) or 0."""
    nv = model.nv
    inert = [np.asarray(model.inertias[j].toDynamicParameters()).ravel()
             for j in range(1, model.njoints)]
    fv = np.zeros(nv) if viscous is None else np.broadcast_to(viscous, (nv,))
    fs = np.zeros(nv) if coulomb is None else np.broadcast_to(coulomb, (nv,))
    return np.concatenate([*inert, fv, fs])


def stacked_regressor(model: pin.Model, q: np.ndarray, v: np.ndarray, a: np.ndarray,
                      data: pin.Data | None = None) -> np.ndarray:
    """The regressor stacked over T samples, (T·nv, 10·nb + 2·nv).

    Args:
        model: the Pinocchio model (its inertias play no part).
        q, v, a: positions [rad], speeds [rad/s], accelerations [rad/s²], each (T, nv).
    """
    q, v, a = (np.ascontiguousarray(x, dtype=float) for x in (q, v, a))
    nv = model.nv
    nb = model.njoints - 1
    T = q.shape[0]
    data = data or model.createData()
    out = np.zeros((T, nv, 10 * nb + 2 * nv))
    for k in range(T):
        out[k, :, : 10 * nb] = pin.computeJointTorqueRegressor(model, data, q[k], v[k], a[k])
    idx = np.arange(nv)
    out[:, idx, 10 * nb + idx] = v
    out[:, idx, 10 * nb + nv + idx] = np.sign(v)
    return out.reshape(T * nv, -1)


@dataclass(frozen=True)
class BaseParameters:
    """The base parameters of an arm (Gautier, IEEE ICRA 1990).

    Attributes:
        names: all p parameter names (:func:`parameter_names`).
        independent: indices (r,) of the columns kept (β_i leads with ``names[independent[i]]``).
        dependent: indices (p − r,) of the columns regrouped into them.
        K: (r, p − r): β = π[independent] + K π[dependent].
        unidentifiable: indices of columns that never act (all-zero on every state).
    """

    names: tuple[str, ...]
    independent: np.ndarray
    dependent: np.ndarray
    K: np.ndarray
    unidentifiable: tuple[int, ...]

    @property
    def rank(self) -> int:
        return int(self.independent.size)

    def project(self, pi: np.ndarray) -> np.ndarray:
        """β (r,) of a full parameter vector π (p,)."""
        return pi[self.independent] + self.K @ pi[self.dependent]

    def columns(self, W: np.ndarray) -> np.ndarray:
        """The base regressor: the independent columns of a stacked regressor (·, r)."""
        return W[:, self.independent]

    def expressions(self, digits: int = 6) -> list[str]:
        """Each base parameter as text, e.g. ``joint3.Izz + 0.04·joint3.m``."""
        out = []
        for i, lead in enumerate(self.independent):
            terms = [self.names[lead]]
            for j, col in enumerate(self.dependent):
                k = self.K[i, j]
                if abs(k) > 1e-10:
                    terms.append(f"{'+' if k > 0 else '-'} {abs(k):.{digits}g}·{self.names[col]}")
            out.append(" ".join(terms))
        return out


def _random_states(robot: Robot, count: int, seed: int) -> tuple[np.ndarray, ...]:
    rng = np.random.default_rng(seed)
    lo, hi = robot.lower, robot.upper
    ok = np.isfinite(lo) & np.isfinite(hi) & (hi > lo)
    lo = np.where(ok, np.maximum(lo, -np.pi), -np.pi)
    hi = np.where(ok, np.minimum(hi, np.pi), np.pi)
    hi = np.where(hi > lo, hi, lo + 1e-3)
    q = rng.uniform(lo, hi, size=(count, robot.nv))
    return q, rng.normal(size=(count, robot.nv)), rng.normal(size=(count, robot.nv))


def base_parameters(robot: Robot, *, samples: int = 0, seed: int = 0) -> BaseParameters:
    """The base parameters of ``robot``'s structure, from its regressor on random states.

    Args:
        robot: the arm (only its kinematics matter).
        samples: random states (default: enough for 4 rows per parameter).
        seed: seed of the states.
    """
    import scipy.linalg

    model = robot.model
    p = 10 * (model.njoints - 1) + 2 * model.nv
    count = samples or max(50, 4 * p // model.nv + 1)
    W = stacked_regressor(model, *_random_states(robot, count, seed))
    scale = np.linalg.norm(W, axis=0)
    zero = scale <= 1e-12 * max(scale.max(), 1.0)
    scale[zero] = 1.0
    _, R, piv = scipy.linalg.qr(W / scale, mode="economic", pivoting=True)
    diag = np.abs(np.diag(R))
    r = int(np.sum(diag > RANK_TOL * diag[0]))
    ind, dep = piv[:r], piv[r:]
    K = scipy.linalg.solve_triangular(R[:r, :r], R[:r, r:]) if dep.size else np.zeros((r, 0))
    K = K * scale[dep][None, :] / scale[ind][:, None]  # back to the unscaled columns
    K[np.abs(K) < 1e-10] = 0.0
    order = np.argsort(ind)  # keep the base parameters in column order, for reading
    return BaseParameters(tuple(parameter_names(robot)), ind[order], dep, K[order],
                          tuple(int(i) for i in np.flatnonzero(zero)))


def check_excitation(W_base: np.ndarray, base: BaseParameters,
                     joint_names: list[str]) -> float:
    """The condition number of the column-scaled base regressor; refuses data that do
    not excite some base parameter.

    Raises:
        ConfigError: the base regressor is rank-deficient (or its condition number is above
            :data:`MAX_CONDITION`): names the parameters and joints not identifiable and
            what to change.
    """
    if W_base.shape[0] < 2 * W_base.shape[1]:
        raise ConfigError(f"the data give {W_base.shape[0]} torque samples for "
                          f"{W_base.shape[1]} base parameters; record at least "
                          f"{2 * W_base.shape[1]} (more samples or a longer run)")
    scale = np.linalg.norm(W_base, axis=0)
    dead = scale <= 1e-9 * max(scale.max(), 1e-300)
    cond = np.inf
    if not dead.any():
        s = np.linalg.svd(W_base / scale, compute_uv=False)
        cond = float(s[0] / s[-1]) if s[-1] > 0 else np.inf
    if cond <= MAX_CONDITION:
        return cond
    bad: list[int] = list(np.flatnonzero(dead))
    if not bad:
        import scipy.linalg

        _, R, piv = scipy.linalg.qr(W_base / scale, mode="economic", pivoting=True)
        diag = np.abs(np.diag(R))
        bad = [int(i) for i in piv[diag < diag[0] / MAX_CONDITION]] or [int(piv[-1])]
    names = [base.names[base.independent[i]] for i in bad]
    joints = sorted({n.split(".")[0] for n in names}, key=joint_names.index)
    raise ConfigError(
        f"the data do not excite {len(names)} base parameter(s) ({', '.join(names[:8])}"
        f"{', …' if len(names) > 8 else ''}; condition number {cond:.3g}, at most "
        f"{MAX_CONDITION:.0e}): move joint(s) {', '.join(joints)} through more of their "
        "range with more speed and acceleration (an `arm3dof excite` trajectory does)")
