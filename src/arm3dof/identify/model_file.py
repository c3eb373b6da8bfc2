"""Write an identified model as a URDF: the robot's own URDF with new ``<inertial>``s.

Pinocchio lumps into the body of each movable joint its child link and every link fixed
to it (through fixed joints, and through the joints the robot locks, e.g. the Panda's
fingers). The identified body of joint j is expressed in joint j's frame, which is its child
link's frame in the URDF; so :func:`identified_urdf` gives that child link the whole
identified body (mass, centre of mass, rotational inertia about it, axes of the link) and
removes the ``<inertial>`` of every link lumped into it. Locked joints become ``fixed``
joints (at their neutral value, as the robot holds them) so that the file loads with the
same movable joints, names and order (``load_robot(urdf=path, package_dirs=...)``; meshes
are found through the robot's package directories). Everything else — visuals,
collisions, limits, comments — is kept.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET

import numpy as np
import pinocchio as pin

from ..exceptions import ConfigError
from ..robots.robot import Robot
from .fit import pseudo_inertia

__all__ = ["identified_urdf"]


def _fmt(x: float) -> str:
    return repr(float(x))


def _inertial(pi: np.ndarray) -> ET.Element:
    body = pin.Inertia.FromDynamicParameters(np.asarray(pi, dtype=float))
    el = ET.Element("inertial")
    el.text, el.tail = "\n      ", "\n    "
    c = np.asarray(body.lever)
    origin = ET.SubElement(el, "origin", xyz=" ".join(map(_fmt, c)), rpy="0 0 0")
    origin.tail = "\n      "
    mass = ET.SubElement(el, "mass", value=_fmt(body.mass))
    mass.tail = "\n      "
    inertia = np.asarray(body.inertia)
    ET.SubElement(el, "inertia", ixx=_fmt(inertia[0, 0]), ixy=_fmt(inertia[0, 1]),
                  ixz=_fmt(inertia[0, 2]), iyy=_fmt(inertia[1, 1]), iyz=_fmt(inertia[1, 2]),
                  izz=_fmt(inertia[2, 2])).tail = "\n    "
    return el


def identified_urdf(robot: Robot, pi: np.ndarray) -> str:
    """The robot's URDF text with the bodies ``pi`` (10 per movable joint, model order;
    friction entries after them are ignored) as its inertials.

    Raises:
        ConfigError: the robot's URDF cannot be read, or a body is not realisable.
    """
    try:
        parser = ET.XMLParser(target=ET.TreeBuilder(insert_comments=True))
        root = ET.fromstring(robot.urdf_path.read_text(encoding="utf-8"), parser=parser)
    except (OSError, ET.ParseError) as exc:
        raise ConfigError(f"cannot read the robot's URDF {robot.urdf_path}: {exc}") from None
    links = {el.get("name", ""): el for el in root.findall("link")}
    joints = {el.get("name", ""): el for el in root.findall("joint")}
    for name in robot.locked_joints:
        el = joints[name]
        el.set("type", "fixed")
        for tag in ("mimic", "limit", "axis", "dynamics", "safety_controller", "calibration"):
            for child in el.findall(tag):
                el.remove(child)
    children: dict[str, list[str]] = {}
    for el in root.findall("joint"):
        if el.get("type") == "fixed":
            p_el, c_el = el.find("parent"), el.find("child")
            if p_el is not None and c_el is not None:
                children.setdefault(p_el.get("link", ""), []).append(c_el.get("link", ""))
    for j, name in enumerate(robot.joint_names):
        body = np.asarray(pi[10 * j: 10 * j + 10], dtype=float)
        if not body[0] > 0 or np.linalg.eigvalsh(pseudo_inertia(body))[0] <= 0:
            raise ConfigError(f"the identified body of joint {name!r} is not a realisable "
                              "rigid body; write the physically consistent estimate")
        child_el = joints[name].find("child")
        link = links[child_el.get("link", "")] if child_el is not None else None
        if link is None:
            raise ConfigError(f"joint {name!r} of {robot.urdf_path} has no child link")
        lumped, stack = [], list(children.get(link.get("name", ""), []))
        while stack:
            nxt = stack.pop()
            lumped.append(nxt)
            stack.extend(children.get(nxt, []))
        for other in lumped:
            for gone in links[other].findall("inertial"):
                links[other].remove(gone)
        old = link.find("inertial")
        new = _inertial(body)
        if old is not None:
            new.tail = old.tail
            link[list(link).index(old)] = new
        else:
            new.tail = "\n    "
            link.insert(0, new)
    text = ET.tostring(root, encoding="unicode")
    return '<?xml version="1.0"?>\n<!-- identified by arm3dof identify -->\n' + text + "\n"
