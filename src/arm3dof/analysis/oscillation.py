"""The steady-state oscillation of a run (chattering with numbers): per joint, the dominant
frequency, the amplitudes of the sliding variable and of the torque, and the share of the
torque's power above a cut-off, from an FFT after settling.

The window starts when every joint has settled (``settled_at``), and no earlier than half
the run, so the transient never counts; it holds at least :data:`MIN_SAMPLES` samples (else
the figures are NaN). Each signal is detrended (its mean removed) and the FFT taken of the
whole window (a rectangular window: a limit cycle's frequency sits on a bin when the window
holds whole periods; otherwise its peak spreads to the neighbours, and the frequency is
interpolated from the peak bin and its neighbours with a quadratic fit of the log
magnitude). The amplitude is ``√2 · RMS`` of the detrended signal: a sinusoid's peak
amplitude, and for any other shape a size of the oscillation in the signal's units. The
high-frequency share is ``Σ|U(f)|² for f > f_c`` over
``Σ|U(f)|² for f > 0``.

A signal whose oscillation is below :data:`QUIET` (relative to its level) has no dominant
frequency (NaN) and amplitude 0; nor has one whose spectrum peaks in the lowest bin (a
drift over the window, not an oscillation).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

__all__ = ["CUTOFF_HZ", "MIN_SAMPLES", "QUIET", "Oscillation", "oscillation"]

#: Default cut-off of the high-frequency share of the torque's power [Hz].
CUTOFF_HZ = 10.0
#: Fewest samples in the window for the figures to be computed.
MIN_SAMPLES = 64
#: An RMS below this times (1 + |mean|) counts as no oscillation.
QUIET = 1e-3


@dataclass(frozen=True)
class Oscillation:
    """Steady-state oscillation per joint (tuples of n values).

    Attributes:
        start: start of the analysed window [s].
        frequency: dominant frequency of the torque [Hz] (NaN: none, or too short).
        amplitude_s: √2 RMS of the sliding variable [rad/s] (NaN without one).
        amplitude_u: √2 RMS of the torque [N·m].
        hf_power: share of the torque's power above ``cutoff`` [0..1].
        cutoff: the cut-off [Hz].
    """

    start: float
    frequency: tuple[float, ...]
    amplitude_s: tuple[float, ...]
    amplitude_u: tuple[float, ...]
    hf_power: tuple[float, ...]
    cutoff: float = CUTOFF_HZ

    def as_dict(self) -> dict:
        return asdict(self)


def _spectrum(x: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray, float]:
    """Frequencies [Hz], power |X|² of the positive bins, and √2 RMS of detrended ``x``."""
    y = x - x.mean()
    amp = math.sqrt(2.0 * float(np.mean(y * y)))
    spec = np.fft.rfft(y)
    freqs = np.fft.rfftfreq(y.size, h)
    return freqs[1:], np.abs(spec[1:]) ** 2, amp


def _peak(freqs: np.ndarray, power: np.ndarray) -> float:
    """The dominant frequency, refined by a quadratic fit of log power around the peak; NaN
    when the peak is the lowest bin (a drift over the window, not an oscillation)."""
    i = int(np.argmax(power))
    if i == 0:
        return float("nan")
    if 0 < i < power.size - 1 and np.all(power[i - 1: i + 2] > 0):
        a, b, c = np.log(power[i - 1: i + 2])
        denom = a - 2 * b + c
        shift = 0.5 * (a - c) / denom if denom != 0 else 0.0
        step = freqs[1] - freqs[0]
        return float(freqs[i] + max(-0.5, min(0.5, shift)) * step)
    return float(freqs[i])


def oscillation(t: np.ndarray, u: np.ndarray, s: np.ndarray | None, settled_at: float,
                cutoff: float = CUTOFF_HZ) -> Oscillation:
    """The steady-state oscillation of one run.

    Args:
        t: sample times [s], (T,).
        u: torque [N·m], (T, n).
        s: sliding variable [rad/s], (T, n), or None.
        settled_at: when every joint had settled [s] (NaN: never; the window is then the
            second half of the run).
        cutoff: the cut-off of the high-frequency share [Hz].
    """
    n = u.shape[1]
    nan = float("nan")
    start = float(t[0] + 0.5 * (t[-1] - t[0]))
    if math.isfinite(settled_at):
        start = max(start, float(settled_at))
    k0 = int(np.searchsorted(t, start))
    if t.size - k0 < MIN_SAMPLES or not np.all(np.isfinite(u[k0:])):
        none = (nan,) * n
        return Oscillation(start, none, none, none, none, cutoff)
    h = float(t[1] - t[0])
    freq, amp_s, amp_u, hf = [], [], [], []
    for j in range(n):
        f, p, a = _spectrum(u[k0:, j], h)
        quiet = a < QUIET * (1.0 + abs(float(u[k0:, j].mean())))
        amp_u.append(0.0 if quiet else a)
        freq.append(nan if quiet else _peak(f, p))
        total = float(p.sum())
        hf.append(0.0 if quiet or total == 0 else float(p[f > cutoff].sum()) / total)
        if s is None:
            amp_s.append(nan)
        else:
            amp_s.append(_spectrum(s[k0:, j], h)[2])
    return Oscillation(start, tuple(freq), tuple(amp_s), tuple(amp_u), tuple(hf), cutoff)
