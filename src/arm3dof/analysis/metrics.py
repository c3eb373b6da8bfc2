"""Step-response metrics (MATLAB ``stepinfo`` conventions), the PSO cost J (4.25), effort.

Step metrics of a joint response ``y(t)`` from ``y0 = y(0)`` to the target ``yf`` (the
reference's final value), with step size ``Δ = yf − y0``:

* rise time: from the first crossing of ``y0 + 0.1 Δ`` to the first crossing of
  ``y0 + 0.9 Δ`` [s];
* settling time: the time after which ``|y − yf| <= 2 % |Δ|`` for good [s] (NaN if the run
  ends outside the band);
* overshoot: ``100 (max y − yf) / Δ`` for a positive step (mirrored for a negative one),
  at least 0 [%];
* undershoot: ``100 (y0 − min y) / Δ`` for a positive step, at least 0 [%].

Crossing times are interpolated linearly between samples. The cost of (4.25) is
``J = ∫ (Σj |ej| + w Σj |uj − uj(T)|) dt`` by the trapezoid rule over the samples.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from ..simulate.result import SimResult
from .oscillation import Oscillation, oscillation

__all__ = [
    "RunMetrics",
    "StepInfo",
    "StepInfoBatch",
    "chattering",
    "cost_j",
    "iae",
    "last_step_start",
    "peak_torque",
    "run_metrics",
    "saturated_time",
    "settling_overshoot_batch",
    "step_info",
    "step_info_batch",
]


@dataclass(frozen=True)
class StepInfo:
    """Step-response figures of one joint [s, s, %, %, rad, s]."""

    rise_time: float
    settling_time: float
    overshoot: float
    undershoot: float
    peak: float
    peak_time: float


@dataclass(frozen=True)
class RunMetrics:
    """Metrics of one run: per-joint step figures and effort, and the run's cost J."""

    joint_names: tuple[str, ...]
    step: tuple[StepInfo, ...]
    iae: tuple[float, ...]  # ∫|e| dt per joint [rad·s]
    peak_torque: tuple[float, ...]  # max |u| per joint [N·m]
    chattering: tuple[float, ...]  # total variation of u per second, per joint [N·m/s]
    saturated: tuple[float, ...]  # time spent at the torque limit, per joint [s]
    cost: float  # J of (4.25)
    w: float  # its torque weight
    diverged: bool
    oscillation: Oscillation | None = None  # steady-state chattering (arm3dof.analysis.oscillation)

    def as_dict(self) -> dict:
        d = asdict(self)
        d["step"] = [asdict(s) for s in self.step]
        return d

    def _repr_html_(self) -> str:
        """The metrics in a notebook: one row per joint, the cost J under the table."""
        from ..util.htmltable import html_table

        rows: list[list[Any]] = [
            [name, (st.rise_time, 4), (st.settling_time, 4), (st.overshoot, 3),
             (st.undershoot, 3), (self.iae[j], 4), (self.peak_torque[j], 2),
             (self.chattering[j], 1), (self.saturated[j], 3)]
            for j, (name, st) in enumerate(zip(self.joint_names, self.step, strict=True))]
        note = (f"cost J (4.25) = {self.cost:.4f} with w = {self.w:g}"
                + ("; the run diverged" if self.diverged else "")
                + ". — : not defined (e.g. not settled within 2 % by the end).")
        return html_table("metrics", ["joint", "rise [s]", "settling [s]", "overshoot [%]",
                                      "undershoot [%]", "IAE [rad·s]", "peak |u| [N·m]",
                                      "TV(u) [N·m/s]", "saturated [s]"], rows, note)


def _crossing(t: np.ndarray, y: np.ndarray, level: float, rising: bool) -> float:
    """First time ``y`` reaches ``level`` (from below if rising), interpolated; NaN if never."""
    hit = y >= level if rising else y <= level
    idx = np.flatnonzero(hit)
    if idx.size == 0:
        return float("nan")
    i = int(idx[0])
    if i == 0:
        return float(t[0])
    y0, y1 = y[i - 1], y[i]
    frac = 0.0 if y1 == y0 else (level - y0) / (y1 - y0)
    return float(t[i - 1] + frac * (t[i] - t[i - 1]))


