"""The look of a scene: track colours (the figures' colours of the same runs), the reference
colours, the ghost's opacity and the camera."""

from __future__ import annotations

from collections.abc import Sequence

from ..colors import run_colors

__all__ = [
    "CAMERA_ASPECT",
    "CAMERA_AZIMUTH_DEG",
    "CAMERA_ELEVATION_DEG",
    "CAMERA_FOV_DEG",
    "GHOST_EDGE_ANGLE_DEG",
    "GHOST_EDGE_OPACITY",
    "GHOST_OPACITY",
    "GHOST_XRAY_OPACITY",
    "REFERENCE_COLOR",
    "REFERENCE_EDGE_COLOR",
    "TRACK_COLORS",
    "track_colors",
]

#: matplotlib's ten colours, by index (the scene's colours before they came from the runs'
#: controllers, :func:`track_colors`; kept for callers that index them).
TRACK_COLORS: tuple[int, ...] = (
    0x1F77B4, 0xFF7F0E, 0x2CA02C, 0xD62728, 0x9467BD, 0x8C564B, 0xE377C2, 0x17BECF,
)
#: Colour of the reference ghost and of the reference tool path.
REFERENCE_COLOR = 0x7F8C99
#: Colour of the reference ghost's outline.
REFERENCE_EDGE_COLOR = 0x3F4C59
#: Opacity of the reference ghost.
GHOST_OPACITY = 0.28
#: The ghost's outline: edges where its faces meet at more than this angle [deg], drawn
#: through the arms (no depth test) at this opacity, so the ghost stays visible when an arm
#: sits on its reference.
GHOST_EDGE_ANGLE_DEG = 30.0
GHOST_EDGE_OPACITY = 0.75
#: Opacity of the ghost's faces where an arm hides them (drawn through the arm).
GHOST_XRAY_OPACITY = 0.18
#: Camera azimuth (from +x towards +y) and elevation [deg].
CAMERA_AZIMUTH_DEG = 25.0
CAMERA_ELEVATION_DEG = 18.0
#: Vertical field of view of meshcat's default camera [deg], and the aspect ratio assumed
#: when fitting the scene in view.
CAMERA_FOV_DEG = 75.0
CAMERA_ASPECT = 1.5


def _track_color(i: int) -> int:
    return TRACK_COLORS[i % len(TRACK_COLORS)]


def track_colors(labels: Sequence[str]) -> list[int]:
    """The colour (``0xRRGGBB``) of each track, in order: the one its run has in the figures
    (:func:`arm3dof.viz.colors.run_colors`, by the track's label), so STSMC is the same
    green in both."""
    return [int(c.lstrip("#"), 16) for c in run_colors(list(labels))]
