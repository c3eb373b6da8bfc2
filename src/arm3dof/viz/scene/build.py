"""The public entry points: :func:`build_scene` (validate, compute the poses, render with
meshcat, finish the page: a :class:`~.document.Scene`), :func:`build_scene_html` (its HTML)
and :func:`write_scene_html` (the same, written atomically)."""

from __future__ import annotations

import logging
import math
import os
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ...exceptions import ConfigError
from .commands import _SceneCommands
from .controls import DEFAULT_SPEED, _check_speed, _speeds
from .document import Scene
from .geometry import load_meshes
from .inputs import SceneTrack, _bounded_fps, _validate, frame_indices
from .page import _finish_html
from .poses import _SceneData
from .server import _render_with_meshcat, meshcat_parts
from .style import track_colors

__all__ = ["DEFAULT_FPS", "DEFAULT_PRECISION", "build_scene", "build_scene_html",
           "write_scene_html"]

if TYPE_CHECKING:  # pragma: no cover
    from ...robots.robot import Robot

logger = logging.getLogger(__name__)

#: Frames per second of simulated time the keyframes are chosen from (a 10 ms control
#: period gives every sample).
DEFAULT_FPS = 100.0
#: Keyframe precision as a fraction of the robot's reach: a frame is dropped when the
#: interpolation between the kept ones plays it back within it (1 mm on a 1 m arm).
DEFAULT_PRECISION = 1e-3


def _check_precision(precision: Any) -> float:
    if precision is None:
        return 0.0
    try:
        value = float(precision)
    except (TypeError, ValueError):
        raise ConfigError(f"precision must be a fraction >= 0 or None, got {precision!r}") \
            from None
    if not math.isfinite(value) or value < 0:
        raise ConfigError(f"precision must be a fraction >= 0 or None, got {precision!r}")
    return value


def _prepare(robot: Robot, t: np.ndarray, tracks: Sequence[SceneTrack],
             q_ref: np.ndarray | None, fps: float, title: str, *, autoplay: bool, loop: bool,
             spacing: float | None, speed: float, precision: float | None,
             compact_meshes: bool, clip_speed: float = 1.0) -> tuple[_SceneCommands, dict]:
    """The meshcat commands of a scene and its metadata (validated, poses computed)."""
    t_arr, track_list, q_ref_arr, fps = _validate(robot, t, tracks, q_ref, fps, title, spacing)
    speed = _check_speed(speed)
    rel = _check_precision(precision)
    fps = _bounded_fps(t_arr, fps, len(track_list) * (1 if q_ref_arr is None else 2),
                       robot.nv)
    import meshcat.geometry  # noqa: F401  (a missing meshcat fails here, before the work)

    idx = frame_indices(t_arr, fps)
    meshes = load_meshes(robot.visuals)
    scene = _SceneData.compute(robot, t_arr, idx, track_list, q_ref_arr, spacing, meshes)
    commands = _SceneCommands(robot, scene, fps=fps, autoplay=autoplay, loop=loop,
                              meshes=meshes, tolerance=rel * scene.reach,
                              compact=bool(compact_meshes), clip_speed=clip_speed)
    meta = {
        "generator": "arm3dof.viz.scene",
        "robot": getattr(robot, "name", ""),
        "joints": int(robot.model.nv),
        "title": title,
        "t0": float(t_arr[0]),
        "t1": float(t_arr[-1]),
        "duration": float(t_arr[-1] - t_arr[0]),
        "fps": fps,
        "n_samples": int(t_arr.size),
        "n_frames": int(idx.size),
        "precision": rel,
        "tolerance_m": rel * scene.reach,
        "tracks": [tr.label for tr in track_list],
        "colors": [f"#{c:06x}" for c in track_colors([tr.label for tr in track_list])],
        "reference": q_ref_arr is not None,
        "spacing": scene.spacing,
        "autoplay": bool(autoplay),
        "loop": bool(loop),
        "speed": speed,
        "speeds": _speeds(speed),
        "compact_meshes": bool(compact_meshes),
    }
    return commands, meta


