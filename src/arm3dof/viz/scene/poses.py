"""The scene computed from the trajectories with the Pinocchio model: the world pose of every
joint at every frame (a visual's pose is ``oMi[parent_joint] · placement``, what Pinocchio's
``updateGeometryPlacements`` computes), the tool-point paths, the arms' offsets along y and
the scene's bounding box."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ...robots.meshes import LoadedMesh
from .inputs import SceneTrack

__all__: list[str] = []

if TYPE_CHECKING:  # pragma: no cover
    from ...robots.robot import Robot
    from ...robots.visuals import Visual


# --------------------------------------------------------------------------- kinematics


def _reach(model: Any, tool_id: int | None) -> float:
    """Upper bound of the distance between the base and any joint or the tool [m]."""
    total = sum(float(np.linalg.norm(model.jointPlacements[j].translation))
                for j in range(1, model.njoints))
    if tool_id is not None:
        total += float(np.linalg.norm(model.frames[tool_id].placement.translation))
    return max(total, 0.1)


def _aabb_corners(visual: Visual, meshes: Mapping[Path, LoadedMesh | None]) -> np.ndarray:
    """Corners (8, 3) of the visual's local bounding box in its own frame [m]."""
    size = np.asarray(visual.size, dtype=float)
    if visual.kind == "sphere":
        lo, hi = -np.full(3, size[0]), np.full(3, size[0])
    elif visual.kind == "box":
        lo, hi = -size / 2, size / 2
    elif visual.kind == "cylinder":
        r, h = size
        lo, hi = np.array([-r, -r, -h / 2]), np.array([r, r, h / 2])
    else:
        mesh = meshes.get(visual.mesh) if visual.mesh is not None else None
        if mesh is None:
            lo = hi = np.zeros(3)
        else:
            scale = np.asarray(visual.scale, dtype=float)
            a, b = mesh.lower * scale, mesh.upper * scale
            lo, hi = np.minimum(a, b), np.maximum(a, b)
    if not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi))):
        lo = hi = np.zeros(3)
    sel = np.array([[i, j, k] for i in (0, 1) for j in (0, 1) for k in (0, 1)], dtype=float)
    return lo + sel * (hi - lo)  # (8, 3)


def _quaternions(rot: np.ndarray) -> np.ndarray:
    """Unit quaternions ``(x, y, z, w)`` of rotation matrices ``rot`` (..., 3, 3): the
    branches and the arithmetic of Eigen's conversion (what ``pin.Quaternion(R)`` gives),
    for all at once."""
    m = rot.reshape(-1, 3, 3)
    q = np.empty((m.shape[0], 4))
    trace = m[:, 0, 0] + (m[:, 1, 1] + m[:, 2, 2])  # Eigen's order: the same bits
    pos = trace > 0
    if pos.any():
        a = m[pos]
        t = np.sqrt(trace[pos] + 1.0)
        w = 0.5 * t
        t = 0.5 / t
        q[pos] = np.stack([(a[:, 2, 1] - a[:, 1, 2]) * t, (a[:, 0, 2] - a[:, 2, 0]) * t,
                           (a[:, 1, 0] - a[:, 0, 1]) * t, w], axis=1)
    d = m[:, [0, 1, 2], [0, 1, 2]]
    first = np.where(d[:, 1] > d[:, 0], 1, 0)
    first = np.where(d[:, 2] > d[np.arange(d.shape[0]), first], 2, first)
    for i in range(3):
        sel = ~pos & (first == i)
        if not sel.any():
            continue
        j, k = (i + 1) % 3, (i + 2) % 3
        a = m[sel]
        t = np.sqrt(a[:, i, i] - a[:, j, j] - a[:, k, k] + 1.0)
        qi = 0.5 * t
        t = 0.5 / t
        out = np.empty((a.shape[0], 4))
        out[:, i] = qi
        out[:, 3] = (a[:, k, j] - a[:, j, k]) * t
        out[:, j] = (a[:, j, i] + a[:, i, j]) * t
        out[:, k] = (a[:, k, i] + a[:, i, k]) * t
        q[sel] = out
    return q.reshape(*rot.shape[:-2], 4)


def _same_hemisphere(quat: np.ndarray) -> None:
    """Flip quaternions (K, n, 4) in place so that consecutive ones lie in the same
    hemisphere (a smooth interpolation): each is flipped when its dot product with the one
    before, as kept, is negative."""
    dots = np.sum(quat[1:] * quat[:-1], axis=2)  # (K - 1, n), before any flip
    if np.all(dots != 0):  # then a frame's sign is the parity of the negative dots so far
        flipped = np.cumsum(dots < 0, axis=0) % 2 == 1
        quat[1:][flipped] *= -1.0
        return
    for k in range(1, quat.shape[0]):  # a zero product: frame by frame
        flip = np.sum(quat[k] * quat[k - 1], axis=1) < 0
        quat[k, flip] *= -1.0


