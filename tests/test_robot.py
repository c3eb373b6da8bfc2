"""Loading robots (arm3dof.robots): bundled names, example-robot-data names, paths, and errors."""

from __future__ import annotations

import numpy as np
import pytest

from arm3dof.exceptions import ConfigError, InvalidURDF, UnknownRobot, UnsupportedModel
from arm3dof.robots import (
    BUNDLED_ROBOTS,
    ERD_ROBOTS,
    available_robots,
    bundled_urdf_dir,
    load_robot,
)
from arm3dof.thesis.arm import is_thesis_arm

LINK = (
    '<link name="{0}"><inertial><mass value="1"/>'
    '<inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial></link>'
)


def urdf_text(joints: str, links: tuple[str, ...] = ("base", "a", "b")) -> str:
    """A small URDF with the given links (each with an inertia) and joint elements."""
    body = "".join(LINK.format(name) for name in links)
    return f'<?xml version="1.0"?><robot name="t">{body}{joints}</robot>'


def joint(name: str, kind: str, parent: str, child: str, limit: bool = True) -> str:
    lim = '<limit lower="-1" upper="1" effort="10" velocity="2"/>' if limit else ""
    return (
        f'<joint name="{name}" type="{kind}"><parent link="{parent}"/><child link="{child}"/>'
        f'<origin xyz="0 0 0.1"/><axis xyz="0 1 0"/>{lim}</joint>'
    )


def write(tmp_path, text: str, name: str = "robot.urdf"):
    path = tmp_path / name
    path.write_text(text)
    return path


# -- names --------------------------------------------------------------------------------
@pytest.mark.parametrize("name", sorted(BUNDLED_ROBOTS))
def test_bundled_robots(name):
    """The thesis arms: three revolute joints, nq = nv = 3, wide limits, a 'tool' frame."""
    robot = load_robot(name)
    assert robot.name == name
    assert (robot.nq, robot.nv) == (3, 3)
    assert robot.joint_names == ["joint1", "joint2", "joint3"]
    assert robot.tool_frame == "tool"
    assert is_thesis_arm(robot)
    assert robot.urdf_path == bundled_urdf_dir() / BUNDLED_ROBOTS[name]
    np.testing.assert_array_equal(robot.lower, [-20.0] * 3)
    np.testing.assert_array_equal(robot.upper, [20.0] * 3)
    assert np.all(robot.upper > 7.0)  # the scenarios go to 7 rad
    np.testing.assert_array_equal(robot.neutral(), np.zeros(3))
    assert robot.locked_joints == ()
    assert "arm3dof" in repr(robot)
    total_mass = sum(inertia.mass for inertia in robot.model.inertias)
    assert total_mass == pytest.approx(15.0)


def test_available_robots_lists_bundled_and_erd():
    names = available_robots()
    assert set(names) == set(BUNDLED_ROBOTS) | set(ERD_ROBOTS)
    assert names[:2] == ["arm3dof", "arm3dof-rods"]


@pytest.mark.parametrize(
    ("name", "n_joints", "tool"),
    [("ur5", 6, "tool0"), ("panda", 7, "panda_hand_tcp"), ("double_pendulum", 2, "link2")],
)
def test_example_robot_data_names(name, n_joints, tool):
    """example-robot-data arms load by name; the Panda's fingers are locked by default."""
    robot = load_robot(name)
    assert robot.name == name
    assert robot.nv == n_joints == len(robot.joint_names)
    assert robot.tool_frame == tool
    assert not is_thesis_arm(robot)
    if name == "panda":
        assert robot.locked_joints == ("panda_finger_joint1", "panda_finger_joint2")
        assert not any("finger" in j for j in robot.joint_names)


def test_panda_with_its_mimic_finger_locked_has_eight_joints():
    """panda_finger_joint2 mimics panda_finger_joint1: it must be locked (issue 14)."""
    robot = load_robot("panda", lock_joints=["panda_finger_joint2"])
    assert robot.nv == 8
    assert robot.locked_joints == ("panda_finger_joint2",)


def test_locking_an_unknown_joint():
    with pytest.raises(InvalidURDF, match="no such joint"):
        load_robot("ur5", lock_joints=["elbow"])


def test_unknown_name_lists_names_and_suggests():
    """'ur6' is refused with the list of valid names and a close match."""
    with pytest.raises(UnknownRobot) as info:
        load_robot("ur6")
    message = str(info.value)
    assert "'ur6'" in message
    assert "did you mean 'ur5'?" in message.lower()
    for name in available_robots():
        assert name in message
    assert isinstance(info.value, ConfigError) and isinstance(info.value, KeyError)
    assert info.value.available == sorted(available_robots())


def test_unknown_name_without_close_match():
    with pytest.raises(UnknownRobot) as info:
        load_robot("zzzzzz")
    assert "did you mean" not in str(info.value).lower()


def test_name_xor_path():
    with pytest.raises(ValueError, match="exactly one"):
        load_robot()
    with pytest.raises(ValueError, match="exactly one"):
        load_robot("arm3dof", urdf=bundled_urdf_dir() / "arm3dof.urdf")


