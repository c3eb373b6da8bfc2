"""Load a robot arm from a URDF into Pinocchio.

A robot is named in one of three ways:

* a bundled name: ``arm3dof`` (the thesis arm, point masses) or ``arm3dof-rods``;
* an example-robot-data name (``ur5``, ``panda``, ``double_pendulum``, ...);
* a path to a URDF file, with package directories for ``package://`` meshes.

The result is a :class:`Robot`: the Pinocchio model and visual model plus the joint names
and limits, the tool frame, and where the file came from.
"""

from __future__ import annotations

import importlib.resources
import site
import sys
import sysconfig
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pinocchio as pin

from .exceptions import InvalidURDF, UnknownRobot, UnsupportedModel

__all__ = [
    "BUNDLED_ROBOTS",
    "ERD_ROBOTS",
    "Robot",
    "available_robots",
    "bundled_urdf_dir",
    "load_robot",
]

#: Bundled robots: name -> file under ``urdf/``.
BUNDLED_ROBOTS: dict[str, str] = {
    "arm3dof": "arm3dof.urdf",
    "arm3dof-rods": "arm3dof_rods.urdf",
}

#: example-robot-data robots: name -> (URDF path under ``robots/``, joints locked by default).
#: Their SRDF (for named configurations) is :data:`ERD_SRDF`.
ERD_ROBOTS: dict[str, tuple[str, tuple[str, ...]]] = {
    "double_pendulum": ("double_pendulum_description/urdf/double_pendulum.urdf", ()),
    "kinova": ("kinova_description/robots/kinova.urdf", ()),
    "panda": (
        "panda_description/urdf/panda.urdf",
        ("panda_finger_joint1", "panda_finger_joint2"),
    ),
    "so100": ("so_arm_description/urdf/so100.urdf", ()),
    "ur3": ("ur_description/urdf/ur3_robot.urdf", ()),
    "ur5": ("ur_description/urdf/ur5_robot.urdf", ()),
    "ur10": ("ur_description/urdf/ur10_robot.urdf", ()),
    "xarm7": ("xarm_description/urdf/xarm7.urdf", ()),
    "z1": ("z1_description/urdf/z1.urdf", ()),
}

#: example-robot-data SRDF files (named configurations): name -> path under ``robots/``.
ERD_SRDF: dict[str, str] = {
    "kinova": "kinova_description/srdf/kinova.srdf",
    "panda": "panda_description/srdf/panda.srdf",
    "ur5": "ur_description/srdf/ur5.srdf",
    "xarm7": "xarm_description/srdf/xarm7.srdf",
    "z1": "z1_description/srdf/z1.srdf",
}

#: Pinocchio joint kinds arm3dof simulates (one degree of freedom each).
_SUPPORTED_JOINTS = {
    "JointModelRX",
    "JointModelRY",
    "JointModelRZ",
    "JointModelRevoluteUnaligned",
    "JointModelRUBX",
    "JointModelRUBY",
    "JointModelRUBZ",
    "JointModelRevoluteUnboundedUnaligned",
    "JointModelPX",
    "JointModelPY",
    "JointModelPZ",
    "JointModelPrismaticUnaligned",
}

#: Continuous (unbounded revolute) joint kinds -> the bounded kind that replaces them.
_UNBOUNDED = {
    "JointModelRUBX": "RX",
    "JointModelRUBY": "RY",
    "JointModelRUBZ": "RZ",
    "JointModelRevoluteUnboundedUnaligned": "unaligned",
}

#: Largest URDF file read [bytes]; bigger files are refused before parsing.
MAX_URDF_BYTES = 20_000_000


@dataclass(frozen=True, eq=False)
class Robot:
    """A fixed-base arm loaded into Pinocchio.

    Attributes:
        name: the name it was loaded by (bundled name, example-robot-data name, or file stem).
        model: the Pinocchio kinematic/dynamic model.
        visual_model: the Pinocchio geometry model of the visual elements.
        urdf_path: the URDF file it came from.
        package_dirs: directories searched for ``package://`` URIs.
        tool_frame: name of the frame used as the tool point (the last frame of the chain).
        locked_joints: joints removed from the URDF's model (held at their neutral value).
        continuous_joints: the URDF's continuous joints. They are simulated as unbounded
            revolute joints (angle in radians, ``nq = nv``); tracking errors on them are
            wrapped to [−π, π), which is ``pin.difference`` on the circle.
    """

    name: str
    model: pin.Model
    visual_model: pin.GeometryModel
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

    @property
    def velocity_limit(self) -> np.ndarray:
        """Velocity limits from the URDF [rad/s or m/s], shape (nv,)."""
        return np.array(self.model.velocityLimit, dtype=float)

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

    def is_thesis_arm(self) -> bool:
        """True for the bundled thesis-arm files (unreduced), which have closed-form dynamics."""
        return self.urdf_path in _bundled_by_path() and not self.locked_joints

    def __repr__(self) -> str:
        return f"Robot({self.name!r}, nq={self.nq}, nv={self.nv}, joints={self.joint_names})"


