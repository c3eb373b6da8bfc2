"""DH forward kinematics, the algebraic inverse, and agreement with Pinocchio and yourdfpy."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
import yourdfpy
from hypothesis import given, settings
from hypothesis import strategies as st

from arm3dof.exceptions import UnreachablePoint
from arm3dof.thesis.analytic import ArmParams
from arm3dof.thesis.kinematics import forward_kinematics, inverse_kinematics, tool_transform

P = ArmParams.point_mass()
#: DH frame 3 has z along joint 3's axis (the URDF's −y); the URDF tool frame is parallel to
#: link 3's frame. They differ by this constant rotation: R_tool = R_dh · Rx(−90°).
RX_MINUS_90 = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])


def wrap(a: np.ndarray) -> np.ndarray:
    """Angles wrapped into (−π, π]."""
    return np.angle(np.exp(1j * np.asarray(a)))


def pinocchio_tool(robot, q: np.ndarray) -> np.ndarray:
    """Pinocchio's tool-frame placements, (B, 4, 4)."""
    data = robot.model.createData()
    fid = robot.model.getFrameId(robot.tool_frame)
    out = []
    for qb in q:
        pin.framesForwardKinematics(robot.model, data, qb)
        out.append(data.oMf[fid].homogeneous.copy())
    return np.array(out)


def test_position_formula_is_the_dh_product(states):
    """(3.22) equals the translation of A1 A2 A3 from the DH table."""
    q = states.q
    dh = np.array([tool_transform(qb) for qb in q])
    np.testing.assert_allclose(forward_kinematics(q), dh[:, :3, 3], rtol=0, atol=1e-14)
    np.testing.assert_allclose(dh[:, 3], np.tile([0, 0, 0, 1.0], (len(q), 1)), atol=0)
    x = forward_kinematics(np.zeros(3))
    assert x.shape == (3,)
    np.testing.assert_allclose(x, [P.l2 + P.l3, 0.0, P.l1], atol=1e-15)  # stretched out along x


def test_pinocchio_tool_frame_equals_dh(thesis_arm, states):
    """Pinocchio's placement of the 'tool' frame equals the DH kinematics on 1000 states:
    the same point, and the orientation up to the constant DH-to-URDF frame rotation."""
    robot, p = thesis_arm
    assert robot.tool_frame == "tool"
    t_pin = pinocchio_tool(robot, states.q)
    t_dh = np.array([tool_transform(qb, p) for qb in states.q])
    np.testing.assert_allclose(t_pin[:, :3, 3], t_dh[:, :3, 3], rtol=0, atol=1e-12)
    np.testing.assert_allclose(t_pin[:, :3, :3], t_dh[:, :3, :3] @ RX_MINUS_90, rtol=0, atol=1e-12)


def test_yourdfpy_agrees_with_pinocchio(thesis_arm, states):
    """An independent URDF parser (yourdfpy) gives the same tool transform as Pinocchio."""
    robot, _ = thesis_arm
    urdf = yourdfpy.URDF.load(str(robot.urdf_path), load_meshes=False)
    assert list(urdf.actuated_joint_names) == robot.joint_names
    q = states.q[:300]
    t_pin = pinocchio_tool(robot, q)
    for qb, tb in zip(q, t_pin, strict=True):
        urdf.update_cfg(qb)
        np.testing.assert_allclose(urdf.get_transform("tool"), tb, rtol=0, atol=1e-12)


def test_yourdfpy_agrees_with_pinocchio_on_ur5():
    """The same agreement on an example-robot-data arm (UR5, tool0 frame)."""
    from arm3dof.robots import load_robot

    robot = load_robot("ur5")
    urdf = yourdfpy.URDF.load(str(robot.urdf_path), load_meshes=False)
    assert list(urdf.actuated_joint_names) == robot.joint_names
    rng = np.random.default_rng(5)
    q = rng.uniform(-np.pi, np.pi, (100, robot.nq))
    t_pin = pinocchio_tool(robot, q)
    for qb, tb in zip(q, t_pin, strict=True):
        urdf.update_cfg(qb)
        np.testing.assert_allclose(
            urdf.get_transform(robot.tool_frame, urdf.base_link), tb, rtol=0, atol=1e-12
        )