def step_info(
    t: np.ndarray, y: np.ndarray, target: float | None = None, y0: float | None = None,
    settle_band: float = 0.02, rise_limits: tuple[float, float] = (0.1, 0.9),
) -> StepInfo:
    """Step-response figures of one response ``y`` [rad] sampled at ``t`` [s].

    Args:
        t: sample times [s], shape (T,).
        y: the response, shape (T,).
        target: the final value of the step ``yf``; None infers it as the response's last
            value ``y[-1]`` (as MATLAB's ``stepinfo(y, t)`` and python-control's
            ``step_info`` do for response data), so the response settles by construction
            unless it is still outside the band just before its end.
        y0: the initial value (default ``y[0]``).
        settle_band: settling band as a fraction of the step size.
        rise_limits: rise-time limits as fractions of the step.

    Raises:
        ValueError: ``t`` and ``y`` are empty or of different lengths.
    """
    t, y = np.asarray(t, dtype=float), np.asarray(y, dtype=float)
    if t.ndim != 1 or y.shape != t.shape or t.size == 0:
        raise ValueError(f"t and y must be 1-D of the same non-zero length, got shapes "
                         f"{t.shape} and {y.shape}")
    if target is None:
        target = float(y[-1])
    y0 = float(y[0]) if y0 is None else float(y0)
    delta = float(target) - y0
    nan = float("nan")
    if not np.all(np.isfinite(y)):
        return StepInfo(nan, nan, nan, nan, nan, nan)
    if delta == 0.0:
        return StepInfo(0.0, 0.0, 0.0, 0.0, float(y.max()), float(t[int(np.argmax(y))]))
    sgn = 1.0 if delta > 0 else -1.0
    z = sgn * (y - y0)  # the response as a positive step of size |delta|
    size = abs(delta)
    t_lo = _crossing(t, z, rise_limits[0] * size, True)
    t_hi = _crossing(t, z, rise_limits[1] * size, True)
    rise = t_hi - t_lo
    err = np.abs(y - target)
    band = settle_band * size
    outside = np.flatnonzero(err > band)
    if outside.size == 0:
        settle = float(t[0])
    elif outside[-1] == t.size - 1:
        settle = nan
    else:
        i = int(outside[-1])
        e0, e1 = err[i], err[i + 1]
        frac = (e0 - band) / (e0 - e1) if e0 != e1 else 0.0
        settle = float(t[i] + frac * (t[i + 1] - t[i]))
    ipk = int(np.argmax(z))
    overshoot = max(0.0, 100.0 * (z[ipk] - size) / size)
    undershoot = max(0.0, 100.0 * (-z.min()) / size)
    return StepInfo(float(rise), settle, float(overshoot), float(undershoot),
                    float(y[ipk]), float(t[ipk]))


@dataclass(frozen=True)
class StepInfoBatch:
    """:class:`StepInfo` of many responses: each field an array, shape (B,) [s, s, %, %,
    rad, s]."""

    rise_time: np.ndarray
    settling_time: np.ndarray
    overshoot: np.ndarray
    undershoot: np.ndarray
    peak: np.ndarray
    peak_time: np.ndarray