def bundled_urdf_dir() -> Path:
    """The directory holding the bundled URDFs (inside the wheel, or the checkout's ``urdf/``)."""
    inside = Path(str(importlib.resources.files("arm3dof"))) / "urdf"
    if inside.is_dir():
        return inside
    checkout = Path(__file__).resolve().parents[2] / "urdf"
    if checkout.is_dir():
        return checkout
    raise FileNotFoundError("the bundled URDF directory is missing from this installation")


def _bundled_by_path() -> dict[Path, str]:
    """Resolved path of each bundled URDF -> its bundled name."""
    d = bundled_urdf_dir()
    return {(d / f).resolve(): n for n, f in BUNDLED_ROBOTS.items()}


def _erd_robots_dir() -> Path | None:
    """example-robot-data's ``robots`` directory, wherever the installed package put it."""
    roots = [sysconfig.get_paths()["purelib"], sysconfig.get_paths()["platlib"], sys.prefix]
    roots += list(site.getsitepackages()) + [site.getusersitepackages()]
    for root in roots:
        for sub in ("cmeel.prefix/share/example-robot-data/robots",
                    "share/example-robot-data/robots"):
            cand = Path(root) / sub
            if cand.is_dir():
                return cand
    try:  # older wheels ship a Python module that knows the path
        import example_robot_data  # type: ignore[import-not-found]

        base = example_robot_data.getModelPath("ur_description/urdf/ur5_robot.urdf")
        return Path(base) / "robots"
    except Exception:  # noqa: BLE001 - any failure means "not installed"
        return None


def available_robots() -> list[str]:
    """Names :func:`load_robot` accepts: the bundled arms and the example-robot-data arms."""
    return sorted(BUNDLED_ROBOTS) + sorted(ERD_ROBOTS)


def _check_xml(path: Path) -> ET.Element:
    """Read and parse the URDF, refusing what is not a URDF with a message that says why."""
    if not path.exists():
        raise InvalidURDF(f"URDF file not found: {path}")
    if not path.is_file():
        raise InvalidURDF(f"not a file: {path} (expected a URDF file)")
    size = path.stat().st_size
    if size > MAX_URDF_BYTES:
        raise InvalidURDF(f"{path}: {size} bytes is larger than the {MAX_URDF_BYTES} allowed")
    text = path.read_bytes()
    if b"<!ENTITY" in text or b"<!DOCTYPE" in text:
        raise InvalidURDF(f"{path}: DOCTYPE/ENTITY declarations are not allowed in a URDF")
    try:
        root = ET.fromstring(text)
    except ET.ParseError as exc:
        raise InvalidURDF(f"{path}: malformed XML ({exc})") from None
    if root.tag != "robot":
        raise InvalidURDF(f"{path}: root element is <{root.tag}>, expected <robot>")
    return root


def _unbounded_as_revolute(model: pin.Model) -> pin.Model:
    """The same model with continuous joints replaced by revolute joints without limits.

    A continuous joint's configuration is (cos θ, sin θ) (nq = 2, nv = 1); as a revolute
    joint it is θ itself, so ``nq = nv`` and the batched simulator integrates it like any
    other joint. Joint order and indices are unchanged, so frames and geometry still apply.
    """
    out = pin.Model()
    out.name = model.name
    out.gravity = model.gravity
    for j in range(1, model.njoints):
        jm = model.joints[j]
        kind = jm.shortname()
        if kind in _UNBOUNDED:
            axis_kind = _UNBOUNDED[kind]
            if axis_kind == "unaligned":
                new = pin.JointModelRevoluteUnaligned(np.asarray(jm.extract().axis))
            else:
                new = getattr(pin, f"JointModel{axis_kind}")()
            lo, hi = [-np.inf], [np.inf]
        else:
            new = jm.extract() if hasattr(jm, "extract") else jm
            lo = model.lowerPositionLimit[jm.idx_q : jm.idx_q + jm.nq]
            hi = model.upperPositionLimit[jm.idx_q : jm.idx_q + jm.nq]
        v = slice(jm.idx_v, jm.idx_v + jm.nv)
        jid = out.addJoint(
            model.parents[j], new, model.jointPlacements[j], model.names[j],
            model.effortLimit[v], model.velocityLimit[v], np.asarray(lo, dtype=float),
            np.asarray(hi, dtype=float),
        )
        out.appendBodyToJoint(jid, model.inertias[j], pin.SE3.Identity())
    for f in list(model.frames)[1:]:
        out.addFrame(pin.Frame(f.name, f.parentJoint, f.parentFrame, f.placement, f.type,
                               f.inertia), False)
    out.armature = model.armature
    out.damping = model.damping
    out.friction = model.friction
    return out


