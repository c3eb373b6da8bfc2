"""The :class:`Robot`: a fixed-base arm's Pinocchio models, joints, limits and origin."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pinocchio as pin

from .visuals import Visual

__all__ = ["Robot"]


@dataclass(frozen=True, eq=False)
class Robot:
    """A fixed-base arm loaded into Pinocchio.

    Attributes:
        name: the name it was loaded by (bundled name, example-robot-data name, or file stem).
        model: the Pinocchio kinematic/dynamic model.
        visuals: the visual elements (:class:`~arm3dof.robots.visuals.Visual`: shape, mesh
            path, pose in its joint's frame, colour), read from the URDF without opening a
            mesh; the 3-D scene draws them.
        urdf_path: the URDF file it came from.
        package_dirs: directories ``package://`` URIs were resolved in (the given ones,
            example-robot-data's package for its robots, the ROS package holding the URDF).
        tool_frame: name of the frame used as the tool point (the last frame of the chain).
        locked_joints: joints removed from the URDF's model (held at their neutral value).
        continuous_joints: the URDF's continuous joints. They are simulated as unbounded
            revolute joints (angle in radians, ``nq = nv``); tracking errors on them are
            wrapped to [−π, π), which is ``pin.difference`` on the circle.
    """

    name: str
    model: pin.Model
    visuals: tuple[Visual, ...]
    urdf_path: Path
    package_dirs: tuple[Path, ...] = ()
    tool_frame: str = ""
    locked_joints: tuple[str, ...] = field(default=())
    continuous_joints: tuple[str, ...] = field(default=())
    srdf_path: Path | None = None

    @property
    def nq(self) -> int:
        """Size of the configuration vector."""
        return int(self.model.nq)

    @property
    def nv(self) -> int:
        """Number of degrees of freedom (size of the velocity and torque vectors)."""
        return int(self.model.nv)

    @property
    def joint_names(self) -> list[str]:
        """Names of the movable joints, in model order."""
        return list(self.model.names)[1:]

    @property
    def lower(self) -> np.ndarray:
        """Lower position limits [rad or m], shape (nq,)."""
        return np.array(self.model.lowerPositionLimit, dtype=float)

    @property
    def upper(self) -> np.ndarray:
        """Upper position limits [rad or m], shape (nq,)."""
        return np.array(self.model.upperPositionLimit, dtype=float)

    @property
    def effort(self) -> np.ndarray:
        """Torque limits from the URDF's ``effort`` [N·m or N], shape (nv,)."""
        return np.array(self.model.effortLimit, dtype=float)

    def wrap_mask(self) -> np.ndarray:
        """Which joints' errors wrap around the circle (the continuous ones), (nv,) bool."""
        return np.array([n in self.continuous_joints for n in self.joint_names], dtype=bool)

    def neutral(self) -> np.ndarray:
        """The neutral configuration, shape (nq,)."""
        return np.array(pin.neutral(self.model))

    def named_configurations(self) -> dict[str, np.ndarray]:
        """Named configurations from the robot's SRDF (``group_state``), shape (nq,) each.

        Joints a state does not mention keep their neutral value; joints of the SRDF that
        the model does not have (locked ones) are ignored.
        """
        if self.srdf_path is None or not self.srdf_path.exists():
            return {}
        try:
            root = ET.parse(self.srdf_path).getroot()
        except ET.ParseError:
            return {}
        out: dict[str, np.ndarray] = {}
        for state in root.iter("group_state"):
            q = self.neutral()
            for joint in state.iter("joint"):
                name = joint.get("name", "")
                if name in self.joint_names:
                    try:
                        q[self.joint_names.index(name)] = float(joint.get("value", "0"))
                    except ValueError:
                        continue
            out.setdefault(state.get("name", ""), q)
        return out

    def __repr__(self) -> str:
        return f"Robot({self.name!r}, nq={self.nq}, nv={self.nv}, joints={self.joint_names})"