def _first(hit: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per row of ``hit`` (B, T): whether any is set, and the index of the first."""
    return np.asarray(hit.any(axis=1)), np.asarray(hit.argmax(axis=1))


def _crossings(t: np.ndarray, z: np.ndarray, level: np.ndarray) -> np.ndarray:
    """:func:`_crossing` (rising) of every row of ``z`` (B, T) at ``level`` (B,)."""
    rows = np.arange(z.shape[0])
    found, i = _first(z >= level[:, None])
    prev = np.maximum(i - 1, 0)
    y0, y1 = z[rows, prev], z[rows, i]
    with np.errstate(divide="ignore", invalid="ignore"):
        frac = np.where(y1 == y0, 0.0, (level - y0) / (y1 - y0))
    at = t[prev] + frac * (t[i] - t[prev])
    return np.where(~found, np.nan, np.where(i == 0, t[0], at))


def _batch(t: Any, y: Any, target: Any
           ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``t`` (T,), ``y`` (B, T) and ``target`` broadcast to (B,), as float arrays.

    Raises:
        ValueError: ``t`` is empty or ``y`` is not (B, T).
    """
    t, y = np.asarray(t, dtype=float), np.asarray(y, dtype=float)
    if t.ndim != 1 or t.size == 0 or y.ndim != 2 or y.shape[1] != t.size:
        raise ValueError(f"t must be (T,) with T > 0 and y (B, T), got shapes {t.shape} "
                         f"and {y.shape}")
    return t, y, np.broadcast_to(np.asarray(target, dtype=float), (y.shape[0],))


def step_info_batch(t: np.ndarray, y: np.ndarray, target: np.ndarray | float,
                    settle_band: float = 0.02, rise_limits: tuple[float, float] = (0.1, 0.9),
                    ) -> StepInfoBatch:
    """:func:`step_info` of every row of ``y`` at once, with the same numbers to the bit.

    Args:
        t: sample times [s], shape (T,).
        y: the responses, shape (B, T) [rad]; each starts at ``y[:, 0]``.
        target: each response's final value ``yf``, shape (B,) or a scalar [rad].
        settle_band: settling band as a fraction of the step size.
        rise_limits: rise-time limits as fractions of the step.

    Returns:
        The figures of each row (NaN for a row with a non-finite value, as
        :func:`step_info`).

    Raises:
        ValueError: ``t`` is empty or ``y`` is not (B, T).
    """
    t, y, target = _batch(t, y, target)
    B, rows, last = y.shape[0], np.arange(y.shape[0]), t.size - 1
    with np.errstate(invalid="ignore", over="ignore", divide="ignore"):
        finite = np.isfinite(y).all(axis=1)
        y0 = y[:, 0]
        delta = target - y0
        flat = delta == 0.0
        sgn = np.where(delta > 0, 1.0, -1.0)
        z = sgn[:, None] * (y - y0[:, None])
        size = np.abs(delta)
        rise = (_crossings(t, z, rise_limits[1] * size)
                - _crossings(t, z, rise_limits[0] * size))
        err = np.abs(y - target[:, None])
        band = settle_band * size
        out = err > band[:, None]
        any_out, back = _first(out[:, ::-1])
        i = np.minimum(last - back, max(last - 1, 0))
        nxt = np.minimum(i + 1, last)
        e0, e1 = err[rows, i], err[rows, nxt]
        frac = np.where(e0 != e1, (e0 - band) / (e0 - e1), 0.0)
        settle = np.where(~any_out, t[0],
                          np.where(back == 0, np.nan, t[i] + frac * (t[nxt] - t[i])))
        ipk = z.argmax(axis=1)
        over = 100.0 * (z[rows, ipk] - size) / size
        under = 100.0 * (-z.min(axis=1)) / size
        over = np.where(over > 0.0, over, 0.0)  # max(0.0, x), as step_info takes it
        under = np.where(under > 0.0, under, 0.0)
        peak, peak_time = y[rows, ipk], t[ipk]
        ymax = y.argmax(axis=1)
    zero = np.zeros(B)
    rise = np.where(flat, zero, rise)
    settle = np.where(flat, zero, settle)
    over = np.where(flat, zero, over)
    under = np.where(flat, zero, under)
    peak = np.where(flat, y[rows, ymax], peak)
    peak_time = np.where(flat, t[ymax], peak_time)
    nan = np.full(B, np.nan)
    fields = [np.where(finite, f, nan) for f in (rise, settle, over, under, peak, peak_time)]
    return StepInfoBatch(*fields)


def settling_overshoot_batch(t: np.ndarray, y: np.ndarray, target: np.ndarray | float,
                             settle_band: float = 0.02) -> tuple[np.ndarray, np.ndarray]:
    """The settling time [s] and overshoot [%] of every row of ``y``, each (B,): the
    ``settling_time`` and ``overshoot`` of :func:`step_info_batch` to the bit, in a third
    of its passes over ``y`` (what a sweep keeps of each run).

    The overshoot is taken from each row's maximum or minimum (``max(s·(y − y0)) =
    s·(max y − y0)`` for a step up, ``−(min y − y0)`` for a step down, exactly: rounding
    is monotone), a non-finite row is found from them (NaN and ±inf reach the maximum or
    the minimum), and the settling time from the last sample outside the band, as there.

    Args:
        t: sample times [s], shape (T,).
        y: the responses, shape (B, T) [rad]; each starts at ``y[:, 0]``.
        target: each response's final value ``yf``, shape (B,) or a scalar [rad].
        settle_band: settling band as a fraction of the step size.

    Raises:
        ValueError: ``t`` is empty or ``y`` is not (B, T).
    """
    t, y, target = _batch(t, y, target)
    B, rows, last = y.shape[0], np.arange(y.shape[0]), t.size - 1
    with np.errstate(invalid="ignore", over="ignore", divide="ignore"):
        y0 = y[:, 0]
        ymax, ymin = y.max(axis=1), y.min(axis=1)
        finite = np.isfinite(ymax) & np.isfinite(ymin)
        delta = target - y0
        flat = delta == 0.0
        size = np.abs(delta)
        err = np.abs(y - target[:, None])
        band = settle_band * size
        out = err > band[:, None]
        back = out[:, ::-1].argmax(axis=1)
        i = np.minimum(last - back, max(last - 1, 0))
        any_out = out[rows, last - back]
        nxt = np.minimum(i + 1, last)
        e0, e1 = err[rows, i], err[rows, nxt]
        frac = np.where(e0 != e1, (e0 - band) / (e0 - e1), 0.0)
        settle = np.where(~any_out, t[0],
                          np.where(back == 0, np.nan, t[i] + frac * (t[nxt] - t[i])))
        zmax = np.where(delta > 0, ymax - y0, -(ymin - y0))
        over = 100.0 * (zmax - size) / size
        over = np.where(over > 0.0, over, 0.0)
    zero = np.zeros(B)
    settle = np.where(flat, zero, settle)
    over = np.where(flat, zero, over)
    return np.where(finite, settle, np.nan), np.where(finite, over, np.nan)


def _shift(info: StepInfo, t0: float) -> StepInfo:
    """Step figures of a segment starting at ``t0``: times stay relative to the segment,
    except the peak time, which is absolute."""
    return StepInfo(info.rise_time, info.settling_time, info.overshoot, info.undershoot,
                    info.peak, info.peak_time + t0)


def _trapz(y: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Trapezoid integral along axis 1 (time) of ``y`` (B, T, ...), summed in time order
    (as the native loop sums J, so the two agree to the bit)."""
    dt = np.diff(t)
    if y.ndim > 2:  # dt as (T - 1, ...) in full: NumPy's broadcast over a short last axis
        dt = np.ascontiguousarray(np.broadcast_to(dt.reshape((-1,) + (1,) * (y.ndim - 2)),
                                                  (dt.size, *y.shape[2:])))
    terms = dt * (0.5 * (y[:, 1:] + y[:, :-1]))
    if terms.shape[1] == 0:
        return np.zeros(terms.shape[:1] + terms.shape[2:])
    return np.cumsum(terms, axis=1)[:, -1]


def _abs_sum(x: np.ndarray, ref: np.ndarray | None = None) -> np.ndarray:
    """``np.abs(x - ref).sum(axis=-1)`` (``ref`` None: ``np.abs(x).sum(axis=-1)``) with the
    same bits, x (..., n): fewer than 8 joints are added left to right, as NumPy adds them,
    but joint by joint (a few times faster on (B, T, n) than NumPy's loop per row and its
    broadcast subtraction); 8 or more go to NumPy (its pairwise sum)."""
    n = x.shape[-1]
    if n == 0 or n >= 8:
        return np.asarray(np.abs(x if ref is None else x - ref).sum(axis=-1))
    acc = np.abs(x[..., 0] if ref is None else x[..., 0] - ref[..., 0])
    for j in range(1, n):
        acc += np.abs(x[..., j] if ref is None else x[..., j] - ref[..., j])
    return acc


def cost_j(res: SimResult, w: float = 0.05) -> np.ndarray:
    """The PSO cost J of (4.25) for every run of the batch, shape (B,); inf if diverged.

    ``J = ∫ (Σj |ej| + w Σj |uj − uj(T)|) dt`` (trapezoid over the samples). ``uj(T)`` is
    the torque at the final sample.
    """
    integrand = _abs_sum(res.e) + w * _abs_sum(res.u, res.u[:, -1:, :])
    j = _trapz(integrand, res.t)
    return np.where(np.isfinite(j) & ~res.diverged, j, np.inf)


def iae(res: SimResult) -> np.ndarray:
    """Integral of absolute error per run and joint [rad·s], shape (B, n)."""
    return _trapz(np.abs(res.e), res.t)


def peak_torque(res: SimResult) -> np.ndarray:
    """Largest |u| per run and joint [N·m], shape (B, n)."""
    return np.nanmax(np.abs(res.u), axis=1)


def chattering(res: SimResult) -> np.ndarray:
    """Total variation of the torque per second, ``Σ|u[k+1] − u[k]| / T`` [N·m/s], (B, n).

    A smooth response has a small value; sign-switching SMC chatters with a large one.
    """
    duration = float(res.t[-1] - res.t[0])
    return np.nansum(np.abs(np.diff(res.u, axis=1)), axis=1) / duration


def last_step_start(res: SimResult) -> int | None:
    """Index where the final constant segment of a piecewise-constant reference starts.

    None if the reference moves (ramp, sine): step figures do not apply to it.
    """
    if np.any(res.v_ref != 0):
        return None
    jumps = np.flatnonzero(np.any(np.diff(res.q_ref, axis=0) != 0, axis=1))
    return int(jumps[-1] + 1) if jumps.size else 0


def saturated_time(res: SimResult) -> np.ndarray:
    """Time each joint's torque spends at its limit [s], shape (B, n); zeros without limits.

    Counts the control periods whose held torque is at the limit (to 1e-12 relative).
    """
    if res.torque_limit is None:
        return np.zeros((res.u.shape[0], res.u.shape[2]))
    at = np.abs(res.u[:, :-1]) >= np.asarray(res.torque_limit) * (1 - 1e-12)
    return at.sum(axis=1) * res.h


def run_metrics(res: SimResult, w: float = 0.05, b: int = 0) -> RunMetrics:
    """All metrics of run ``b`` of ``res``.

    Step figures are taken on the reference's final constant segment (the whole run for a
    step; the part after the last jump for set-point changes), from the response's value at
    the segment's start to the segment's target. For a moving reference (ramp, sine) they
    are NaN: only IAE, effort, chattering and J apply.
    """
    k0 = last_step_start(res)
    n = res.q.shape[2]
    if k0 is None:
        nan = float("nan")
        steps = tuple(StepInfo(nan, nan, nan, nan, nan, nan) for _ in range(n))
    else:
        target = res.q_ref[-1]
        t = res.t[k0:] - res.t[k0]
        steps = tuple(
            _shift(step_info(t, res.q[b, k0:, j], float(target[j])), float(res.t[k0]))
            for j in range(n)
        )
    settled = [st.settling_time + (0.0 if k0 is None else float(res.t[k0])) for st in steps]
    osc = oscillation(res.t, res.u[b], None if res.s is None else res.s[b],
                      max(settled) if all(math.isfinite(x) for x in settled) else math.nan)
    return RunMetrics(
        joint_names=res.joint_names,
        step=steps,
        iae=tuple(float(x) for x in iae(res)[b]),
        peak_torque=tuple(float(x) for x in peak_torque(res)[b]),
        chattering=tuple(float(x) for x in chattering(res)[b]),
        saturated=tuple(float(x) for x in saturated_time(res)[b]),
        cost=float(cost_j(res, w)[b]),
        w=w,
        diverged=bool(res.diverged[b]),
        oscillation=osc,
    )
