"""What the figures zoom on and mark: the disturbance windows (pairs ``(t0, t1)`` [s] or pulses
with ``start``/``end``), the transient (the span the time axes zoom on, found from the
tracking errors) and the 2 % band of a step.

The transient of a run ends when every joint's tracking error stays within 2 % of its largest
excursion from its final value (the final value inferred from the last 5 % of the run, as
``step_info`` does without a target). The figures zoom on ``[t[0], end]`` with ``end`` the
median of the runs' transient ends plus a fifth, rounded up to a round number of seconds;
when that is most of the run, or a run never settles, they show the whole run.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from arm3dof.analysis.metrics import last_step_start
from arm3dof.simulate.result import SimResult

__all__ = ["DisturbanceWindows", "Zoom"]

#: Disturbance windows: ``(t0, t1)`` [s], an object with ``start``/``end`` [s] (and optional
#: ``joints``, 0-based, empty = all) such as a :class:`~arm3dof.model.perturbations.Pulse`, or a
#: sequence of those; None for none.
DisturbanceWindows = tuple[float, float] | Any | Sequence[Any] | None
#: ``"auto"`` (zoom on the transient, the default), ``(t0, t1)`` [s], or None / False (the
#: whole run).
Zoom = Literal["auto"] | tuple[float, float] | bool | None

#: Settling band of the transient and of the figures' band, as a fraction (2 %).
SETTLE_BAND = 0.02
#: The figures zoom only when the transient ends before this fraction of the run.
_ZOOM_MAX_FRACTION = 0.7
#: Round numbers a zoomed axis ends on (times a power of ten) [s].
_NICE = (1.0, 1.5, 2.0, 2.5, 3.0, 4.0, 5.0, 6.0, 8.0, 10.0)


@dataclass(frozen=True)
class _Window:
    """One disturbance window [s] on some joints (None: all)."""

    t0: float
    t1: float
    joints: tuple[int, ...] | None = None

    def applies(self, j: int) -> bool:
        return self.joints is None or j in self.joints


def _windows(spec: DisturbanceWindows) -> list[_Window]:
    """The disturbance windows of ``spec``, checked (finite, ``t1 > t0``)."""
    if spec is None:
        return []
    if _is_pair(spec) or hasattr(spec, "start"):
        items: Iterable[Any] = [spec]
    elif isinstance(spec, Iterable) and not isinstance(spec, (str, bytes)):
        items = spec
    else:
        raise TypeError(f"disturbance_window must be (t0, t1), a pulse or a sequence of those, "
                        f"got {spec!r}")
    out = []
    for item in items:
        joints = None
        if hasattr(item, "start") and hasattr(item, "end"):
            t0, t1 = float(item.start), float(item.end)
            js = tuple(int(j) for j in getattr(item, "joints", ()) or ())
            joints = js or None
        elif _is_pair(item):
            t0, t1 = float(item[0]), float(item[1])
        else:
            raise TypeError(f"a disturbance window is (t0, t1) [s] or has start/end, got "
                            f"{item!r}")
        if not (math.isfinite(t0) and math.isfinite(t1) and t1 > t0):
            raise ValueError(f"disturbance window ({t0}, {t1}) must be finite with t1 > t0 [s]")
        out.append(_Window(t0, t1, joints))
    return out


def _is_pair(x: Any) -> bool:
    return (isinstance(x, Sequence) and not isinstance(x, (str, bytes)) and len(x) == 2
            and all(isinstance(v, (int, float, np.integer, np.floating)) for v in x))


def _nice_ceil(x: float) -> float:
    """The smallest round number (1, 1.5, 2, 2.5, 3, 4, 5, 6, 8 × 10^k) ≥ ``x`` > 0."""
    mag = 10.0 ** math.floor(math.log10(x))
    return next(c * mag for c in _NICE if c * mag >= x * (1 - 1e-12))


def settle_end(t: np.ndarray, e: np.ndarray, band: float = SETTLE_BAND) -> float:
    """Time [s] after which every column of ``e`` (T, n) stays within ``band`` of its largest
    excursion from its final value (the mean of the last 5 % of samples); ``t[-1]`` if a
    column is outside at the end, ``t[0]`` if it never leaves. A column that hardly moves is
    held to a tenth of the largest column's excursion (its noise is not a transient)."""
    e = np.asarray(e, dtype=float)
    tail = max(1, int(math.ceil(0.05 * t.size)))
    final = e[-tail:].mean(axis=0)
    dev = np.abs(e - final)
    peak = dev.max(axis=0)
    peak = np.maximum(peak, 0.1 * float(peak.max()))
    outside = np.flatnonzero(np.any(dev > band * peak[None, :] + 1e-12, axis=1))
    if outside.size == 0:
        return float(t[0])
    i = int(outside[-1])
    return float(t[min(i + 1, t.size - 1)])


