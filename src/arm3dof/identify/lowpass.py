"""A zero-phase low-pass filter: a digital Butterworth filter run forward and backward.

The same filter as ``scipy.signal.butter(order, cutoff / nyquist)`` followed by
``scipy.signal.filtfilt(b, a, x, axis=0)`` with its defaults (odd extension of
3·(order + 1) samples at each end, the filter started in its steady state for the first
sample; Gustafsson, "Determining the initial states in forward-backward filtering", IEEE
Trans. Signal Processing 1996); ``tests/test_identify_lowpass.py`` checks the two agree.
Written in NumPy because importing ``scipy.signal`` costs more than an identification.

The filter: the analog Butterworth prototype's poles on the unit circle, scaled to the
pre-warped cut-off and mapped by the bilinear transform (Oppenheim & Schafer,
*Discrete-Time Signal Processing*, 3rd ed., 2010, section 7.1), all N zeros at z = −1.
"""

from __future__ import annotations

import numpy as np

__all__ = ["butterworth", "zero_phase_lowpass"]


def butterworth(order: int, wn: float) -> tuple[np.ndarray, np.ndarray]:
    """Coefficients ``(b, a)`` of a digital low-pass Butterworth filter of ``order`` with
    cut-off ``wn`` relative to the Nyquist frequency (0 < wn < 1)."""
    k = np.arange(1, order + 1)
    poles = np.exp(1j * np.pi * (2 * k + order - 1) / (2 * order))  # left half plane
    warped = 4.0 * np.tan(np.pi * wn / 2.0)  # pre-warped, sampling rate 2 (Nyquist 1)
    poles = poles * warped
    gain = warped**order
    zpoles = (4.0 + poles) / (4.0 - poles)
    gain = gain / np.real(np.prod(4.0 - poles))
    b = gain * np.real(np.poly(-np.ones(order)))
    a = np.real(np.poly(zpoles))
    return b, a


def _steady_state(b: np.ndarray, a: np.ndarray) -> np.ndarray:
    """Initial state of the transposed direct form for a unit step's steady state."""
    n = a.size
    companion = np.zeros((n - 1, n - 1))
    companion[0] = -a[1:]
    companion[1:, :-1] += np.eye(n - 2)
    return np.linalg.solve(np.eye(n - 1) - companion.T, b[1:] - a[1:] * b[0])


def _run(b: np.ndarray, a: np.ndarray, x: np.ndarray, z: np.ndarray) -> np.ndarray:
    """The filter (transposed direct form II) along axis 0 of x (T, m), state z (n−1, m)."""
    y = np.empty_like(x)
    z = z.copy()
    m = a.size - 1
    for t in range(x.shape[0]):
        xt = x[t]
        yt = b[0] * xt + z[0]
        for i in range(m - 1):
            z[i] = b[i + 1] * xt + z[i + 1] - a[i + 1] * yt
        z[m - 1] = b[m] * xt - a[m] * yt
        y[t] = yt
    return y


def zero_phase_lowpass(x: np.ndarray, h: float, cutoff: float, order: int = 4) -> np.ndarray:
    """Filter each column of ``x`` (T, m) forward and backward (zero phase, twice the
    order), sample step ``h`` [s], cut-off ``cutoff`` [Hz] below 1/(2h); needs T > 3·(order
    + 1)."""
    x = np.asarray(x, dtype=float)
    b, a = butterworth(order, cutoff * 2.0 * h)
    pad = 3 * (order + 1)
    ext = np.concatenate([2 * x[:1] - x[pad:0:-1], x, 2 * x[-1:] - x[-2:-pad - 2:-1]])
    zi = _steady_state(b, a)[:, None]
    y = _run(b, a, ext, zi * ext[0])
    y = _run(b, a, y[::-1], zi * y[-1])[::-1]
    return np.ascontiguousarray(y[pad:-pad])
