"""The meshcat commands of a scene: the arms' object tree, the tool and reference paths, the
labels, the ground grid, the camera and the animation of the joints, issued to a Visualizer."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ...robots.meshes import LoadedMesh
from .compact import compact_tree
from .geometry import (
    _float32_ext,
    _geometry_nodes,
    _rgb_int,
    _text_label,
    _translation,
    _tree_object,
    _TreeBuilder,
)
from .ground import _Ground, ground_grid, pedestal
from .keyframes import keep_keyframes
from .poses import _Poses, _SceneData
from .style import (
    CAMERA_ASPECT,
    CAMERA_AZIMUTH_DEG,
    CAMERA_ELEVATION_DEG,
    CAMERA_FOV_DEG,
    GHOST_OPACITY,
    REFERENCE_COLOR,
    track_colors,
)

__all__: list[str] = []

if TYPE_CHECKING:  # pragma: no cover
    from ...robots.robot import Robot


# --------------------------------------------------------------------------- meshcat commands


def _pin() -> Any:
    """Pinocchio, imported when a scene is built, not with this package (a process that
    draws only the figures imports the package, without it)."""
    import pinocchio

    return pinocchio


@dataclass
class _SceneCommands:
    """The meshcat commands of a scene; ``send(vis)`` issues them to a Visualizer."""

    robot: Robot
    scene: _SceneData
    fps: float
    autoplay: bool
    loop: bool
    meshes: dict[Path, LoadedMesh | None] = field(default_factory=dict)
    tolerance: float = 0.0  # keyframe playback error allowed [m] (0: every frame)
    compact: bool = True  # meshes as compact triangles (arm3dof.viz.scene.compact)
    clip_speed: float = 1.0  # the clip plays this many times faster than real time
    keyframes: int = field(default=0, init=False)  # keyframes kept, over all tracks

    def _arm_tree(self, builder: _TreeBuilder, prefix: str, poses: _Poses, offset: np.ndarray,
                  ghost: bool, name: str) -> dict[str, Any]:
        by_joint: dict[int, list[dict[str, Any]]] = {}
        for gi, v in enumerate(self.robot.visuals):
            if ghost:
                mat = builder.material(REFERENCE_COLOR, GHOST_OPACITY, True)
            else:
                mat = builder.material(_rgb_int(v.color), float(v.color[3]), False)
            nodes = _geometry_nodes(builder, v, f"{prefix}_g{gi}", mat, self.meshes)
            by_joint.setdefault(v.parent_joint, []).extend(nodes)
        children = list(by_joint.get(0, []))
        for j in self.scene.animated_joints:
            m0 = _pin().XYZQUATToSE3(np.concatenate([poses.pos[0, j], poses.quat[0, j]]))
            children.append(_TreeBuilder.group(f"{prefix}_j{j}", m0.homogeneous,
                                               by_joint.get(j, [])))
        return _TreeBuilder.group(name, _translation(offset), children)

    def robots_object(self) -> Any:
        builder = _TreeBuilder()
        sc = self.scene
        children = []
        for i, poses in enumerate(sc.arms):
            children.append(self._arm_tree(builder, f"a{i}", poses, sc.offsets[i], False,
                                           f"track{i}"))
        if sc.ghost is not None:
            for i in range(len(sc.arms)):
                children.append(self._arm_tree(builder, f"r{i}", sc.ghost, sc.offsets[i], True,
                                               f"reference{i}"))
        root = _TreeBuilder.group("arms", np.eye(4), children)
        if self.compact:
            compact_tree(builder.geometries, root)
        return _tree_object(root, builder.geometries, builder.materials)

    def animation(self, path: Any) -> Any:
        """A meshcat Animation with one clip on ``path`` and float32 keyframe tracks, each
        track keeping the frames :func:`~.keyframes.keep_keyframes` needs."""
        from meshcat.animation import Animation, AnimationClip

        sc = self.scene
        clip_fps = self.fps * self.clip_speed  # meshcat's key times are frame numbers
        frames = sc.frame_times * self.fps

        class _ArrayTrack:
            def __init__(self, name: str, jstype: str, times: np.ndarray,
                         values: np.ndarray) -> None:
                self.name, self.jstype, self.times, self.values = name, jstype, times, values

            def lower(self) -> dict[str, Any]:
                return {"name": self.name, "type": self.jstype,
                        "times": _float32_ext(self.times), "values": _float32_ext(self.values)}

        clip = AnimationClip(fps=clip_fps, name="default")
        sets = [(f"a{i}", p) for i, p in enumerate(sc.arms)]
        if sc.ghost is not None:
            sets += [(f"r{i}", sc.ghost) for i in range(len(sc.arms))]
        self.keyframes = 0
        for prefix, poses in sets:
            for j in sc.animated_joints:
                keep = keep_keyframes(sc.frame_times, poses.pos[:, j], poses.quat[:, j],
                                      self.tolerance, sc.reach)
                self.keyframes += int(keep.size)
                node = f"{prefix}_j{j}"
                clip.tracks[f"{node}.position"] = _ArrayTrack(
                    f"{node}.position", "vector3", frames[keep], poses.pos[keep, j])
                clip.tracks[f"{node}.quaternion"] = _ArrayTrack(
                    f"{node}.quaternion", "quaternion", frames[keep], poses.quat[keep, j])
        anim = Animation(default_framerate=clip_fps)
        anim.clips[path] = clip
        return anim

    def camera_position(self) -> list[float]:
        """Position of meshcat's camera in its ``/Cameras/default/rotated`` frame (y up)."""
        sc = self.scene
        az, el = math.radians(CAMERA_AZIMUTH_DEG), math.radians(CAMERA_ELEVATION_DEG)
        d = np.array([math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), math.sin(el)])
        ex, ey, ez = sc.extent
        half_v = math.tan(math.radians(CAMERA_FOV_DEG) / 2)
        width = abs(ex * math.sin(az)) + abs(ey * math.cos(az))
        depth = abs(ex * math.cos(az)) + abs(ey * math.sin(az))
        dist = 1.08 * max(ez / 2 / half_v, width / 2 / (half_v * CAMERA_ASPECT)) + depth / 2
        x, y, z = d * max(dist, 0.5)
        return [float(x), float(z), float(-y)]  # world (x, y, z) -> rotated frame (x, z, -y)

    def send(self, vis: Any) -> None:
        import meshcat.geometry as mg

        sc = self.scene
        shift = _translation(-sc.center)
        vis["/Background"].set_property("top_color", [0.97, 0.97, 0.98])
        vis["/Background"].set_property("bottom_color", [0.78, 0.81, 0.86])
        # meshcat's 20 m grid is replaced by one sized to the scene (and its lines do not
        # cross the camera plane, which headless software rendering drops)
        vis["/Grid"].set_property("visible", False)
        # meshcat's axes are 0.5 m long: scale them to the arm, at the arms' common origin
        vis["/Axes"].set_transform(shift @ np.diag([0.6 * sc.reach] * 3 + [1.0]))
        ground = _Ground.of(self.robot, sc, self.meshes)
        vis["ground"].set_object(ground_grid(sc, ground.z))
        if ground.has_pedestals:
            stand, place = pedestal(ground)
            for i, off in enumerate(sc.offsets):
                node = vis[f"pedestals/track{i}"]
                node.set_object(stand)
                node.set_transform(_translation(off) @ place)
        vis["/Cameras/default/rotated/<object>"].set_property("position", self.camera_position())
        vis.set_transform(shift)  # /meshcat: everything drawn below is centred in view

        vis["arms"].set_object(self.robots_object())
        colors = track_colors(sc.labels)
        for i, poses in enumerate(sc.arms):
            off = sc.offsets[i]
            vis[f"tool_paths/track{i}"].set_object(mg.Line(
                mg.PointsGeometry((poses.tool + off).T.astype(np.float32)),
                mg.LineBasicMaterial(color=colors[i], linewidth=2)))
            if sc.ghost is not None:
                vis[f"reference_paths/track{i}"].set_object(mg.Line(
                    mg.PointsGeometry((sc.ghost.tool + off).T.astype(np.float32)),
                    mg.LineBasicMaterial(color=REFERENCE_COLOR, linewidth=1)))
            if sc.labels[i]:
                size = 0.8 * min(sc.spacing, sc.reach)
                z = float(max(a.points[:, 2].max() for a in sc.arms)) + 0.1 * sc.reach
                node = vis[f"labels/track{i}"]
                node.set_object(_text_label(sc.labels[i], size,
                                            math.radians(CAMERA_AZIMUTH_DEG)))
                node.set_transform(_translation([off[0], off[1], z]))
        reps = float("inf") if self.loop else 1
        vis.set_animation(self.animation(vis["arms"].path), play=self.autoplay, repetitions=reps)
