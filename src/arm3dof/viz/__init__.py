"""Visualisation: the 3-D scene (meshcat, one self-contained HTML file)."""

from .scene import SceneTrack, build_scene_html, scene_metadata, scene_time_range, write_scene_html

__all__ = [
    "SceneTrack",
    "build_scene_html",
    "scene_metadata",
    "scene_time_range",
    "write_scene_html",
]