def test_inverse_kinematics_round_trip(states):
    """For reachable points (FK of random q), both elbow branches reach the point, elbow up has
    θ3 ≤ 0 and elbow down θ3 ≥ 0."""
    points = forward_kinematics(states.q)
    for x in points:
        up, down = inverse_kinematics(x, "up"), inverse_kinematics(x, "down")
        np.testing.assert_allclose(forward_kinematics(up), x, rtol=0, atol=1e-12)
        np.testing.assert_allclose(forward_kinematics(down), x, rtol=0, atol=1e-12)
        assert up[2] <= 0.0 <= down[2]
        assert abs(up[2] + down[2]) < 1e-12  # mirror images about the shoulder-tool line


def test_inverse_kinematics_recovers_joint_angles(states):
    """IK(FK(q)) = q (mod 2π) on the branch of q's elbow, where the tool is in front of the
    base axis (l2 C2 + l3 C23 > 0, so that θ1 = atan2(y, x))."""
    q = states.q
    reach = P.l2 * np.cos(q[:, 1]) + P.l3 * np.cos(q[:, 1] + q[:, 2])
    keep = (reach > 1e-3) & (np.abs(np.sin(q[:, 2])) > 1e-3)
    assert keep.sum() > 300
    for qb in q[keep]:
        elbow = "up" if wrap(qb[2]) < 0 else "down"
        got = inverse_kinematics(forward_kinematics(qb), elbow)
        np.testing.assert_allclose(wrap(got - qb), 0.0, atol=1e-9)


def test_inverse_kinematics_special_points():
    """Fully stretched (the workspace boundary) and a point on the base axis."""
    np.testing.assert_allclose(inverse_kinematics([0.7, 0.0, 0.3]), [0.0, 0.0, 0.0], atol=1e-7)
    on_axis = inverse_kinematics([0.0, 0.0, 0.75], "down")
    assert on_axis[0] == 0.0
    np.testing.assert_allclose(forward_kinematics(on_axis), [0.0, 0.0, 0.75], atol=1e-12)


@pytest.mark.parametrize(
    "point",
    [[1.0, 0.0, 0.3], [0.5, 0.5, 0.8], [0.0, 0.0, 1.01], [0.1, 0.0, 0.3], [0.0, 0.0, 0.3]],
    ids=["too far", "too far diagonal", "above reach", "too near", "at the shoulder"],
)
@pytest.mark.parametrize("elbow", ["up", "down"])
def test_unreachable_points_raise(point, elbow):
    """Points farther than l2 + l3 or nearer than |l2 − l3| from the shoulder are refused."""
    with pytest.raises(UnreachablePoint, match=r"reachable distances are 0\.3000 m to 0\.7000 m"):
        inverse_kinematics(point, elbow)


def test_bad_elbow_name():
    with pytest.raises(ValueError, match="elbow"):
        inverse_kinematics([0.5, 0.0, 0.3], "sideways")  # type: ignore[arg-type]


@settings(max_examples=100, deadline=None)
@given(
    r=st.floats(0.3 + 1e-6, 0.7 - 1e-6),
    elevation=st.floats(-np.pi, np.pi),
    azimuth=st.floats(-np.pi, np.pi),
    elbow=st.sampled_from(["up", "down"]),
)
def test_property_inverse_kinematics(r, elevation, azimuth, elbow):
    """Every point of the workspace shell is reached by both branches."""
    rho = r * np.cos(elevation)
    x = np.array([rho * np.cos(azimuth), rho * np.sin(azimuth), P.l1 + r * np.sin(elevation)])
    q = inverse_kinematics(x, elbow)
    np.testing.assert_allclose(forward_kinematics(q), x, rtol=0, atol=1e-9)
    assert (q[2] <= 0) if elbow == "up" else (q[2] >= 0)
