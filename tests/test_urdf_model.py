"""What a URDF's model must be to be simulated: a mass matrix that is not singular in
every configuration (the joints that move no mass, or move one mass the same way, are
named in the one-line error; singular at the neutral pose alone is fine), continuous
joints about any axis, unphysical link inertias only a warning, and mimic joints locked
rather than simulated as free joints.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from _urdfs import INERTIAL_1KG, joint, link, put, refused, robot, write
from arm3dof import load_robot
from arm3dof.exceptions import ConfigError


# -- the mass matrix ----------------------------------------------------------------------
def test_massless_last_link_names_the_joint(tmp_path):
    text = robot(link("base"), link("a"), link("b", None), joint("j1", "revolute", "base", "a"),
                 joint("j2", "revolute", "a", "b"))
    refused(write(tmp_path, text), r"joint\(s\) j2 move no mass")


def test_point_mass_without_inertia_on_its_own_axis(tmp_path):
    """A point mass on the axis of the only joint that carries it: nothing to move."""
    text = robot(link("base"), '<link name="a"><inertial><mass value="1"/><inertia ixx="0" '
                 'ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial></link>',
                 joint("j1", "revolute", "base", "a"))
    refused(write(tmp_path, text), "move no mass")


def test_degenerate_joints_are_refused(tmp_path):
    """Two prismatic joints along x moving one mass: M = [[1, 1], [1, 1]] everywhere."""
    text = robot(link("base"), link("a", None), link("b"),
                 joint("p1", "prismatic", "base", "a", axis="1 0 0"),
                 joint("p2", "prismatic", "a", "b", axis="1 0 0"))
    refused(write(tmp_path, text), "singular in every configuration tried")


def test_singular_only_at_neutral_still_loads(tmp_path):
    """Point masses on joint 1's axis at the neutral pose (like the thesis arm upright):
    M is singular there, but not elsewhere, so the arm is fine."""
    point = ('<link name="{0}"><inertial><origin xyz="0 0 {1}"/><mass value="1"/><inertia '
             'ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial></link>')
    text = robot(link("base"), point.format("a", 0.5), point.format("b", 0.3),
                 joint("j1", "revolute", "base", "a", axis="0 0 1", xyz="0 0 0"),
                 joint("j2", "revolute", "a", "b", xyz="0 0 0.5"))
    r = load_robot(urdf=write(tmp_path, text))
    import pinocchio as pin

    m = pin.crba(r.model, r.model.createData(), r.neutral())
    assert abs(np.linalg.det(np.triu(m) + np.triu(m, 1).T)) < 1e-12


@pytest.mark.parametrize("axis", ["0 -1 0", "0.6 -0.8 0"])
def test_continuous_joint_about_an_unaligned_axis(tmp_path, axis):
    """A continuous joint about an axis that is not +x/+y/+z (Pinocchio: unbounded
    unaligned) loads like the revolute one (its Python binding has no ``axis``; found by
    the URDF fuzz test)."""
    import pinocchio as pin

    def arm(kind: str) -> Path:
        limit = "" if kind == "continuous" else 'lower="-9" upper="9" effort="1" velocity="1"'
        text = robot(link("base"), link("a"), link("b"),
                     joint("j1", "revolute", "base", "a", axis="0 0 1"),
                     joint("j2", kind, "a", "b", axis=axis, limit=limit, xyz="0.2 0 0.1"))
        return write(tmp_path, text, f"{kind}.urdf")

    cont, rev = load_robot(urdf=arm("continuous")), load_robot(urdf=arm("revolute"))
    assert cont.continuous_joints == ("j2",) and cont.nq == cont.nv == 2
    q = np.array([0.4, -1.1])
    m = [pin.crba(r.model, r.model.createData(), q) for r in (cont, rev)]
    np.testing.assert_allclose(m[0], m[1], atol=1e-12)


def test_inertia_not_positive_semidefinite_is_a_warning(tmp_path, caplog):
    """Published models have slightly unphysical link inertias (TIAGo's antennas): they
    load with a warning naming the link; only a singular M(q) is refused."""
    text = robot(link("base"), '<link name="a"><inertial><mass value="1"/><inertia ixx="-0.001"'
                 ' ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial></link>',
                 joint("j1", "revolute", "base", "a"))
    with caplog.at_level("WARNING", logger="arm3dof.robots.urdf"):
        load_robot(urdf=write(tmp_path, text))
    assert "link 'a' has an inertia tensor that is not positive semi-definite" in caplog.text


def test_a_singular_mass_matrix_blames_the_right_joints(tmp_path):
    """Comparing joints in different units (kg for a slide, kg·m² for a wrist) blamed a
    wrist that carries 1e-4 kg·m² beside a 10⁹ kg slide; a degenerate pair is named."""
    mixed = ('<?xml version="1.0"?><robot name="t"><link name="base"/>'
             '<link name="a"><inertial><mass value="1e9"/><inertia ixx="1" ixy="0" ixz="0" '
             'iyy="1" iyz="0" izz="1"/></inertial></link>'
             '<link name="b"><inertial><mass value="1"/><inertia ixx="1e-4" ixy="0" ixz="0" '
             'iyy="1e-4" iyz="0" izz="1e-4"/></inertial></link>'
             '<joint name="slide" type="prismatic"><parent link="base"/><child link="a"/>'
             '<axis xyz="1 0 0"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>'
             '<joint name="wrist" type="revolute"><parent link="a"/><child link="b"/>'
             '<axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>'
             "</robot>")
    assert load_robot(urdf=put(tmp_path / "mixed.urdf", mixed)).nv == 2
    pair = mixed.replace('type="revolute"', 'type="prismatic"').replace(
        '<axis xyz="0 0 1"/>', '<axis xyz="1 0 0"/>').replace('value="1e9"', 'value="0"')
    with pytest.raises(ConfigError, match="joints slide, wrist move the same mass the same"):
        load_robot(urdf=put(tmp_path / "pair.urdf", pair))


# -- mimic joints --------------------------------------------------------------------------
MIMIC = ('<?xml version="1.0"?><robot name="t"><link name="base"/><link name="a">'
         f"{INERTIAL_1KG}</link><link name=\"b\">{INERTIAL_1KG}</link>"
         '<joint name="j1" type="revolute"><parent link="base"/><child link="a"/>'
         '<axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>'
         '<joint name="j2" type="revolute"><parent link="a"/><child link="b"/>'
         '<origin xyz="0.2 0 0"/><axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" '
         'velocity="1"/><mimic joint="TARGET" multiplier="1"/></joint></robot>')


def test_mimic_joints_are_not_simulated_as_free_joints(tmp_path):
    from arm3dof.exceptions import UnsupportedModel

    path = put(tmp_path / "arm.urdf", MIMIC.replace("TARGET", "j1"))
    robot = load_robot(urdf=path)  # the default locks the mimic joint
    assert robot.joint_names == ["j1"] and robot.locked_joints == ("j2",)
    with pytest.raises(UnsupportedModel, match=r"joint 'j2' mimics 'j1' \(a <mimic> coupling, "
                       r"which arm3dof does not simulate: it would move freely\); lock it "
                       r"\(--lock-joints j2\)"):
        load_robot(urdf=path, lock_joints=())
    with pytest.raises(UnsupportedModel, match="mimics"):
        load_robot(urdf=path, joints=["j1", "j2"])
    ghost = put(tmp_path / "ghost.urdf", MIMIC.replace("TARGET", "ghost"))
    with pytest.raises(ConfigError, match="joint 'j2' mimics 'ghost', which is not a joint "
                       "of the URDF"):
        load_robot(urdf=ghost)
