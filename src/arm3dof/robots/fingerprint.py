"""The content fingerprint of a Pinocchio model: what makes two models the same arm.

Two models share a fingerprint when their joints have the same parents, kinds, placements
and axes, their bodies the same inertias (mass, lever, rotational inertia), and the models
the same gravity, each number to :data:`FINGERPRINT_DIGITS` significant digits. Names
of the robot, its links and joints, limits, frames and visuals play no part, nor does the
file the model was loaded from: a copy of a bundled URDF under another path or name has the
bundled model's fingerprint, a copy with one mass changed has not.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

__all__ = ["FINGERPRINT_DIGITS", "fingerprint_digest", "model_fingerprint"]

#: Significant digits kept of each number of a fingerprint.
FINGERPRINT_DIGITS = 12

#: A model's fingerprint: hashable, compared with ``==``.
Fingerprint = tuple[object, ...]


def _rounded(values: object) -> tuple[float, ...]:
    """The numbers, flattened, to :data:`FINGERPRINT_DIGITS` significant digits (−0 as 0)."""
    flat = np.asarray(values, dtype=float).reshape(-1)
    return tuple(float(f"{v:.{FINGERPRINT_DIGITS - 1}e}") + 0.0 for v in flat)


def model_fingerprint(model: pin.Model) -> Fingerprint:
    """The model's content: per joint (parent index, kind, placement, motion subspace, body
    inertia), and gravity.

    The placement is the rotation (3×3) and translation [m] of the joint in its parent's
    frame; the motion subspace (6×nv, at the neutral configuration) holds the axis, which
    the kind does not name for an unaligned joint; the inertia is the mass [kg], the lever
    (centre of mass in the joint frame, [m]) and the rotational inertia about the centre of
    mass (3×3, [kg·m²]).
    """
    data = model.createData()
    pin.forwardKinematics(model, data, pin.neutral(model))
    joints = []
    for j in range(1, model.njoints):
        placement = model.jointPlacements[j]
        inertia = model.inertias[j]
        joints.append((
            int(model.parents[j]),
            model.joints[j].shortname(),
            _rounded(placement.rotation),
            _rounded(placement.translation),
            _rounded(data.joints[j].S),
            _rounded(inertia.mass),
            _rounded(inertia.lever),
            _rounded(inertia.inertia),
        ))
    return (tuple(joints), _rounded(model.gravity.vector))




def fingerprint_digest(model: pin.Model, *, limits: bool = False) -> str:
    """A SHA-256 (hex) of the model's content (:func:`model_fingerprint`), so two runs can
    check they simulated the same arm without storing the fingerprint itself.

    With ``limits``, the joints' position, velocity and effort limits and their URDF
    damping and friction (``<dynamics>``) count too (to the same digits): they change a
    run whose torque limit or friction is taken from the URDF.
    """
    import hashlib

    content: tuple[object, ...] = (model_fingerprint(model),)
    if limits:
        content += tuple(_rounded(getattr(model, k)) for k in (
            "lowerPositionLimit", "upperPositionLimit", "velocityLimit", "effortLimit",
            "damping", "friction"))
    return hashlib.sha256(repr(content).encode("utf-8")).hexdigest()
