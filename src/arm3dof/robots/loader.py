"""Load a robot arm from a URDF into Pinocchio.

A robot is named in one of three ways:

* a bundled name: ``arm3dof`` (the thesis arm, point masses) or ``arm3dof-rods``;
* an example-robot-data name (``ur5``, ``panda``, ``double_pendulum``, ...);
* a path to a URDF file, with package directories for ``package://`` meshes.

The result is a :class:`~arm3dof.robots.robot.Robot`: the Pinocchio model and the visual
elements (read without opening a mesh: :mod:`arm3dof.robots.visuals`) plus the joint names
and limits, the tool frame, and where the file came from.

A URDF is untrusted input. Before Pinocchio sees it, :func:`load_robot` parses it itself
with bounds (:mod:`arm3dof.robots.urdf`'s ``MAX_URDF_BYTES``, ``MAX_XML_DEPTH``,
``MAX_XML_ELEMENTS``, ``MAX_LINKS``, ``MAX_MOVABLE_JOINTS``, ``MAX_VISUALS``, and
:data:`arm3dof.robots.files.MAX_MESH_BYTES`; no DOCTYPE or entity declarations), checks the
masses, inertias and axes, and resolves every visual mesh (and texture) path itself:

* ``package://NAME/rest`` (or ``model://``): ``D/NAME/rest`` for a directory ``D`` given in
  ``package_dirs`` (or ``D/rest`` when ``D`` is itself named ``NAME``), else
  ``P/rest`` when the URDF lies in a ROS package ``P`` named ``NAME`` (the nearest of the
  URDF's directory and its three parents that holds a ``package.xml``); the file must lie
  inside that package directory;
* a relative path: relative to the URDF's directory (then to each ``package_dirs`` entry);
* an absolute path or ``file://`` URI: as is.

The resolved file (its real path: symbolic links followed) must be a regular file inside
the URDF's directory, its own ROS package, or a ``package_dirs`` entry (for
example-robot-data robots, the example-robot-data package), and a package directory
``D/NAME`` must itself really lie inside ``D``; anything else, a missing mesh, or another
URI scheme is an :class:`~arm3dof.exceptions.InvalidURDF` naming the file and the allowed
directories. Pinocchio builds the model from the checked document without reading any
mesh (``ROS_PACKAGE_PATH`` plays no part); the 3-D scene opens the meshes later through
:func:`arm3dof.robots.meshes.read_mesh`, which checks the real path again. What urdfdom (the
URDF parser inside Pinocchio) prints to the C stderr is captured: its errors become the
message of the :class:`~arm3dof.exceptions.InvalidURDF` (some of them, like an unparsable
mass, it otherwise only prints and loads a zero instead), its warnings are logged.

Finally the mass matrix must be invertible somewhere: a joint that moves no mass (a
massless subtree) or a degenerate pair of joints makes ``M(q)`` singular everywhere, and
the load fails instead of the simulation producing NaNs later.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from collections.abc import Sequence
from pathlib import Path

import pinocchio as pin

from ..exceptions import ConfigError, InvalidURDF, UnknownRobot, UnsupportedModel
from .build import (
    _UNBOUNDED,
    _build_model,
    _check_mass_matrix,
    _tool_frame,
    _unbounded_as_revolute,
)
from .catalog import (
    BUNDLED_ROBOTS,
    ERD_ROBOTS,
    ERD_SRDF,
    _bundled_by_path,
    available_robots,
    bundled_urdf_dir,
    erd_robots_dir,
)
from .files import _MeshResolver, _resolve_files
from .robot import Robot
from .urdf import _check_physics, _check_xml
from .visuals import visuals_of

__all__ = ["load_robot"]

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


def _mimic_joints(root: ET.Element, path: Path) -> dict[str, str]:
    """The URDF's movable joints with a ``<mimic>``: joint -> the joint it mimics.

    Raises:
        InvalidURDF: a mimic of a joint the URDF does not have.
    """
    names = {j.get("name", "") for j in root.findall("joint")}
    out = {}
    for j in root.findall("joint"):
        mimic = j.find("mimic")
        if mimic is None or j.get("type") == "fixed":
            continue
        target = mimic.get("joint", "")
        if target not in names:
            raise InvalidURDF(f"{path}: joint {j.get('name', '?')!r} mimics {target!r}, which "
                              "is not a joint of the URDF")
        out[j.get("name", "")] = target
    return out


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
        package_dirs: directories searched for ``package://NAME`` mesh URIs (as
            ``D/NAME``, or ``D`` itself when it is named ``NAME``); meshes may lie in them,
            in the URDF's directory, or in the ROS package holding the URDF (see the module
            docstring). Nothing outside them is read.
        lock_joints: joints to remove from the model, held at their neutral value. ``None``
            uses the robot's default (e.g. the Panda's fingers) and locks every joint that
            mimics another (a ``<mimic>`` coupling, not simulated); ``()`` locks nothing
            (and is refused for a URDF with a mimic joint).
        joints: the joints to keep (all others are locked); overrides ``lock_joints``.

    Raises:
        UnknownRobot: ``name`` is not a known robot (the message lists the valid names).
        InvalidURDF: the file is missing, malformed, too large or too deeply nested, refers
            to a mesh that is missing or outside the allowed directories, has no movable
            joints, or has a mass matrix that is singular (a joint moving no mass).
        ConfigError: a ``package_dirs`` entry is not a directory.
        UnsupportedModel: the model has a floating base or a joint kind that is not
            supported, or a mimic joint is left movable.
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
            robots_dir = erd_robots_dir()
            if robots_dir is None:
                raise InvalidURDF(
                    f"robot {name!r} comes from example-robot-data, which is not installed"
                )
            rel, default_lock = ERD_ROBOTS[name]
            path = robots_dir / rel
            if name in ERD_SRDF:
                srdf = robots_dir / ERD_SRDF[name]
            # package://example-robot-data/robots/...: the package directory itself
            dirs.append(robots_dir.parent)
        else:
            raise UnknownRobot(name, available_robots())
        label = name
    else:
        path = Path(urdf)  # type: ignore[arg-type]
        label = path.stem
    path = path.resolve() if path.exists() else path
    if name is None:  # a bundled file loaded by path keeps its bundled name
        label = _bundled_by_path().get(path, label)
    for d in dirs:
        if not d.is_dir():
            raise ConfigError(f"package directory not found: {d}")
    root = _check_xml(path)
    _check_physics(root, path)
    # Only the URDF's directory, its own ROS package and the given directories may hold
    # its meshes. (This used to pass the URDF's directory and three of its parents to
    # Pinocchio as package directories: for /tmp/x/arm.urdf, package://etc/passwd then
    # named /etc/passwd. The parents were there for example-robot-data's
    # package://example-robot-data/... URIs, which its package directory now resolves.)
    resolver = _MeshResolver(path, dirs)
    _resolve_files(root, resolver)
    model = _build_model(ET.tostring(root, encoding="unicode"), path)

    all_joints = list(model.names)[1:]
    mimics = _mimic_joints(root, path)
    if joints is not None:
        unknown = [j for j in joints if j not in all_joints]
        if unknown:
            raise InvalidURDF(f"no joint(s) {unknown} in {path.name}; joints: {all_joints}")
        lock = tuple(j for j in all_joints if j not in set(joints))
    elif lock_joints is None:  # the default: the robot's, and every mimic joint
        lock = tuple(dict.fromkeys([*default_lock, *(m for m in mimics if m in all_joints)]))
    else:
        lock = tuple(lock_joints)
    free = [m for m in mimics if m in all_joints and m not in lock]
    if free:
        raise UnsupportedModel(
            f"{path}: joint {free[0]!r} mimics {mimics[free[0]]!r} (a <mimic> coupling, "
            "which arm3dof does not simulate: it would move freely); lock it "
            f"(--lock-joints {','.join(dict.fromkeys([*lock, *free]))}) or leave it out of "
            "--joints")
    if lock:
        unknown = [j for j in lock if j not in all_joints]
        if unknown:
            raise InvalidURDF(f"cannot lock {unknown}: no such joint. Joints: {all_joints}")
        ids = [model.getJointId(j) for j in lock]
        model = pin.buildReducedModel(model, ids, pin.neutral(model))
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
            what = ("a floating base" if "FreeFlyer" in kind
                    else "a planar (floating) base" if "Planar" in kind else kind)
            raise UnsupportedModel(
                f"{path}: joint {model.names[j]!r} is {what}; arm3dof simulates fixed-base "
                "arms of revolute, continuous and prismatic joints"
            )
    _check_mass_matrix(model, path)
    return Robot(
        name=label,
        model=model,
        visuals=visuals_of(root, model, resolver.found),
        urdf_path=path,
        package_dirs=tuple(dict.fromkeys([*resolver.dirs, *(
            [resolver.own_package] if resolver.own_package else [])])),
        tool_frame=_tool_frame(model),
        locked_joints=lock,
        continuous_joints=continuous,
        srdf_path=srdf,
    )
