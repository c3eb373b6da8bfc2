"""Least-squares estimates of an arm's parameters from torque data.

* :func:`least_squares_fit`: the base parameters β (and friction) by ordinary least
  squares, then weighted least squares with each joint's rows weighted by the inverse of
  its residual standard deviation (Gautier & Poignet, "Extended Kalman filtering and
  weighted least squares dynamic identification of robot", Control Engineering Practice
  2001), with the parameters' standard deviations ``σ_β = sqrt(diag((W̃ᵀW̃)⁻¹))`` of the
  weighted problem.
* :func:`consistent_fit`: the full parameter vector with every body a realisable rigid
  body: mass > 0 and pseudo-inertia ``J = [[Σ, h], [hᵀ, m]]`` (Σ = ½ tr(I)·1 − I the
  second moment of the mass, h = m·c) positive definite (Wensing, Kim & Slotine, IEEE RA-L
  2018). Each body is written through its log-Cholesky parameters (Rucker & Wensing,
  IEEE RA-L 2022): ``J = U Uᵀ``, ``U = e^α [[e^d1, s12, s13, t1], [0, e^d2, s23, t2],
  [0, 0, e^d3, t3], [0, 0, 0, 1]]``, which is positive definite for every real
  (α, d, s, t); the weighted torque residual is minimised over them by
  ``scipy.optimize.least_squares`` from the nominal model.

  The data determine only the base parameters; the other directions of the full vector
  (a mass on a joint's axis, the split of a regrouped inertia between two links) get a
  small prior toward the nominal model in the log-Cholesky coordinates, the residual
  ``sqrt(ε·N)·(θ − θ_nom)`` for N fitted torque samples (each weighted to unit variance)
  and ``ε =`` :data:`PRIOR_WEIGHT` (lengths in metres): a pull of a small fraction of a sample's
  weight per coordinate (ε = 10⁻⁴), negligible where the data speak, decisive where they are silent
  (a geometric prior in the spirit of Lee, Wensing & Park, IEEE Trans. Robotics 2020). A
  point mass (the thesis arm's links) starts as a small sphere (:func:`regularised`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..exceptions import ConfigError

__all__ = [
    "PRIOR_WEIGHT",
    "ConsistentFit",
    "LeastSquaresFit",
    "consistent_fit",
    "from_log_cholesky",
    "least_squares_fit",
    "pseudo_inertia",
    "to_log_cholesky",
]

#: Relative weight ε of the prior toward the nominal model in :func:`consistent_fit`.
PRIOR_WEIGHT = 1e-4
#: Bounds on α: e^{2α} is the mass [kg], here 10⁻⁹ to 10⁸ kg.
ALPHA_BOUNDS = (0.5 * np.log(1e-9), 0.5 * np.log(1e8))
#: Bounds on d1..d3: e^{d} [m] is (up to the off-diagonal terms) the body's spread along an
#: axis, here 0.1 mm to 20 km, so a point mass is fitted as a 0.1 mm body and the
#: pseudo-inertia stays numerically positive definite.
D_BOUNDS = (np.log(1e-4), np.log(2e4))


@dataclass(frozen=True)
class LeastSquaresFit:
    """Base parameters and friction fitted to the data.

    Attributes:
        ols: ordinary least-squares estimate (r,); wls: weighted estimate (r,);
        std: standard deviations of ``wls`` (r,); sigma: residual standard deviation per
        joint [N·m] (n,) (the weights); predicted: the torques the WLS estimate predicts
        (T, n).
    """

    ols: np.ndarray
    wls: np.ndarray
    std: np.ndarray
    sigma: np.ndarray
    predicted: np.ndarray


def _rows(tau: np.ndarray, keep: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
    """The kept rows (flat mask) and each row's joint, for torques (T, n)."""
    T, n = tau.shape
    mask = np.ones(T * n, dtype=bool) if keep is None else np.asarray(keep, bool).reshape(-1)
    return mask, np.tile(np.arange(n), T)[mask]


