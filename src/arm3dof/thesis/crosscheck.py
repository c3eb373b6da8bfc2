"""The thesis arm's Pinocchio model against its closed forms: the ``checks`` hook of the
thesis's preset, which :func:`arm3dof.model.checks.cross_check` runs beside the structural
checks.

For the bundled thesis arms (``arm3dof`` → :meth:`ArmParams.point_mass`, ``arm3dof-rods`` →
:meth:`ArmParams.rods`), on the check's states:

* ``M``, ``C``, ``C·v`` (from RNEA, ``rnea(q, v, 0) − G``) and ``G`` equal the closed forms
  of ``docs/model.md`` (:mod:`.analytic`);
* ``ABA`` equals the closed-form forward dynamics ``M⁻¹ (τ − C v − G)`` (numerically
  singular states left out);
* the placement of the tool frame equals the DH forward kinematics
  (:func:`arm3dof.thesis.kinematics.tool_transform`): the positions agree, and the
  orientations differ by the constant rotation ``Rx(−90°)`` between the DH frame 3 (z along
  the joint-3 axis, the URDF's −y) and the URDF's tool frame (axes parallel to link 3's).

The closed form is chosen by the robot's name (a bundled arm's), so the rod URDF loaded
under the point-mass arm's name is compared with the point-mass closed forms, and fails.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pinocchio as pin

from ..model.checks import CheckItem, ClosedFormChecks, Sample, error_item, rel_error, singular_note
from ..model.dynamics import Dynamics
from ..robots.robot import Robot
from . import analytic
from .analytic import ArmParams
from .kinematics import tool_transform

__all__ = ["CLOSED_FORMS", "TOL_ANALYTIC", "TOL_KINEMATICS", "closed_form_checks"]

#: Bundled thesis arms: robot name -> (short name, words, parameters of :mod:`.analytic`).
CLOSED_FORMS: dict[str, tuple[str, str, Callable[[], ArmParams]]] = {
    "arm3dof": ("point_mass", "point masses (docs/model.md)", ArmParams.point_mass),
    "arm3dof-rods": ("rods", "uniform rods", ArmParams.rods),
}

#: Relative tolerance of Pinocchio against the closed forms.
TOL_ANALYTIC = 1e-10
#: Absolute tolerance of the tool placement against the DH kinematics [m] and [-].
TOL_KINEMATICS = 1e-10

#: Fixed rotation from the DH frame 3 to the URDF tool frame: ``R_urdf = R_dh · Rx(−90°)``.
_R_DH_TO_TOOL = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])


def closed_form_checks(robot: Robot, dyn: Dynamics, sample: Sample) -> ClosedFormChecks | None:
    """Pinocchio against the closed forms and the DH kinematics of a bundled thesis arm, or
    None for a robot of another name (module docstring)."""
    if robot.name not in CLOSED_FORMS:
        return None
    model, words, params = CLOSED_FORMS[robot.name]
    return ClosedFormChecks(model, words, tuple(_items(robot, dyn, params(), sample)))


def _items(robot: Robot, dyn: Dynamics, p: ArmParams, sample: Sample) -> list[CheckItem]:
    """Pinocchio against the closed forms and the DH kinematics of a thesis arm."""
    q, v, tau, m, c, g = sample.q, sample.v, sample.tau, sample.m, sample.c, sample.g
    singular = sample.singular
    rel = "relative error"
    c_an = analytic.coriolis_matrix(q, v, p)
    cv = dyn.rnea(q, v, np.zeros_like(v)) - g  # C(q, v) v from RNEA, (B, nv)
    cv_an = np.einsum("bij,bj->bi", c_an, v)
    ok = ~singular
    if ok.any():
        # Rounding in a = M⁻¹(...) grows with cond(M); measured on the point-mass arm it
        # stays below 1e-11 up to the singular threshold cond(M) = 1e10.
        fd_err = rel_error(
            dyn.aba(q[ok], v[ok], tau[ok]), analytic.forward_dynamics(q[ok], v[ok], tau[ok], p)
        )
    else:
        fd_err = float("nan")
    fd_note = "; ".join(filter(None, [f"{rel} [rad/s^2]", singular_note(singular)]))

    t_pin = _tool_placements(robot, q)  # (B, 4, 4)
    t_dh = np.array([tool_transform(qb, p) for qb in q])  # (B, 4, 4)
    pos_err = float(np.abs(t_pin[:, :3, 3] - t_dh[:, :3, 3]).max())
    rot_err = float(np.abs(t_pin[:, :3, :3] - t_dh[:, :3, :3] @ _R_DH_TO_TOOL).max())
    return [
        error_item(
            "M == analytic",
            rel_error(m, analytic.mass_matrix(q, p)),
            TOL_ANALYTIC,
            f"{rel}, CRBA [kg m^2]",
        ),
        error_item(
            "C == analytic",
            rel_error(c, c_an),
            TOL_ANALYTIC,
            f"{rel}, computeCoriolisMatrix [N m s]",
        ),
        error_item(
            "C v == analytic", rel_error(cv, cv_an), TOL_ANALYTIC, f"{rel}, rnea(q,v,0) - G [N m]"
        ),
        error_item("G == analytic", rel_error(g, analytic.gravity(q, p)), TOL_ANALYTIC,
                   f"{rel} [N m]"),
        error_item("ABA == analytic", fd_err, TOL_ANALYTIC, fd_note),
        error_item("tool position == DH", pos_err, TOL_KINEMATICS, "max abs difference [m]"),
        error_item(
            "tool rotation == DH",
            rot_err,
            TOL_KINEMATICS,
            "max abs difference, R_tool = R_dh Rx(-90 deg)",
        ),
    ]


def _tool_placements(robot: Robot, q: np.ndarray) -> np.ndarray:
    """Homogeneous transforms of the tool frame from Pinocchio, (B, 4, 4)."""
    model = robot.model
    data = model.createData()
    fid = model.getFrameId(robot.tool_frame)
    out = np.empty((q.shape[0], 4, 4))
    for b, qb in enumerate(q):
        pin.framesForwardKinematics(model, data, qb)
        out[b] = data.oMf[fid].homogeneous
    return out
