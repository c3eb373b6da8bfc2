"""The scene draws Pinocchio's visuals: names, joints, placements, colours, scales and mesh
bounding boxes against Pinocchio's own geometry builder, for the bundled robots and for
materials resolved as urdfdom resolves them."""

from __future__ import annotations

import numpy as np
import pytest

from _urdfs import put, urdf_with
from arm3dof import load_robot


def visuals_match_pinocchio(robot) -> None:
    """Names, joints, placements, colours, scales and mesh bounding boxes of the visuals,
    against Pinocchio's own geometry builder (assimp; the files are trusted here)."""
    import pinocchio as pin

    from arm3dof.viz.scene.geometry import load_meshes
    from arm3dof.viz.scene.poses import _aabb_corners

    dirs = [str(p) for d in robot.package_dirs for p in (d, d.parent)]
    model = pin.buildModelFromUrdf(str(robot.urdf_path))
    geom = pin.buildGeomFromUrdf(model, str(robot.urdf_path), pin.GeometryType.VISUAL,
                                 package_dirs=dirs)
    if robot.locked_joints:  # Pinocchio's reduction of the geometry, too
        ids = [model.getJointId(j) for j in robot.locked_joints]
        model, geom = pin.buildReducedModel(model, geom, ids, pin.neutral(model))
    meshes = load_meshes(robot.visuals)
    assert [g.name for g in geom.geometryObjects] == [v.name for v in robot.visuals]
    for g, v in zip(geom.geometryObjects, robot.visuals, strict=True):
        assert g.parentJoint == v.parent_joint, v.name
        np.testing.assert_allclose(g.placement.homogeneous, v.placement, atol=1e-9)
        np.testing.assert_allclose(g.meshColor, v.color, err_msg=v.name)
        np.testing.assert_allclose(g.meshScale, v.scale, err_msg=v.name)
        assert (v.mesh is None) == (g.meshPath in ("BOX", "SPHERE", "CYLINDER")), v.name
        g.geometry.computeLocalAABB()
        corners = _aabb_corners(v, meshes)
        np.testing.assert_allclose(corners.min(axis=0), g.geometry.aabb_local.min_,
                                   atol=1e-6, err_msg=v.name)
        np.testing.assert_allclose(corners.max(axis=0), g.geometry.aabb_local.max_,
                                   atol=1e-6, err_msg=v.name)


@pytest.mark.parametrize("name", ["arm3dof", "arm3dof-rods", "ur5", "panda", "kinova",
                                  "xarm7", "z1", "so100", "double_pendulum"])
def test_visuals_are_pinocchios(name):
    visuals_match_pinocchio(load_robot(name))  # the Panda's fingers locked


def test_visual_materials_resolve_as_urdfdom_does(tmp_path):
    """Robot-level materials (defined anywhere), inline ones (the first of a name wins, a
    name-only reference to a later one does not), texture only (black), name "" (own)."""
    sphere = '<geometry><sphere radius="0.5"/></geometry>'
    visuals = "".join(f"<visual>{sphere}{m}</visual>" for m in (
        "", '<material name="u"/>', '<material name="u"><color rgba="0 1 0 1"/></material>',
        '<material name="u"><color rgba="1 0 0 1"/></material>', '<material name="u"/>',
        '<material name="t"><texture filename="x.png"/></material>',
        '<material name=""><color rgba="0 0 1 0.5"/></material>',
        '<material name="late"/>'))
    text = urdf_with(visuals).replace(
        "</robot>", '<material name="late"><color rgba="0.5 0.5 0.5 1"/></material></robot>')
    robot = load_robot(urdf=put(tmp_path / "arm.urdf", text))
    visuals_match_pinocchio(robot)
