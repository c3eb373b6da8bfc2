"""Writing figures: :func:`save_figure` (one figure, atomically) and :func:`write_figure_set`
(the figure set of some runs as PNGs)."""

from __future__ import annotations

import contextlib
import gc
import io
import logging
import os
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from matplotlib.figure import Figure

from arm3dof.outputs import atomic_write_bytes

from .joints import FIGURES, _per_joint_figure
from .overview import plot_overview
from .runs import Runs, _as_runs
from .window import DisturbanceWindows, Zoom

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


@contextlib.contextmanager
def _collector_paused() -> Iterator[None]:
    """Python's cyclic garbage collector paused: a figure is tens of thousands of small
    objects, and the collector's passes over them while the set is drawn cost more than
    the figures left for it to free afterwards (a few MB)."""
    enabled = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if enabled:
            gc.enable()


def write_figure_set(runs: Runs, out_dir: str | os.PathLike[str], prefix: str = "", *,
                     run_index: int = 0, dpi: int = DEFAULT_DPI, zoom: Zoom = "auto",
                     disturbance_window: DisturbanceWindows = None) -> list[Path]:
    """Write the figure set as PNGs, each atomically.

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
    rs = _as_runs(runs)
    out = Path(out_dir)
    names = ["positions", "torques", "velocities", "errors"]
    if any(res.s is not None for res in rs.values()):
        names.append("sliding")
    marks: dict[str, Any] = {"run_index": run_index, "zoom": zoom,
                             "disturbance_window": disturbance_window}
    paths = []
    fig: Figure | None = None
    with _collector_paused():
        for name in names:  # each drawn on the previous one's figure (.recycle)
            fig = _per_joint_figure(rs, **FIGURES[name], joint=None, **marks, reuse=fig)
            paths.append(save_figure(fig, out / f"{prefix}{name}.png", dpi=dpi))
        paths.append(save_figure(plot_overview(rs, **marks), out / f"{prefix}overview.png",
                                 dpi=dpi))
    logger.info("wrote %d figures to %s", len(paths), out)
    return paths