def least_squares_fit(W_base: np.ndarray, tau: np.ndarray,
                      keep: np.ndarray | None = None) -> LeastSquaresFit:
    """OLS then WLS of ``tau`` (T, n) on the base regressor (T·n, r) (rows joint-major
    within a sample, as :func:`~arm3dof.identify.regressor.stacked_regressor`), on the rows
    where ``keep`` (T, n) is True (default all)."""
    T, n = tau.shape
    mask, joint = _rows(tau, keep)
    A, y = W_base[mask], tau.reshape(-1)[mask]
    r = W_base.shape[1]
    ols = np.linalg.lstsq(A, y, rcond=None)[0]
    res = y - A @ ols
    count = np.bincount(joint, minlength=n).astype(float)
    dof = np.maximum(count - r / n, 1.0)
    sigma = np.sqrt(np.bincount(joint, weights=res**2, minlength=n) / dof)
    sigma = np.maximum(sigma, 1e-9 * max(float(np.abs(tau).max()), 1e-300))
    w = 1.0 / sigma[joint]
    Q, R = np.linalg.qr(A * w[:, None])
    wls = np.linalg.solve(R, Q.T @ (y * w))
    Rinv = np.linalg.inv(R)
    std = np.sqrt(np.sum(Rinv**2, axis=1))
    return LeastSquaresFit(ols, wls, std, sigma, (W_base @ wls).reshape(T, n))


def pseudo_inertia(pi: np.ndarray) -> np.ndarray:
    """The 4×4 pseudo-inertia of a body's ten parameters (m, h, I at the frame origin)."""
    m, h = pi[0], pi[1:4]
    Ixx, Ixy, Iyy, Ixz, Iyz, Izz = pi[4:10]
    inertia = np.array([[Ixx, Ixy, Ixz], [Ixy, Iyy, Iyz], [Ixz, Iyz, Izz]])
    J = np.zeros((4, 4))
    J[:3, :3] = 0.5 * np.trace(inertia) * np.eye(3) - inertia
    J[:3, 3] = J[3, :3] = h
    J[3, 3] = m
    return J


def _params_of(J: np.ndarray) -> np.ndarray:
    """Inverse of :func:`pseudo_inertia` (linear), for one (4, 4) or stacked (…, 4, 4)."""
    sigma = J[..., :3, :3]
    inertia = np.trace(sigma, axis1=-2, axis2=-1)[..., None, None] * np.eye(3) - sigma
    return np.stack([J[..., 3, 3], J[..., 0, 3], J[..., 1, 3], J[..., 2, 3],
                     inertia[..., 0, 0], inertia[..., 0, 1], inertia[..., 1, 1],
                     inertia[..., 0, 2], inertia[..., 1, 2], inertia[..., 2, 2]], axis=-1)


#: Positions in U of the log-Cholesky parameters (α, d1, d2, d3, s12, s23, s13, t1, t2, t3).
_OFF = ((0, 1), (1, 2), (0, 2), (0, 3), (1, 3), (2, 3))


def _u_of(theta: np.ndarray) -> np.ndarray:
    U = np.zeros((4, 4))
    U[0, 0], U[1, 1], U[2, 2] = np.exp(theta[1:4])
    for k, (i, j) in enumerate(_OFF):
        U[i, j] = theta[4 + k]
    U[3, 3] = 1.0
    return np.exp(theta[0]) * U


