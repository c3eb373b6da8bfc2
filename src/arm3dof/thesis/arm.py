"""Recognising the thesis arm by its model's content.

The thesis arm is either bundled URDF (``arm3dof``: point masses, the model the thesis's
equations use; ``arm3dof-rods``: uniform rods), unreduced. A robot is the thesis arm when
its Pinocchio model has the content of one of them
(:func:`arm3dof.robots.fingerprint.model_fingerprint`: joints, placements, axes, inertias
and gravity, not names, limits or the file's path): a copy of a bundled URDF under another
name counts, a copy with one mass changed does not.
"""

from __future__ import annotations

import functools

import pinocchio as pin

from ..robots.catalog import BUNDLED_ROBOTS, bundled_urdf_dir
from ..robots.fingerprint import Fingerprint, model_fingerprint
from ..robots.robot import Robot

__all__ = ["is_thesis_arm", "thesis_fingerprints"]


@functools.cache
def thesis_fingerprints() -> frozenset[Fingerprint]:
    """The fingerprints of the bundled thesis arms' models (computed once)."""
    d = bundled_urdf_dir()
    return frozenset(model_fingerprint(pin.buildModelFromUrdf(str(d / f)))
                     for f in BUNDLED_ROBOTS.values())


def is_thesis_arm(robot: Robot) -> bool:
    """True for a bundled thesis arm or a copy of one (unreduced), which has the closed-form
    dynamics of :mod:`arm3dof.thesis.analytic`."""
    return not robot.locked_joints and model_fingerprint(robot.model) in thesis_fingerprints()