def _tool_frame(model: pin.Model) -> str:
    """The frame at the end of the chain: the last frame attached to the last joint."""
    last_joint = model.njoints - 1
    names = [f.name for f in model.frames if f.parentJoint == last_joint]
    return names[-1] if names else model.frames[-1].name


def load_robot(
    name: str | None = None,
    *,
    urdf: str | Path | None = None,
    package_dirs: Sequence[str | Path] = (),
    lock_joints: Sequence[str] | None = None,
    joints: Sequence[str] | None = None,
) -> Robot:
    """Load a robot by name or by URDF path.

    Args:
        name: a bundled or example-robot-data name (see :func:`available_robots`).
        urdf: path to a URDF file (instead of ``name``).
        package_dirs: directories searched for ``package://`` mesh URIs; the URDF's own
            directory and its parents are always searched.
        lock_joints: joints to remove from the model, held at their neutral value. ``None``
            uses the robot's default (e.g. the Panda's fingers); ``()`` locks nothing.
        joints: the joints to keep (all others are locked); overrides ``lock_joints``.

    Raises:
        UnknownRobot: ``name`` is not a known robot (the message lists the valid names).
        InvalidURDF: the file is missing, malformed, or has no movable joints.
        UnsupportedModel: the model has a floating base or a joint kind that is not supported.
    """
    if (name is None) == (urdf is None):
        raise ValueError("give exactly one of a robot name or a URDF path")
    default_lock: tuple[str, ...] = ()
    srdf: Path | None = None
    dirs = [Path(p) for p in package_dirs]
    if name is not None:
        if name in BUNDLED_ROBOTS:
            path = bundled_urdf_dir() / BUNDLED_ROBOTS[name]
        elif name in ERD_ROBOTS:
            robots_dir = _erd_robots_dir()
            if robots_dir is None:
                raise InvalidURDF(
                    f"robot {name!r} comes from example-robot-data, which is not installed"
                )
            rel, default_lock = ERD_ROBOTS[name]
            path = robots_dir / rel
            if name in ERD_SRDF:
                srdf = robots_dir / ERD_SRDF[name]
            dirs.append(robots_dir.parent.parent)  # package://example-robot-data/robots/...
        else:
            raise UnknownRobot(name, available_robots())
        label = name
    else:
        path = Path(urdf)  # type: ignore[arg-type]
        label = path.stem
    path = path.resolve() if path.exists() else path
    if name is None:  # a bundled file loaded by path keeps its bundled name
        label = _bundled_by_path().get(path, label)
    _check_xml(path)
    dirs += [path.parent, *list(path.parents)[:3]]
    pkg = [str(d) for d in dirs]

    try:
        model = pin.buildModelFromUrdf(str(path))
    except Exception as exc:  # noqa: BLE001 - Pinocchio raises bare RuntimeError/ValueError
        raise InvalidURDF(f"{path}: Pinocchio could not build a model: {exc}") from None
    try:
        visual = pin.buildGeomFromUrdf(model, str(path), pin.GeometryType.VISUAL, package_dirs=pkg)
    except Exception as exc:  # noqa: BLE001
        raise InvalidURDF(f"{path}: could not load the visual geometry: {exc}") from None

    all_joints = list(model.names)[1:]
    if joints is not None:
        unknown = [j for j in joints if j not in all_joints]
        if unknown:
            raise InvalidURDF(f"no joint(s) {unknown} in {path.name}; joints: {all_joints}")
        lock = tuple(j for j in all_joints if j not in set(joints))
    else:
        lock = tuple(default_lock if lock_joints is None else lock_joints)
    if lock:
        unknown = [j for j in lock if j not in all_joints]
        if unknown:
            raise InvalidURDF(f"cannot lock {unknown}: no such joint. Joints: {all_joints}")
        ids = [model.getJointId(j) for j in lock]
        model, visual = pin.buildReducedModel(model, visual, ids, pin.neutral(model))
    continuous = tuple(
        model.names[j] for j in range(1, model.njoints)
        if model.joints[j].shortname() in _UNBOUNDED
    )
    if continuous:
        model = _unbounded_as_revolute(model)

    if model.nv == 0:
        raise InvalidURDF(f"{path}: the URDF has no movable joints (expected at least one)")
    for j in range(1, model.njoints):
        kind = model.joints[j].shortname()
        if kind not in _SUPPORTED_JOINTS:
            what = "a floating base" if "FreeFlyer" in kind or "Planar" in kind else kind
            raise UnsupportedModel(
                f"{path}: joint {model.names[j]!r} is {what}; arm3dof simulates fixed-base "
                "arms of revolute, continuous and prismatic joints"
            )
    return Robot(
        name=label,
        model=model,
        visual_model=visual,
        urdf_path=path,
        package_dirs=tuple(Path(p) for p in pkg),
        tool_frame=_tool_frame(model),
        locked_joints=lock,
        continuous_joints=continuous,
        srdf_path=srdf,
    )