# -- paths --------------------------------------------------------------------------------
def test_load_by_path_equals_load_by_name():
    by_path = load_robot(urdf=bundled_urdf_dir() / "arm3dof.urdf")
    by_name = load_robot("arm3dof")
    assert by_path.name == "arm3dof"
    assert by_path.joint_names == by_name.joint_names
    q = np.array([0.3, -0.2, 1.1])
    import pinocchio as pin

    m1 = pin.crba(by_path.model, by_path.model.createData(), q)
    m2 = pin.crba(by_name.model, by_name.model.createData(), q)
    np.testing.assert_array_equal(m1, m2)


@pytest.mark.parametrize("name", sorted(BUNDLED_ROBOTS))
def test_copy_of_a_thesis_arm_is_the_thesis_arm(tmp_path, name):
    """The thesis arms are recognised by content: a renamed copy elsewhere is one (it is
    named by its file, as any path URDF)."""
    text = (bundled_urdf_dir() / BUNDLED_ROBOTS[name]).read_text()
    robot = load_robot(urdf=write(tmp_path, text, "my_arm.urdf"))
    assert robot.name == "my_arm"
    assert is_thesis_arm(robot)


@pytest.mark.parametrize(("old", "new"), [
    ('<mass value="5.0"/>', '<mass value="5.5"/>'),
    ('<axis xyz="0 -1 0"/>', '<axis xyz="0 -1 1"/>'),
])
def test_modified_copy_of_the_thesis_arm_is_not(tmp_path, old, new):
    """One mass or one joint axis changed: another arm, whatever the file is called."""
    text = (bundled_urdf_dir() / "arm3dof.urdf").read_text()
    assert old in text
    text = text.replace(old, new, 1)
    assert not is_thesis_arm(load_robot(urdf=write(tmp_path, text, "arm3dof.urdf")))


def test_ur5_and_a_reduced_thesis_arm_are_not_the_thesis_arm():
    assert not is_thesis_arm(load_robot("ur5"))
    assert not is_thesis_arm(load_robot("arm3dof", lock_joints=["joint3"]))


def test_user_urdf_with_revolute_and_continuous_joints(tmp_path):
    """A path URDF: revolute and continuous joints, stem as name.

    The continuous joint (nq 2 in Pinocchio: cos, sin) becomes an unbounded revolute joint,
    so nq = nv, and its error wraps.
    """
    joints = joint("j1", "revolute", "base", "a") + joint("j2", "continuous", "a", "b", False)
    path = write(tmp_path, urdf_text(joints), "two_link.urdf")
    robot = load_robot(urdf=path)
    assert robot.name == "two_link"
    assert robot.joint_names == ["j1", "j2"]
    assert (robot.nq, robot.nv) == (2, 2)
    assert robot.continuous_joints == ("j2",)
    assert robot.wrap_mask().tolist() == [False, True]
    assert np.isinf(robot.lower[1]) and np.isinf(robot.upper[1])
    assert robot.tool_frame == "b"


def test_missing_file(tmp_path):
    with pytest.raises(InvalidURDF, match="not found"):
        load_robot(urdf=tmp_path / "nope.urdf")


def test_directory_is_not_a_urdf(tmp_path):
    with pytest.raises(InvalidURDF, match="not a file"):
        load_robot(urdf=tmp_path)


def test_malformed_xml(tmp_path):
    path = write(tmp_path, '<robot name="t"><link name="a"></robot')
    with pytest.raises(InvalidURDF, match="malformed XML"):
        load_robot(urdf=path)


def test_root_element_must_be_robot(tmp_path):
    path = write(tmp_path, '<?xml version="1.0"?><sdf version="1.6"></sdf>')
    with pytest.raises(InvalidURDF, match="expected <robot>"):
        load_robot(urdf=path)


def test_entity_declarations_are_refused(tmp_path):
    text = '<?xml version="1.0"?><!DOCTYPE r [<!ENTITY x "y">]><robot name="t"></robot>'
    with pytest.raises(InvalidURDF, match="ENTITY"):
        load_robot(urdf=write(tmp_path, text))


def test_only_fixed_joints(tmp_path):
    """A URDF whose joints are all fixed has nothing to control."""
    path = write(
        tmp_path, urdf_text(joint("f1", "fixed", "base", "a") + joint("f2", "fixed", "a", "b"))
    )
    with pytest.raises(InvalidURDF, match="movable joints"):
        load_robot(urdf=path)


def test_floating_joint_is_unsupported(tmp_path):
    path = write(
        tmp_path,
        urdf_text(joint("free", "floating", "base", "a", False) + joint("j", "revolute", "a", "b")),
    )
    with pytest.raises(UnsupportedModel, match="floating base"):
        load_robot(urdf=path)


def test_planar_joint_is_unsupported(tmp_path):
    path = write(tmp_path, urdf_text(joint("p", "planar", "base", "a", False), ("base", "a")))
    with pytest.raises(UnsupportedModel, match="fixed-base"):
        load_robot(urdf=path)
