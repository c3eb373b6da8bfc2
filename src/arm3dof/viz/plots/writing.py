"""Writing figures: :func:`save_figure` (one matplotlib figure, atomically) and
:func:`write_figure_set` (the figure set of some runs as PNGs, drawn by arm3dof's own
renderer, :mod:`.raster`: no matplotlib imported)."""

from __future__ import annotations

import io
import logging
import os
from pathlib import Path
from typing import TYPE_CHECKING, Any

from arm3dof.outputs import atomic_write_bytes

from .runs import Runs, _as_runs
from .window import DisturbanceWindows, Zoom

if TYPE_CHECKING:
    from matplotlib.figure import Figure

__all__ = ["DEFAULT_DPI", "save_figure", "write_figure_set"]

logger = logging.getLogger(__name__)

#: Resolution of written figures [dots per inch].
DEFAULT_DPI = 100


def save_figure(fig: Figure, path: str | os.PathLike[str], dpi: int = DEFAULT_DPI) -> Path:
    """Write a figure atomically: to a temporary file in the same directory, then rename.

    A reader never sees a partial file, and an interrupted write leaves nothing behind.
    The format follows the suffix of ``path`` (PNG when there is none).

    Args:
        fig: the figure.
        path: destination file; its directory is created if needed.
        dpi: resolution [dots per inch].

    Returns:
        The destination path.
    """
    dest = Path(path)
    fmt = dest.suffix.lstrip(".").lower() or "png"
    buf = io.BytesIO()
    # zlib level 1: a third of the default's time for a file ~10 % larger
    extra: dict[str, Any] = {"pil_kwargs": {"compress_level": 1}} if fmt == "png" else {}
    fig.savefig(buf, format=fmt, dpi=dpi, **extra)
    atomic_write_bytes(dest, buf.getvalue())
    logger.debug("wrote %s (%d bytes)", dest, dest.stat().st_size)
    return dest


def write_figure_set(runs: Runs, out_dir: str | os.PathLike[str], prefix: str = "", *,
                     run_index: int = 0, dpi: int = DEFAULT_DPI, zoom: Zoom = "auto",
                     disturbance_window: DisturbanceWindows = None) -> list[Path]:
    """Write the figure set as PNGs, each atomically, drawn by arm3dof's own renderer
    (:mod:`.raster`; the same content as the figures of :func:`plot_positions` & co.).

    Files: ``positions.png``, ``torques.png``, ``velocities.png``, ``errors.png``,
    ``sliding.png`` (only when some run has a sliding variable) and ``overview.png``, each
    name preceded by ``prefix``.

    Args:
        runs: label -> result; several are overlaid.
        out_dir: output directory, created if needed.
        prefix: prepended to each file name (e.g. ``"step_"``).
        run_index: which run of each batch to draw.
        dpi: resolution [dots per inch].
        zoom: ``"auto"`` (default) zooms every figure's time axes on the transient, with
            an inset of the whole run; ``(t0, t1)`` [s] zooms on that span; None draws the
            whole run.
        disturbance_window: the disturbance windows to shade: ``(t0, t1)`` [s], pulses
            (objects with ``start``/``end`` [s] and ``joints``, e.g. a scenario's
            ``disturbance.pulses``) or a sequence of those.

    Returns:
        The written paths, in the order above.
    """
    from .raster import draw_png
    from .rasterspec import overview_spec, per_joint_spec

    rs = _as_runs(runs)
    out = Path(out_dir)
    names = ["positions", "torques", "velocities", "errors"]
    if any(res.s is not None for res in rs.values()):
        names.append("sliding")
    marks: dict[str, Any] = {"run_index": run_index, "zoom": zoom,
                             "disturbance_window": disturbance_window}
    paths = []
    for name in [*names, "overview"]:
        spec = (overview_spec(rs, **marks) if name == "overview"
                else per_joint_spec(rs, name, **marks))
        dest = out / f"{prefix}{name}.png"
        atomic_write_bytes(dest, draw_png(spec, dpi=dpi))
        logger.debug("wrote %s (%d bytes)", dest, dest.stat().st_size)
        paths.append(dest)
    logger.info("wrote %d figures to %s", len(paths), out)
    return paths