def build_scene(
    robot: Robot,
    t: np.ndarray,
    tracks: Sequence[SceneTrack],
    q_ref: np.ndarray | None = None,
    fps: float = DEFAULT_FPS,
    title: str = "",
    *,
    autoplay: bool = True,
    loop: bool = False,
    spacing: float | None = None,
    speed: float = DEFAULT_SPEED,
    precision: float | None = DEFAULT_PRECISION,
    compact_meshes: bool = True,
) -> Scene:
    """The scene of :func:`write_scene_html` as a :class:`Scene` (arguments as there): in a
    notebook it shows itself; ``scene.save(path)`` writes it."""
    with meshcat_parts():  # a file needs none of meshcat's server, nor IPython
        commands, meta = _prepare(robot, t, tracks, q_ref, fps, title, autoplay=autoplay,
                                  loop=loop, spacing=spacing, speed=speed,
                                  precision=precision, compact_meshes=compact_meshes)
        raw_html = _render_with_meshcat(commands)
    meta["keyframes"] = commands.keyframes
    return Scene(_finish_html(raw_html, meta))


def build_scene_html(
    robot: Robot,
    t: np.ndarray,
    tracks: Sequence[SceneTrack],
    q_ref: np.ndarray | None = None,
    fps: float = DEFAULT_FPS,
    title: str = "",
    *,
    autoplay: bool = True,
    loop: bool = False,
    spacing: float | None = None,
    speed: float = DEFAULT_SPEED,
    precision: float | None = DEFAULT_PRECISION,
    compact_meshes: bool = True,
) -> str:
    """The scene of :func:`write_scene_html` as an HTML string (arguments as there)."""
    return build_scene(robot, t, tracks, q_ref, fps, title, autoplay=autoplay, loop=loop,
                       spacing=spacing, speed=speed, precision=precision,
                       compact_meshes=compact_meshes).html


def write_scene_html(
    path: str | os.PathLike[str],
    robot: Robot,
    t: np.ndarray,
    tracks: Sequence[SceneTrack],
    q_ref: np.ndarray | None = None,
    fps: float = DEFAULT_FPS,
    title: str = "",
    *,
    autoplay: bool = True,
    loop: bool = False,
    spacing: float | None = None,
    speed: float = DEFAULT_SPEED,
    precision: float | None = DEFAULT_PRECISION,
    compact_meshes: bool = True,
) -> Path:
    """Write a self-contained, animated 3-D scene of one or more runs to an HTML file.

    Args:
        path: the HTML file to write (its directory is created if needed); written
            atomically (a temporary file in the same directory, then ``os.replace``).
        robot: the arm (its ``visuals`` are drawn; meshes are read then, by the contained
            loader of :mod:`arm3dof.robots.meshes`).
        t: sample times [s], shape (T,), strictly increasing.
        tracks: the runs, one arm each, drawn side by side along y in this order.
        q_ref: reference joint positions, shape (T, nq): a translucent ghost of the arm at
            the reference (animated too, drawn through the arm so it stays visible when the
            arm sits on it) next to every track, and its tool-point path.
        fps: frames per second of simulated time the keyframes are chosen from (see
            :func:`frame_indices`).
        title: shown in the page's title and overlay (the page's title adds the robot's
            name when the title lacks it).
        autoplay: start playing when the page is opened.
        loop: repeat the animation forever instead of stopping on the last frame.
        spacing: distance between neighbouring arms along y [m]; by default the width the
            arms sweep along y during the run plus a quarter of the robot's reach.
        speed: initial playback speed (1 = real time; the page offers 0.1× to 1×).
        precision: keyframe precision as a fraction of the robot's reach: of the frames,
            each joint keeps those its interpolation needs to play back within
            ``precision × reach`` metres (:mod:`.keyframes`); None keeps every frame.
        compact_meshes: embed mesh files as compact triangles (:mod:`.compact`) instead of
            their own text; False embeds the files as meshcat reads them.

    Returns:
        The path written.

    Raises:
        ConfigError: (a ValueError) a shape, time vector, ``fps``, ``speed``, ``precision``
            or label is not allowed.
    """
    scene = build_scene(robot, t, tracks, q_ref, fps, title, autoplay=autoplay, loop=loop,
                        spacing=spacing, speed=speed, precision=precision,
                        compact_meshes=compact_meshes)
    return scene.save(path)