def from_log_cholesky(theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A body's ten parameters (10,) from its log-Cholesky parameters (10,), and their
    Jacobian (10, 10)."""
    U = _u_of(theta)
    dU = np.zeros((10, 4, 4))
    dU[0] = U
    e = np.exp(theta[0])
    for i in range(3):
        dU[1 + i, i, i] = U[i, i]
    for k, (i, j) in enumerate(_OFF):
        dU[4 + k, i, j] = e
    dJ = dU @ U.T
    dJ = dJ + np.swapaxes(dJ, 1, 2)
    return _params_of(U @ U.T), _params_of(dJ).T


def to_log_cholesky(pi: np.ndarray) -> np.ndarray:
    """The log-Cholesky parameters (10,) of a body with a positive-definite pseudo-inertia.

    Raises:
        ConfigError: the body is not realisable (pseudo-inertia not positive definite).
    """
    P = np.eye(4)[::-1]
    try:
        L = np.linalg.cholesky(P @ pseudo_inertia(pi) @ P)
    except np.linalg.LinAlgError:
        raise ConfigError("a body's pseudo-inertia is not positive definite (not a "
                          "realisable rigid body)") from None
    U = P @ L @ P
    alpha = np.log(U[3, 3])
    V = U / U[3, 3]
    return np.array([alpha, *np.log(np.diag(V)[:3]), *(V[i, j] for i, j in _OFF)])


def regularised(pi: np.ndarray, length: float = 0.01) -> np.ndarray:
    """A body's parameters with a small sphere's inertia added where needed so that its
    pseudo-inertia is positive definite: a point mass gets the rotational inertia of a
    solid sphere of radius ``length`` [m] of its mass (a massless body: 10⁻⁶ kg)."""
    out = np.array(pi, dtype=float)
    if out[0] <= 1e-6:
        out[:4] = [1e-6, 0.0, 0.0, 0.0]
    for _ in range(60):
        if np.linalg.eigvalsh(pseudo_inertia(out))[0] > 1e-12 * max(out[0], 1.0):
            return out
        extra = 0.4 * out[0] * length**2
        out[[4, 6, 9]] += extra  # Ixx, Iyy, Izz
        length *= 2.0
    raise ConfigError("cannot make the nominal body realisable")


@dataclass(frozen=True)
class ConsistentFit:
    """A physically consistent estimate: ``pi`` (p,) (ten per body, then friction),
    ``theta`` the bodies' log-Cholesky parameters (nb, 10), ``cost`` the final cost."""

    pi: np.ndarray
    theta: np.ndarray
    cost: float
    iterations: int


def consistent_fit(W: np.ndarray, tau: np.ndarray, sigma: np.ndarray, nominal: np.ndarray,
                   nb: int, *, keep: np.ndarray | None = None,
                   max_iterations: int = 100) -> ConsistentFit:
    """Fit every body realisable (see the module docstring).

    Args:
        W: the full stacked regressor (T·n, 10·nb + 2·n); tau: torques (T, n).
        sigma: per-joint residual standard deviations (the weights) [N·m] (n,).
        nominal: the nominal parameter vector (p,) (the start and the prior).
        nb: number of bodies.
        keep: (T, n) rows to fit (default all).
    """
    from scipy.optimize import least_squares

    mask, joint = _rows(tau, keep)
    w = 1.0 / sigma[joint]
    Ww = W[mask] * w[:, None]
    Q, R = np.linalg.qr(Ww)
    z = Q.T @ (tau.reshape(-1)[mask] * w)
    p = W.shape[1]
    prior = float(np.sqrt(PRIOR_WEIGHT * mask.sum()))
    bodies = [regularised(nominal[10 * b: 10 * b + 10]) for b in range(nb)]
    x0 = np.concatenate([*(to_log_cholesky(bb) for bb in bodies), nominal[10 * nb:]])
    inert = slice(0, 10 * nb)
    theta0 = x0[inert].copy()

    def unpack(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        pi = np.empty(p)
        jac = np.zeros((p, p))
        for b in range(nb):
            sl = slice(10 * b, 10 * b + 10)
            pi[sl], jac[sl, sl] = from_log_cholesky(x[sl])
        pi[10 * nb:] = x[10 * nb:]
        jac[10 * nb:, 10 * nb:] = np.eye(p - 10 * nb)
        return pi, jac

    def fun(x: np.ndarray) -> np.ndarray:
        pi, _ = unpack(x)
        return np.concatenate([R @ pi - z, prior * (x[inert] - theta0)])

    def jac(x: np.ndarray) -> np.ndarray:
        _, d = unpack(x)
        return np.vstack([R @ d, prior * np.eye(p)[inert]])

    lower = np.full(p, -np.inf)
    upper = np.full(p, np.inf)
    for b in range(nb):
        lower[10 * b], upper[10 * b] = ALPHA_BOUNDS
        lower[10 * b + 1: 10 * b + 4], upper[10 * b + 1: 10 * b + 4] = D_BOUNDS
    x0 = np.clip(x0, lower + 1e-9, upper - 1e-9)
    sol = least_squares(fun, x0, jac=jac, method="trf", x_scale="jac", bounds=(lower, upper),
                        max_nfev=max_iterations, xtol=1e-12, ftol=1e-12, gtol=1e-12)
    pi, _ = unpack(sol.x)
    return ConsistentFit(pi, sol.x[inert].reshape(nb, 10), float(sol.cost), int(sol.nfev))
