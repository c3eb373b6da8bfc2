"""The NumPy zero-phase Butterworth filter is SciPy's ``butter`` + ``filtfilt``."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.signal import butter, filtfilt

from arm3dof.identify.lowpass import butterworth, zero_phase_lowpass


@pytest.mark.parametrize("order", [2, 4])
@pytest.mark.parametrize("wn", [0.02, 0.2, 0.4, 0.8])
def test_same_as_scipy(order, wn):
    b, a = butter(order, wn)
    b2, a2 = butterworth(order, wn)
    assert np.allclose(b2, b, rtol=1e-9, atol=1e-15) and np.allclose(a2, a, rtol=1e-9)
    x = np.cumsum(np.random.default_rng(order).normal(size=(300, 4)), axis=0)
    h = 0.01
    y = zero_phase_lowpass(x, h, wn / (2 * h), order)
    assert np.abs(y - filtfilt(b, a, x, axis=0)).max() < 1e-9 * np.abs(x).max()


def test_zero_phase_and_pass_band():
    t = np.arange(2000) * 0.01
    x = np.sin(2 * np.pi * 0.5 * t)[:, None]
    y = zero_phase_lowpass(x + 0.1 * np.sin(2 * np.pi * 40 * t)[:, None], 0.01, 10.0)
    assert np.abs(y - x)[100:-100].max() < 1e-3  # no delay, 40 Hz removed
