"""step_info_batch against step_info, row by row and to the bit, on many responses: steps up
and down, overshooting, not settling, flat, constant, non-finite, hitting a level exactly;
and the sweep's per-run step figures against the per-run functions."""

from __future__ import annotations

import math

import numpy as np
import pytest

from arm3dof.analysis.metrics import StepInfo, step_info, step_info_batch


def _responses(rng: np.random.Generator, T: int) -> tuple[np.ndarray, np.ndarray]:
    t = np.linspace(0.0, 5.0, T)
    rows, targets = [], []
    for k in range(400):
        y0, yf = rng.normal(0.0, 2.0), rng.normal(0.0, 2.0)
        kind = k % 10
        tau = rng.uniform(0.05, 3.0)
        zeta = rng.uniform(0.1, 1.5)
        wn = 1.0 / tau
        s = np.clip(zeta, 0.0, 0.999)
        wd = wn * math.sqrt(1.0 - s * s)
        shape = 1.0 - np.exp(-s * wn * t) * np.cos(wd * t)
        y = y0 + (yf - y0) * shape + rng.normal(0.0, 1e-3, T) * (kind == 3)
        if kind == 1:  # not settled at the end
            y[-3:] = yf + 0.5 * (yf - y0)
        elif kind == 2:  # diverged
            y[rng.integers(0, T):] = np.nan
        elif kind == 4:  # flat step
            yf = y0
        elif kind == 5:  # constant response
            y = np.full(T, y0)
        elif kind == 6:  # an infinity
            y[rng.integers(0, T)] = np.inf
        elif kind == 7:  # samples exactly on the 10 % / 90 % levels and the band edges
            y = np.round(y * 4) / 4
            y0 = float(y[0])
            yf = float(y[0] + 4 * (y[-1] - y[0]) / 4)
        elif kind == 8:  # wrapped joint: a jump of 2 pi mid-run
            y = y.copy()
            y[T // 2:] -= 2 * math.pi
        rows.append(y)
        targets.append(yf)
    return t, np.array(rows), np.array(targets)


def _same(a: float, b: float) -> bool:
    return (math.isnan(a) and math.isnan(b)) or (a == b and math.copysign(1, a)
                                                 == math.copysign(1, b))


@pytest.mark.parametrize(("T", "seed"), [(1001, 0), (57, 1), (2, 2), (1, 3)])
def test_batch_equals_step_info_bit_for_bit(T: int, seed: int):
    t, y, targets = _responses(np.random.default_rng(seed), T)
    batch = step_info_batch(t, y, targets)
    fields = StepInfo.__dataclass_fields__
    mismatches = []
    for b in range(y.shape[0]):
        one = step_info(t, y[b], float(targets[b]))
        for f in fields:
            if not _same(float(getattr(batch, f)[b]), getattr(one, f)):
                mismatches.append((b, f, float(getattr(batch, f)[b]), getattr(one, f)))
    assert mismatches == []
    if T > 10:  # the cases occur: finite but not settled, never rising to 90 %
        assert (np.isnan(batch.settling_time) & np.isfinite(y).all(axis=1)).any()
        assert (np.isnan(batch.rise_time) & np.isfinite(y).all(axis=1)).any()


def test_batch_scalar_target_and_bad_shapes():
    t = np.linspace(0, 1, 11)
    y = np.vstack([t, 2 * t])
    b = step_info_batch(t, y, 1.0)
    assert b.settling_time[0] == step_info(t, y[0], 1.0).settling_time
    with pytest.raises(ValueError):
        step_info_batch(t, y[:, :5], 1.0)
    with pytest.raises(ValueError):
        step_info_batch(t, t, 1.0)


def test_sweep_step_figures_equal_the_per_run_functions():
    from arm3dof.studies.sweep.chunk import _step_figures

    class Res:  # what _step_figures reads of a SimResult
        pass

    rng = np.random.default_rng(5)
    B, T, n = 60, 301, 3
    res = Res()
    res.t = np.linspace(0.0, 3.0, T)
    target = np.array([1.0, -0.5, 2.0])
    k0 = 20
    q = np.empty((B, T, n))
    for j in range(n):
        tau = rng.uniform(0.05, 2.0, (B, 1))
        q[:, :, j] = target[j] * (1 - np.exp(-np.maximum(res.t - res.t[k0], 0) / tau))
    q[::7, -2:, 1] += 1.0  # not settled
    q[::11, 100:, 2] = np.nan  # non-finite
    q[::13, :, 0] = q[::13, :, 0] + 1e-3 * rng.normal(size=(q[::13].shape[0], T))
    res.q = q
    res.q_ref = np.tile(target, (T, 1))
    settle, over = _step_figures(res, k0)
    t = res.t[k0:] - res.t[k0]
    for b in range(B):
        infos = [step_info(t, q[b, k0:, j], float(target[j])) for j in range(n)]
        times = [i.settling_time for i in infos]
        want_settle = math.nan if any(math.isnan(x) for x in times) else float(max(times))
        want_over = float(max(i.overshoot for i in infos))
        assert _same(float(settle[b]), want_settle) and _same(float(over[b]), want_over), b
    s2, o2 = _step_figures(res, None)
    assert np.isnan(s2).all() and np.isnan(o2).all()


@pytest.mark.parametrize(("T", "seed"), [(1001, 0), (57, 1), (2, 2), (1, 3)])
def test_settling_and_overshoot_equal_step_info_batch_bit_for_bit(T: int, seed: int):
    from arm3dof.analysis.metrics import settling_overshoot_batch

    t, y, targets = _responses(np.random.default_rng(seed), T)
    want = step_info_batch(t, y, targets)
    settle, over = settling_overshoot_batch(t, y, targets)
    for b in range(y.shape[0]):
        assert _same(float(settle[b]), float(want.settling_time[b])), b
        assert _same(float(over[b]), float(want.overshoot[b])), b
    with pytest.raises(ValueError):
        settling_overshoot_batch(t, y[:, :0], targets)


@pytest.mark.parametrize("n", [1, 2, 3, 6, 7, 8, 9])
def test_cost_and_iae_equal_numpys_sums_bit_for_bit(n: int):
    """cost_j adds its joints joint by joint and the trapezoids take dt in full: the bits
    of NumPy's ``sum(axis=2)`` and of the broadcast formula."""
    from types import SimpleNamespace

    from arm3dof.analysis.metrics import _trapz, cost_j, iae

    rng = np.random.default_rng(n)
    B, T = 16, 301
    scale = 10.0 ** rng.integers(-6, 4, (B, T, n))
    res = SimpleNamespace(t=np.linspace(0.0, 3.0, T), e=rng.normal(size=(B, T, n)) * scale,
                          u=rng.normal(size=(B, T, n)) * 50.0, diverged=np.zeros(B, bool))
    res.e[3, 100:] = np.nan
    def trapz(y: np.ndarray) -> np.ndarray:  # the formula, in time order
        dt = np.diff(res.t).reshape((-1,) + (1,) * (y.ndim - 2))
        return np.cumsum(dt * (0.5 * (y[:, 1:] + y[:, :-1])), axis=1)[:, -1]

    for w in (0.05, 0.3):
        want = trapz(np.abs(res.e).sum(axis=2)
                     + w * np.abs(res.u - res.u[:, -1:, :]).sum(axis=2))
        want = np.where(np.isfinite(want), want, np.inf)
        assert cost_j(res, w).tobytes() == want.tobytes()
    assert iae(res).tobytes() == trapz(np.abs(res.e)).tobytes()
    assert _trapz(np.abs(res.e[:, :1]), res.t[:1]).tobytes() == np.zeros((B, n)).tobytes()