@dataclass
class _Poses:
    """World poses of one arm over the frames (in the arm's own frame)."""

    pos: np.ndarray  # (K, njoints, 3)
    quat: np.ndarray  # (K, njoints, 4)  x, y, z, w (three.js order)
    tool: np.ndarray  # (K, 3)
    points: np.ndarray  # (K * P, 3) points bounding the arm's geometry


@dataclass
class _SceneData:
    """Everything computed from the trajectories: poses, offsets, camera."""

    frame_times: np.ndarray  # (K,) [s] from the start of the run
    arms: list[_Poses]
    ghost: _Poses | None
    labels: list[str]
    offsets: np.ndarray  # (n_tracks, 3) arm base positions [m]
    spacing: float
    reach: float
    center: np.ndarray  # (3,) centre of the scene's bounding box
    extent: np.ndarray  # (3,) size of the scene's bounding box
    animated_joints: list[int]

    @staticmethod
    def compute(
        robot: Robot,
        t: np.ndarray,
        idx: np.ndarray,
        tracks: list[SceneTrack],
        q_ref: np.ndarray | None,
        spacing: float | None,
        meshes: Mapping[Path, LoadedMesh | None],
    ) -> _SceneData:
        import pinocchio as pin  # here, not with the package (see .commands._pin)

        model = robot.model
        tool_name = getattr(robot, "tool_frame", "")
        tool_id = model.getFrameId(tool_name) if tool_name and model.existFrame(tool_name) else None
        reach = _reach(model, tool_id)
        corners = [(v.parent_joint, v.placement, _aabb_corners(v, meshes))
                   for v in robot.visuals]
        animated = sorted({j for j, _, _ in corners if j > 0})

        def poses(q_all: np.ndarray) -> _Poses:
            data = model.createData()
            k_n, n_j = idx.size, model.njoints
            frames = np.zeros((k_n, n_j, 4, 4))  # oMi of every joint at every frame
            frames[:, 0] = np.eye(4)
            tool = np.zeros((k_n, 3))
            for k, i in enumerate(idx):  # Pinocchio's kinematics, frame by frame
                pin.forwardKinematics(model, data, q_all[i])
                oMi = data.oMi
                for j in range(1, n_j):
                    frames[k, j] = oMi[j].homogeneous
                if tool_id is not None:
                    tool[k] = pin.updateFramePlacement(model, data, tool_id).translation
            if tool_id is None:
                tool = frames[:, n_j - 1, :3, 3].copy()
            pos = frames[:, :, :3, 3].copy()
            quat = _quaternions(frames[:, :, :3, :3])
            quat[:, 0] = (0.0, 0.0, 0.0, 1.0)
            _same_hemisphere(quat)
            pts = [np.matmul(cs, np.swapaxes(h[:, :3, :3], 1, 2)) + h[:, None, :3, 3]
                   for j, place, cs in corners
                   for h in [np.matmul(frames[:, j], place)]]
            all_pts = np.concatenate([p.reshape(-1, 3) for p in pts]
                                     + [pos[:, 1:].reshape(-1, 3), tool])
            return _Poses(pos=pos, quat=quat, tool=tool, points=all_pts)

        arms = [poses(tr.q) for tr in tracks]
        ghost = poses(q_ref) if q_ref is not None else None
        everything = np.concatenate([a.points for a in arms] + ([ghost.points] if ghost else []))
        y_width = float(everything[:, 1].max() - everything[:, 1].min())
        if spacing is None:
            spacing = max(y_width + 0.25 * reach, 0.5 * reach)
        n = len(tracks)
        offsets = np.zeros((n, 3))
        offsets[:, 1] = (np.arange(n) - (n - 1) / 2.0) * float(spacing)
        lo = everything.min(axis=0) + offsets.min(axis=0)
        hi = everything.max(axis=0) + offsets.max(axis=0)
        hi[2] += 0.25 * reach  # room for the labels above the arms
        return _SceneData(
            frame_times=t[idx] - t[0],
            arms=arms,
            ghost=ghost,
            labels=[tr.label for tr in tracks],
            offsets=offsets,
            spacing=float(spacing),
            reach=reach,
            center=(lo + hi) / 2.0,
            extent=hi - lo,
            animated_joints=animated,
        )