def transient_window(runs: Mapping[str, SimResult], run_index: int,
                     disturbance: Sequence[_Window] = ()) -> tuple[float, float] | None:
    """The span ``(t0, t1)`` [s] the figures zoom on, or None to show the whole run.

    Args:
        runs: label -> result.
        run_index: which run of each batch.
        disturbance: the disturbance windows (the zoom reaches past the last one).

    Returns:
        ``(t[0], end)`` with ``end`` a round number of seconds, or None when the transient
        (see the module) takes most of the run, a run never settles, or the runs have
        different time vectors.
    """
    first = next(iter(runs.values()))
    t = first.t
    if t.size < 3 or any(r.t.shape != t.shape or not np.allclose(r.t, t) for r in runs.values()):
        return None
    ends = []
    for res in runs.values():
        if bool(res.diverged[run_index]):
            continue
        e = np.asarray(res.e[run_index], dtype=float)
        if not np.all(np.isfinite(e)):
            continue
        ends.append(settle_end(t, e))
    if not ends:
        return None
    start, stop = float(t[0]), float(t[-1])
    duration = stop - start
    end = float(np.median(ends)) - start
    for w in disturbance:
        if start < w.t1 < stop:
            end = max(end, 1.1 * (w.t1 - start))
    if end <= 0:
        return None
    end = _nice_ceil(1.2 * end)
    if end >= _ZOOM_MAX_FRACTION * duration:
        return None
    return start, start + end


def resolve_zoom(zoom: Zoom, runs: Mapping[str, SimResult], run_index: int,
                 disturbance: Sequence[_Window]) -> tuple[float, float] | None:
    """The zoom span of the ``zoom`` argument (see :data:`Zoom`), checked."""
    if zoom is None or zoom is False:
        return None
    if zoom == "auto" or zoom is True:
        return transient_window(runs, run_index, disturbance)
    if _is_pair(zoom):
        z0, z1 = float(zoom[0]), float(zoom[1])  # type: ignore[index]
        if not (math.isfinite(z0) and math.isfinite(z1) and z1 > z0):
            raise ValueError(f"zoom ({z0}, {z1}) must be finite with t1 > t0 [s]")
        return z0, z1
    raise ValueError(f"zoom must be 'auto', (t0, t1) [s] or None, got {zoom!r}")


@dataclass(frozen=True)
class _Band:
    """The 2 % band of a step on one joint: ``centre ± half`` from ``t0`` [s] on."""

    t0: float
    t1: float
    centre: float
    half: float


def step_bands(runs: Mapping[str, SimResult], run_index: int,
               error: bool) -> dict[int, _Band]:
    """Per joint, the settling band of the last step of the reference (the band
    ``run_metrics`` measures the settling time in): around the target, or around 0 for the
    errors (``error``). Empty when the reference moves or the runs' references differ."""
    res = next(iter(runs.values()))
    if any(r.q_ref.shape != res.q_ref.shape or not np.allclose(r.q_ref, res.q_ref)
           or r.t.shape != res.t.shape for r in runs.values()):
        return {}
    k0 = last_step_start(res)
    if k0 is None:
        return {}
    target = np.asarray(res.q_ref[-1], dtype=float)
    start = np.asarray(res.q[run_index, k0], dtype=float)
    if not np.all(np.isfinite(start)):
        return {}
    bands = {}
    for j, (yf, y0) in enumerate(zip(target, start, strict=True)):
        size = abs(float(yf - y0))
        if size > 0:
            bands[j] = _Band(float(res.t[k0]), float(res.t[-1]), 0.0 if error else float(yf),
                             SETTLE_BAND * size)
    return bands
