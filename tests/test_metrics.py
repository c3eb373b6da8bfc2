"""Metrics: MATLAB stepinfo conventions on hand-made signals (closed forms, interpolation,
mirroring), the cost J (4.25), IAE, peak torque and chattering on hand-computed results."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from arm3dof import SMC, load_gains, load_robot, load_scenario
from arm3dof.analysis.metrics import (
    RunMetrics,
    StepInfo,
    chattering,
    cost_j,
    iae,
    peak_torque,
    run_metrics,
    step_info,
)
from arm3dof.model.dynamics import Dynamics
from arm3dof.simulate import simulate
from arm3dof.simulate.result import SimResult


def first_order(tau: float, dt: float, duration: float) -> tuple[np.ndarray, np.ndarray]:
    t = np.arange(round(duration / dt) + 1) * dt
    return t, 1.0 - np.exp(-t / tau)


def tiny_result(t, e, u, diverged=None, q_ref=None, v_ref=None) -> SimResult:
    """A hand-made SimResult (B, T, n) with q = e + q_ref."""
    e, u = np.asarray(e, dtype=float), np.asarray(u, dtype=float)
    B, T, n = e.shape
    q_ref = np.zeros((T, n)) if q_ref is None else np.asarray(q_ref, dtype=float)
    v_ref = np.zeros((T, n)) if v_ref is None else np.asarray(v_ref, dtype=float)
    diverged = np.zeros(B, dtype=bool) if diverged is None else np.asarray(diverged)
    return SimResult(
        t=np.asarray(t, dtype=float), q=e + q_ref[None], v=np.zeros_like(e), u=u,
        q_ref=q_ref, v_ref=v_ref, a_ref=np.zeros((T, n)), e=e, s=None,
        diverged=diverged, diverged_at=np.where(diverged, t[-1], np.nan),
        joint_names=tuple(f"j{i + 1}" for i in range(n)),
    )


def same_step(a: StepInfo, b: StepInfo) -> None:
    """Equal step figures, NaN equal to NaN."""
    np.testing.assert_array_equal(dataclasses.astuple(a), dataclasses.astuple(b))


# -- step_info ----------------------------------------------------------------------------
@pytest.mark.parametrize("tau", [0.1, 0.5, 2.0])
def test_first_order_rise_and_settling_match_the_closed_form(tau):
    """y = 1 − e^(−t/τ): rise 10→90 % = τ ln 9, 2 % settling = τ ln 50."""
    dt = 0.01 * tau
    t, y = first_order(tau, dt, 10 * tau)
    info = step_info(t, y, 1.0)
    assert isinstance(info, StepInfo)
    # linear interpolation of a concave/convex exponential: error <= dt²/(8τ) per crossing
    tol = dt**2 / (4 * tau)
    assert abs(info.rise_time - tau * math.log(9)) < tol
    assert abs(info.settling_time - tau * math.log(50)) < tol
    assert info.overshoot == 0.0 and info.undershoot == 0.0
    assert info.peak == pytest.approx(y.max()) and info.peak_time == t[-1]


def test_crossings_are_interpolated_between_samples():
    """On a coarse grid the interpolated times beat the grid by far."""
    tau, dt = 1.0, 0.05
    t, y = first_order(tau, dt, 10.0)
    info = step_info(t, y, 1.0)
    assert abs(info.rise_time - math.log(9)) < 0.02 * dt
    assert abs(info.settling_time - math.log(50)) < 0.02 * dt
    # not snapped to the grid
    assert abs(info.settling_time / dt - round(info.settling_time / dt)) > 0.05


def test_piecewise_linear_signal_is_exact():
    """y = min(t, 1) sampled at kinks only: rise 0.1→0.9 = 0.8, settling at 0.98 exactly."""
    t = np.arange(0, 3.0001, 0.25)
    info = step_info(t, np.minimum(t, 1.0), 1.0)
    assert info.rise_time == pytest.approx(0.8, abs=1e-12)
    assert info.settling_time == pytest.approx(0.98, abs=1e-12)
    assert info.overshoot == 0.0 and info.undershoot == 0.0


def test_overshoot_settling_and_peak_by_hand():
    t = np.arange(6.0)
    y = np.array([0.0, 0.5, 1.2, 0.9, 1.0, 1.0])
    info = step_info(t, y, 1.0)
    assert info.overshoot == pytest.approx(20.0)
    assert info.undershoot == 0.0
    assert info.peak == 1.2 and info.peak_time == 2.0
    # 10 % between t = 0 and 1: 0.2; 90 % between 1 and 2: 1 + 0.4/0.7
    assert info.rise_time == pytest.approx(1 + 0.4 / 0.7 - 0.2)
    # last outside the 2 % band: t = 3 (error 0.1), inside at t = 4: 3 + 0.08/0.1
    assert info.settling_time == pytest.approx(3.8)


def test_undershoot_by_hand():
    t = np.arange(6.0)
    y = np.array([0.0, -0.1, 0.5, 1.0, 1.0, 1.0])
    info = step_info(t, y, 1.0)
    assert info.undershoot == pytest.approx(10.0)
    assert info.overshoot == 0.0
    # 10 %: between −0.1 (t=1) and 0.5 (t=2) -> 1 + 0.2/0.6; 90 %: 2 + 0.4/0.5
    assert info.rise_time == pytest.approx(2.8 - (1 + 1 / 3))
    assert info.settling_time == pytest.approx(2 + (0.5 - 0.02) / 0.5)


def test_second_order_overshoot_matches_the_closed_form():
    zeta, wn = 0.3, 4.0
    wd = wn * math.sqrt(1 - zeta**2)
    t = np.linspace(0.0, 10.0, 10001)
    y = 1 - np.exp(-zeta * wn * t) * (np.cos(wd * t) + zeta / math.sqrt(1 - zeta**2)
                                      * np.sin(wd * t))
    info = step_info(t, y, 1.0)
    expected = 100 * math.exp(-math.pi * zeta / math.sqrt(1 - zeta**2))
    assert info.overshoot == pytest.approx(expected, abs=1e-4)
    assert info.peak_time == pytest.approx(math.pi / wd, abs=1e-3)
    # settling: the last time the envelope-bounded response leaves the 2 % band; it is
    # later than the first peak and before the envelope e^(-ζ ωn t)/√(1−ζ²) is under 2 %
    bound = math.log(1 / (0.02 * math.sqrt(1 - zeta**2))) / (zeta * wn)
    assert math.pi / wd < info.settling_time <= bound


def test_never_settling_gives_nan():
    t, y = first_order(0.5, 0.01, 5.0)
    info = step_info(t, 0.9 * y, 1.0)  # stalls at 90 % of the step minus a bit
    assert math.isnan(info.settling_time)
    assert math.isnan(info.rise_time)  # never reaches 90 %
    # an oscillation still outside the band at the end does not settle either
    t = np.linspace(0, 10, 1001)
    y = 1 - np.exp(-0.1 * t) * np.cos(5 * t)
    assert math.isnan(step_info(t, y, 1.0).settling_time)


def test_leaving_the_band_at_the_last_sample_is_not_settled():
    t = np.arange(6.0)
    y = np.array([0.0, 1.0, 1.0, 1.0, 1.0, 1.1])
    assert math.isnan(step_info(t, y, 1.0).settling_time)


def test_nonfinite_response_gives_nan_everywhere():
    t = np.arange(4.0)
    info = step_info(t, np.array([0.0, 0.5, np.nan, 1.0]), 1.0)
    assert all(math.isnan(x) for x in (info.rise_time, info.settling_time, info.overshoot,
                                       info.undershoot))


def test_negative_step_is_mirrored():
    t = np.arange(6.0)
    y = np.array([0.0, -0.1, 0.5, 1.2, 0.95, 1.0])
    up = step_info(t, 5.0 + 2.0 * y, 7.0)
    down = step_info(t, 5.0 - 2.0 * y, 3.0)
    for name in ("rise_time", "settling_time", "overshoot", "undershoot", "peak_time"):
        assert getattr(down, name) == pytest.approx(getattr(up, name), abs=1e-12), name
    assert down.overshoot == pytest.approx(20.0) and down.undershoot == pytest.approx(10.0)
    assert down.peak == pytest.approx(5.0 - 2.0 * 1.2)  # the extreme in the step's direction


def test_explicit_initial_value():
    t = np.arange(6.0)
    y = np.array([0.5, 0.5, 1.0, 1.0, 1.0, 1.0])
    info = step_info(t, y, 1.0, y0=0.0)  # the step started from 0, not from y[0]
    assert info.rise_time == pytest.approx(1.8 - 0.0)  # 10 % already at t = 0
    assert step_info(t, y, 1.0).rise_time == pytest.approx(0.8)  # 0.55→0.95 in [1, 2]


def test_zero_step():
    info = step_info(np.arange(3.0), np.ones(3), 1.0)
    assert (info.rise_time, info.settling_time, info.overshoot, info.undershoot) == (0, 0, 0, 0)


@settings(max_examples=40, deadline=None, derandomize=True)
@given(tau=st.floats(0.05, 1.0), scale=st.floats(0.01, 100.0), sign=st.sampled_from([-1, 1]),
       offset=st.floats(-10.0, 10.0))
def test_step_figures_are_invariant_under_affine_maps(tau, scale, sign, offset):
    t, y = first_order(tau, 0.01, 5.0)
    ref = step_info(t, y, 1.0)
    a = sign * scale
    info = step_info(t, offset + a * y, offset + a)
    for name in ("rise_time", "settling_time"):  # (peak_time: the plateau's first sample)
        assert getattr(info, name) == pytest.approx(getattr(ref, name), rel=1e-9, abs=1e-9)
    assert info.overshoot == pytest.approx(ref.overshoot, abs=1e-9)
    assert info.undershoot == pytest.approx(ref.undershoot, abs=1e-9)
    assert abs(info.rise_time - tau * math.log(9)) < 0.01**2 / (4 * tau)


# -- cost and effort on a hand-made result ------------------------------------------------
T3 = np.array([0.0, 0.5, 1.0])
E = [[[1.0, -1.0], [0.5, 0.0], [0.0, 0.25]]]
U = [[[2.0, 0.0], [1.0, 1.0], [0.0, 3.0]]]


def test_cost_j_is_the_trapezoid_by_hand():
    """Σ|e| = 2, 0.5, 0.25; Σ|u − u(T)| = 5, 3, 0; w = 0.1: integrand 2.5, 0.8, 0.25;
    trapezoid with dt = 0.5: 0.25 (2.5 + 0.8) + 0.25 (0.8 + 0.25) = 1.0875."""
    res = tiny_result(T3, E, U)
    np.testing.assert_allclose(cost_j(res, w=0.1), [1.0875], rtol=1e-15)
    # w = 0: the integral of Σ|e| alone, 0.25 (2.5) + 0.25 (0.75)
    np.testing.assert_allclose(cost_j(res, w=0.0), [0.8125], rtol=1e-15)
    assert cost_j(res).shape == (1,)


def test_cost_j_of_a_diverged_run_is_infinite():
    e = np.array(E * 2)
    e[1, 2, 0] = np.nan
    res = tiny_result(T3, e, np.array(U * 2), diverged=[False, True])
    j = cost_j(res, w=0.1)
    assert j[0] == pytest.approx(1.0875) and j[1] == np.inf
    # marked diverged with finite samples is infinite too
    res = tiny_result(T3, np.array(E * 2), np.array(U * 2), diverged=[True, False])
    assert cost_j(res, w=0.1)[0] == np.inf


def test_iae_peak_and_chattering_by_hand():
    res = tiny_result(T3, E, U)
    # |e| joint 1: 1, 0.5, 0 -> 0.25 (1.5) + 0.25 (0.5) = 0.5; joint 2: 1, 0, 0.25 -> 0.3125
    np.testing.assert_allclose(iae(res), [[0.5, 0.3125]], rtol=1e-15)
    np.testing.assert_array_equal(peak_torque(res), [[2.0, 3.0]])
    # total variation / duration: joint 1: |1−2| + |0−1| = 2; joint 2: 1 + 2 = 3; T = 1 s
    np.testing.assert_allclose(chattering(res), [[2.0, 3.0]], rtol=1e-15)
    slow = tiny_result(2 * T3, E, U)  # the same variation over twice the time
    np.testing.assert_allclose(chattering(slow), [[1.0, 1.5]], rtol=1e-15)


def test_run_metrics_collects_the_figures():
    q_ref = np.ones((3, 2))
    res = tiny_result(T3, E, U, q_ref=q_ref)
    m = run_metrics(res, w=0.1)
    assert isinstance(m, RunMetrics)
    assert m.cost == pytest.approx(1.0875) and m.w == 0.1 and not m.diverged
    assert m.iae == pytest.approx((0.5, 0.3125))
    assert m.peak_torque == (2.0, 3.0) and m.chattering == pytest.approx((2.0, 3.0))
    assert m.joint_names == ("j1", "j2")
    for j in range(2):
        same_step(m.step[j], step_info(res.t, res.q[0, :, j], 1.0))
    assert math.isnan(m.step[1].settling_time)  # joint 2 ends 0.25 away from its target
    d = m.as_dict()
    assert d["cost"] == m.cost and d["step"][0]["rise_time"] == m.step[0].rise_time


def test_run_metrics_of_a_setpoint_change_use_the_last_segment():
    """Reference 0 -> 1 at t = 2: the figures of y = 0, 0.5, 1.2, 1.0 from t = 2 on."""
    t = np.arange(6.0)
    q_ref = np.array([[0.0], [0.0], [1.0], [1.0], [1.0], [1.0]])
    q = np.array([[[0.3], [0.0], [0.0], [0.5], [1.2], [1.0]]])
    res = tiny_result(t, q - q_ref[None], np.zeros_like(q), q_ref=q_ref)
    (info,) = run_metrics(res).step
    assert info.rise_time == pytest.approx(1 + 0.4 / 0.7 - 0.2)
    assert info.settling_time == pytest.approx(2 + 0.18 / 0.2)  # relative to the jump
    assert info.overshoot == pytest.approx(20.0) and info.undershoot == 0.0
    assert info.peak == 1.2 and info.peak_time == 4.0  # absolute


def test_run_metrics_of_a_moving_reference_have_no_step_figures():
    t = np.arange(4.0)
    q_ref = np.array([[0.0], [0.1], [0.2], [0.3]])
    res = tiny_result(t, np.zeros((1, 4, 1)) + 0.01, np.ones((1, 4, 1)), q_ref=q_ref,
                      v_ref=np.full((4, 1), 0.1))
    m = run_metrics(res)
    assert all(math.isnan(x) for x in dataclasses.astuple(m.step[0]))
    assert m.iae == pytest.approx((0.03,)) and math.isfinite(m.cost)


# -- on the simulator ---------------------------------------------------------------------
def test_sign_switching_chatters_far_more_than_tanh():
    dyn = Dynamics(load_robot("arm3dof"))
    sc = load_scenario("step")
    runs = {}
    for kind in ("tanh", "sign"):
        ctrl = SMC(dyn, load_gains("thesis", "smc"), switching=kind)
        runs[kind] = simulate(dyn, ctrl, sc.reference, np.array(sc.q0), duration=sc.duration,
                              friction=sc.friction)
    tanh, sign = chattering(runs["tanh"])[0], chattering(runs["sign"])[0]
    assert np.all(sign > 10 * tanh)
    # while the tracking errors are about the same
    assert np.all(np.abs(iae(runs["sign"]) - iae(runs["tanh"])) < 0.1 * iae(runs["tanh"]))


def test_metrics_of_a_simulated_batch_row_by_row():
    dyn = Dynamics(load_robot("arm3dof"))
    sc = load_scenario("step").with_options(duration=2.0)
    g = load_gains("thesis", "smc")
    ctrl = SMC(dyn, {"eta": g["eta"], "k": g["k"], "c": np.array([[1.0], [0.5]]) * g["c"]})
    res = simulate(dyn, ctrl, sc.reference, np.array(sc.q0), duration=sc.duration,
                   friction=sc.friction)
    j = cost_j(res, w=0.05)
    assert j.shape == (2,)
    for b in range(2):
        one = res.run(b)
        assert cost_j(one, w=0.05)[0] == j[b]
        a, c = run_metrics(res, w=0.05, b=b), run_metrics(one, w=0.05)
        for x, y in zip(a.step, c.step, strict=True):
            same_step(x, y)
        assert (a.cost, a.iae, a.chattering) == (c.cost, c.iae, c.chattering)
        # J >= its error part, which is the sum of the joints' IAE
        assert j[b] >= iae(one)[0].sum() - 1e-12
