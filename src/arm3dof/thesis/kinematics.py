"""Kinematics of the thesis arm: DH forward kinematics (3.18–3.22), algebraic inverse (3.24–3.32).

DH table (Table 3.1): link 1 ``a = 0, α = 90°, d = l1``; link 2 ``a = l2``; link 3 ``a = l3``.
θ2 is the elevation of link 2 above the horizontal and θ3 is relative to link 2::

    x = C1 (l2 C2 + l3 C23)    y = S1 (l2 C2 + l3 C23)    z = l1 + l2 S2 + l3 S23
"""

from __future__ import annotations

from typing import Literal

import numpy as np

from ..exceptions import UnreachablePoint
from .analytic import THESIS_ARM, ArmParams

__all__ = ["dh_transform", "forward_kinematics", "inverse_kinematics", "tool_transform"]


def dh_transform(theta: float, d: float, a: float, alpha: float) -> np.ndarray:
    """The standard DH homogeneous transform ``Rz(θ) Tz(d) Tx(a) Rx(α)``, shape (4, 4)."""
    ct, st, ca, sa = np.cos(theta), np.sin(theta), np.cos(alpha), np.sin(alpha)
    return np.array(
        [
            [ct, -st * ca, st * sa, a * ct],
            [st, ct * ca, -ct * sa, a * st],
            [0.0, sa, ca, d],
            [0.0, 0.0, 0.0, 1.0],
        ]
    )


def tool_transform(q: np.ndarray, p: ArmParams = THESIS_ARM) -> np.ndarray:
    """Base-to-tool transform ``T = A1 A2 A3`` from the DH table, shape (4, 4).

    The DH frames put θ2, θ3 about the DH z-axes; the tool point is the origin of frame 3.
    """
    q = np.asarray(q, dtype=float)
    a1 = dh_transform(q[0], p.l1, 0.0, np.pi / 2)
    a2 = dh_transform(q[1], 0.0, p.l2, 0.0)
    a3 = dh_transform(q[2], 0.0, p.l3, 0.0)
    return a1 @ a2 @ a3


def forward_kinematics(q: np.ndarray, p: ArmParams = THESIS_ARM) -> np.ndarray:
    """Tool-point position (3.22) [m], batched: q (B, 3) or (3,) -> (B, 3) or (3,)."""
    q = np.asarray(q, dtype=float)
    one = q.ndim == 1
    q = np.atleast_2d(q)
    reach = p.l2 * np.cos(q[:, 1]) + p.l3 * np.cos(q[:, 1] + q[:, 2])
    out = np.stack(
        [
            np.cos(q[:, 0]) * reach,
            np.sin(q[:, 0]) * reach,
            p.l1 + p.l2 * np.sin(q[:, 1]) + p.l3 * np.sin(q[:, 1] + q[:, 2]),
        ],
        axis=1,
    )
    return out[0] if one else out


def inverse_kinematics(
    point: np.ndarray,
    elbow: Literal["up", "down"] = "up",
    p: ArmParams = THESIS_ARM,
) -> np.ndarray:
    """Joint angles [rad] that put the tool point at ``point`` [m] (3.24–3.32).

    ``θ1 = atan2(y, x)``; with ``r = √(x² + y²)``, ``s = z − l1`` and
    ``D = (r² + s² − l2² − l3²) / (2 l2 l3)``: ``θ3 = atan2(∓√(1 − D²), D)``,
    ``θ2 = atan2(s, r) − atan2(l3 S3, l2 + l3 C3)``.

    Args:
        point: (x, y, z) of the tool point [m].
        elbow: ``"up"`` (elbow above the shoulder–tool line, θ3 ≤ 0) or ``"down"`` (θ3 ≥ 0).

    Raises:
        UnreachablePoint: the point is farther than ``l2 + l3`` or nearer than
            ``|l2 − l3|`` from the shoulder.
    """
    x, y, z = (float(c) for c in np.asarray(point, dtype=float).reshape(3))
    if elbow not in ("up", "down"):
        raise ValueError(f"elbow must be 'up' or 'down', got {elbow!r}")
    r, s = np.hypot(x, y), z - p.l1
    d = (r**2 + s**2 - p.l2**2 - p.l3**2) / (2 * p.l2 * p.l3)
    if not -1.0 - 1e-12 <= d <= 1.0 + 1e-12:
        dist = float(np.hypot(r, s))
        raise UnreachablePoint(
            f"point {(x, y, z)} is {dist:.4f} m from the shoulder; reachable distances are "
            f"{abs(p.l2 - p.l3):.4f} m to {p.l2 + p.l3:.4f} m"
        )
    d = float(np.clip(d, -1.0, 1.0))
    sign = -1.0 if elbow == "up" else 1.0
    t3 = np.arctan2(sign * np.sqrt(1.0 - d * d), d)
    t2 = np.arctan2(s, r) - np.arctan2(p.l3 * np.sin(t3), p.l2 + p.l3 * np.cos(t3))
    t1 = np.arctan2(y, x) if r > 0 else 0.0
    return np.array([t1, t2, t3])
