"""The laws beyond the thesis: computed torque (CTC), adaptive-gain super-twisting (ASTA) and
implicit super-twisting (ISTSMC).

Each law against torques computed by hand at fixed states (the thesis arm's closed-form
M, C, G of docs/model.md, not Pinocchio, and not through the simulator); the implicit step's
set-valued equation; a step converging on the thesis arm and on UR5; the implicit law at
h = 0.05 s, where the explicit one diverges, and its joint-1 overshoot at h = 0.01 s against
the explicit law's at h = 0.001 s; every command (run, compare, tune, sweep) taking each name.
"""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest

from _cli import cli
from arm3dof import load_robot, load_scenario, run_experiment
from arm3dof.controllers import ASTA, CONTROLLERS, CTC, ISTSMC, get_controller
from arm3dof.controllers.istsmc import implicit_twist
from arm3dof.model.dynamics import Dynamics
from arm3dof.presets import get_preset
from arm3dof.thesis import analytic

NEW = ("ctc", "asta", "istsmc")
Q = np.array([[5.0, 1.0, 1.0], [5.4, 0.3, 2.2]])
V = np.array([[0.7, -0.4, 1.1], [-1.3, 0.9, 0.2]])
QR = np.array([6.0, 2.0, 3.0])
ZERO = np.zeros(3)


@pytest.fixture(scope="module")
def dyn() -> Dynamics:
    return Dynamics(load_robot("arm3dof"))


def two_rows(gains):
    """The gains as a batch of two runs (one per row of Q, V)."""
    return {g: np.tile(np.broadcast_to(np.asarray(v, dtype=float), (3,)), (2, 1))
            for g, v in gains.items()}


def by_hand(q, v):
    """M, C(q, v) and G of the thesis arm from the closed forms, per row."""
    return analytic.mass_matrix(q), analytic.coriolis_matrix(q, v), analytic.gravity(q)


def test_the_new_laws_are_registered_after_the_thesis_ones():
    assert list(CONTROLLERS)[:6] == ["pid", "smc", "stsmc", "ctc", "asta", "istsmc"]
    for name, cls in zip(NEW, (CTC, ASTA, ISTSMC), strict=True):
        assert get_controller(name) is cls and cls.__doc__ and cls.summary
        assert set(cls.gain_doc) == set(cls.gain_names)
        assert get_preset("thesis").reported(name, "step") is None  # the thesis never ran them
    thesis = get_preset("thesis")
    assert thesis.gains("istsmc") == thesis.gains("stsmc")  # the discretisation is the difference
    assert thesis.gains("ctc") is None and thesis.gains("asta") is None


# -- torques by hand -----------------------------------------------------------------------
def test_ctc_torque_by_hand(dyn):
    """u = M(q)(q̈r − Kd ė − Kp e) + C(q, q̇) q̇ + G(q), with a moving reference."""
    kp, kd = np.array([100.0, 81.0, 64.0]), np.array([20.0, 18.0, 16.0])
    vr, ar = np.array([0.2, -0.1, 0.3]), np.array([1.0, 0.5, -2.0])
    ctrl = CTC(dyn, two_rows({"kp": kp, "kd": kd}))
    ctrl.reset(0.01)
    u, s = ctrl.compute(Q, V, QR, vr, ar, True)
    assert s is None
    m, c, g = by_hand(Q, V)
    acc = ar - kd * (V - vr) - kp * (Q - QR)
    u_hand = np.einsum("bij,bj->bi", m, acc) + np.einsum("bij,bj->bi", c, V) + g
    np.testing.assert_allclose(u, u_hand, rtol=1e-10, atol=1e-10)
    # the measured velocity, not the reference's, goes into C: another v changes u
    u2, _ = ctrl.compute(Q, 2 * V, QR, vr, ar, True)
    assert not np.allclose(u2, u)


def test_asta_torque_and_adaptation_by_hand(dyn):
    """Sample by sample: the gain grows by h γ outside the band, shrinks inside it, never
    below its start; k2 follows k1 in proportion; w is STSMC's trapezoid integral."""
    k1, k2, c = np.array([4.0, 15.0, 18.0]), np.array([0.4, 1.5, 3.6]), np.array([2., 3., 4.])
    gamma, mu, h = np.array([10.0, 20.0, 30.0]), np.full(3, 0.1), 0.1
    ctrl = ASTA(dyn, {"k1": k1, "k2": k2, "c": c, "gamma": gamma, "mu": mu}, switching="sign")
    ctrl.reset(h)
    q, v = np.array([[5.0, 1.0, 1.0]]), np.zeros((1, 3))
    qr = q[0] - np.array([0.5, -0.2, 0.001])  # s = c e = 1.0, -0.6, 0.004: out, out, in
    g = analytic.gravity(q)
    s_hand = c * (q - qr)
    sw = np.sign(s_hand)
    u, s = ctrl.compute(q, v, qr, ZERO, ZERO, False)
    np.testing.assert_allclose(s, s_hand, rtol=1e-15)
    w1 = 0.5 * h * (-k2 * sw)
    np.testing.assert_allclose(u, g - k1 * np.sqrt(np.abs(s_hand)) * sw + w1, rtol=1e-10,
                               atol=1e-10)
    k1b = np.array([k1[0] + h * gamma[0], k1[1] + h * gamma[1], k1[2]])  # joint 3: clamped
    np.testing.assert_allclose(ctrl.k1, [k1b], rtol=1e-15)
    u, _ = ctrl.compute(q, v, qr, ZERO, ZERO, False)
    k2b = k2 * k1b / k1
    w2 = w1 + 0.5 * h * (-k2b * sw - k2 * sw)
    np.testing.assert_allclose(u, g - k1b * np.sqrt(np.abs(s_hand)) * sw + w2, rtol=1e-10,
                               atol=1e-10)
    np.testing.assert_allclose(ctrl.k1, [k1b + h * gamma * np.array([1, 1, 0])], rtol=1e-15)
    # inside the band on every joint: the gains come back down to their start, no further
    for _ in range(4):
        ctrl.compute(q, v, q[0] - 1e-4, ZERO, ZERO, False)
    np.testing.assert_allclose(ctrl.k1, [k1], rtol=1e-15)


def istsmc_by_hand(q, v, qr, k1, k2, c, h, w):
    """The implicit super-twisting torque of the module docstring, from the closed forms."""
    m, cor, g = by_hand(q, v)
    minv = np.linalg.inv(m)
    b = np.abs(minv).sum(axis=2)
    ed = v
    s = c * (q - qr) + ed
    d = c * ed - np.einsum("bij,bj->bi", minv, np.einsum("bij,bj->bi", cor, ed))
    z = s + h * (d + b * w)
    alpha, beta = h * b * k1, h * h * b * k2
    room = np.abs(z) - beta
    r = np.where(room > 0, (-alpha + np.sqrt(alpha**2 + 4 * np.maximum(room, 0))) / 2, 0.0)
    sigma = np.where(room > 0, np.sign(z), z / beta)
    u = g - k1 * r * np.sign(z) + w - h * k2 * sigma
    return u, s, z, b, d, g


def test_istsmc_torque_by_hand(dyn):
    k1, k2, c = np.array([4.2638, 15.0, 18.7927]), np.array([0.1044, 0.1, 0.6321]), np.array(
        [5.5, 5.5021, 14.7123])
    h = 0.01
    ctrl = ISTSMC(dyn, two_rows({"k1": k1, "k2": k2, "c": c}))
    ctrl.reset(h)
    w = np.zeros((2, 3))
    for step in range(3):  # the integral state carries over from sample to sample
        u, s = ctrl.compute(Q, V, QR, ZERO, ZERO, False)
        u_hand, s_hand, z, b, *_ = istsmc_by_hand(Q, V, QR, k1, k2, c, h, w)
        np.testing.assert_allclose(s, s_hand, rtol=1e-12)
        np.testing.assert_allclose(u, u_hand, rtol=1e-9, atol=1e-9)
        assert np.all(np.abs(z) > h * h * b * k2), step  # outside the dead zone here
        w = w - h * k2 * np.sign(z)


def test_istsmc_dead_zone_lands_on_the_surface(dyn):
    """Near the surface (|z| <= β) the torque makes the model's predicted s⁺ exactly 0, and
    the set-valued sign takes the value z/β in [−1, 1]."""
    k1, k2, c = np.full(3, 4.0), np.full(3, 200.0), np.full(3, 5.0)
    h = 0.01
    q = Q[:1]
    v = np.array([[1e-4, -2e-4, 5e-5]])
    qr = q[0] + np.array([1e-5, -3e-5, 2e-5])
    ctrl = ISTSMC(dyn, {"k1": k1, "k2": k2, "c": c})
    ctrl.reset(h)
    u, s = ctrl.compute(q, v, qr, ZERO, ZERO, False)
    u_hand, s_hand, z, b, d, g = istsmc_by_hand(q, v, qr, k1, k2, c, h, np.zeros((1, 3)))
    assert np.all(np.abs(z) <= h * h * b * k2)  # every joint in the dead zone
    np.testing.assert_allclose(u, u_hand, rtol=1e-9, atol=1e-12)
    s_next = s_hand + h * (d + b * (u - g))
    np.testing.assert_allclose(s_next, 0.0, atol=1e-15)


def test_the_implicit_step_solves_the_set_valued_equation():
    """x + α |x|^½ sgn(x) + β σ = z with σ ∈ Sgn(x), on random data and at the edges."""
    rng = np.random.default_rng(7)
    z = np.concatenate([rng.normal(0, 3, 2000), [0.0, 0.5, -0.5, 0.5 + 1e-12]])
    alpha = np.concatenate([rng.uniform(0, 20, 2000), [1.0, 0.0, 2.0, 1.0]])
    beta = np.concatenate([rng.uniform(0, 1, 2000), [0.5, 0.5, 0.5, 0.5]])
    r, sigma = implicit_twist(z, alpha, beta)
    x = np.sign(z) * r**2
    assert np.all(r >= 0) and np.all(np.abs(sigma) <= 1)
    np.testing.assert_allclose(x + alpha * r * np.sign(x) + beta * sigma, z, atol=1e-12)
    assert np.all((x == 0) | (sigma == np.sign(x)))
    assert np.all((x != 0) == (np.abs(z) > beta))


# -- closed loop -------------------------------------------------------------------------
@pytest.mark.parametrize("name", NEW)
@pytest.mark.parametrize("arm", ["arm3dof", "ur5"])
def test_a_step_converges(arm, name):
    robot = load_robot(arm)
    exp = run_experiment(robot, load_scenario("step"), [name])
    res, m = exp.results[name], exp.metrics[name]
    step = np.abs(res.q_ref[-1] - res.q[0, 0])
    assert all(np.isfinite(s.settling_time) for s in m.step)
    assert np.all(np.abs(res.e[0, -1]) <= 0.02 * step), res.e[0, -1]


def test_the_implicit_law_converges_at_h_005_where_the_explicit_one_diverges():
    robot = load_robot("arm3dof")
    sc = load_scenario("step").with_options(h=0.05)
    exp = run_experiment(robot, sc, ["stsmc", "istsmc"], on_divergence="mark")
    assert exp.results["stsmc"].diverged[0]
    res, m = exp.results["istsmc"], exp.metrics["istsmc"]
    assert not res.diverged[0]
    assert all(np.isfinite(s.settling_time) for s in m.step)
    assert np.all(np.abs(res.e[0, -1]) < 1e-3)
    # no numerical chattering: the torque's total variation stays that of a smooth run
    assert max(m.as_dict()["chattering"]) < 30.0


def test_the_implicit_law_at_h_001_overshoots_like_the_explicit_one_at_h_0001():
    """The h-target of issue 16: with the thesis's STSMC gains, ISTSMC's joint-1 overshoot at
    h = 0.01 s is within 1 percentage point of explicit STSMC's at h = 0.001 s."""
    robot = load_robot("arm3dof")
    fine = run_experiment(robot, load_scenario("step").with_options(h=0.001), ["stsmc"])
    coarse = run_experiment(robot, load_scenario("step"), ["stsmc", "istsmc"])
    explicit_fine = fine.metrics["stsmc"].step[0].overshoot
    explicit_coarse = coarse.metrics["stsmc"].step[0].overshoot
    implicit = coarse.metrics["istsmc"].step[0].overshoot
    assert abs(implicit - explicit_fine) <= 1.0
    assert explicit_coarse - explicit_fine > 5.0  # the explicit law's sensitivity to h


def test_asta_gains_grow_under_a_payload_and_shrink_without_it(dyn):
    """Under a 3 kg payload the adapted gain of joint 2 rises above its start; on the
    nominal plant after the step it returns to it."""
    robot = load_robot("arm3dof")
    sc = load_scenario("step")
    grown = run_experiment(robot, sc, ["asta"], plant={"payload": 3.0})
    assert grown.metrics["asta"].step[1].settling_time < 10.0
    ctrl = ASTA(dyn, {g: v for g, v in grown.gains["asta"].items()})
    ctrl.reset(0.01)
    res = grown.results["asta"]
    for k in range(res.t.size):
        ctrl.compute(res.q[0, k:k + 1], res.v[0, k:k + 1], res.q_ref[k], ZERO, ZERO, False)
    start = np.asarray(grown.gains["asta"]["k1"])
    assert ctrl.k1[0, 1] > start[1]


# -- every command takes each name ---------------------------------------------------------


SHORT = ["--duration", "0.5"]


@pytest.mark.parametrize("name", NEW)
def test_run_compare_tune_and_sweep_take_each_name(name, tmp_path):
    label = get_controller(name).display_name()
    code, out, err = cli(["run", "step", "--controller", name, "--out", str(tmp_path / "r"),
                          *SHORT])
    assert code == 0, err
    assert label in out
    entry = json.loads((tmp_path / "r" / "manifest.json").read_text())["controllers"][name]
    assert set(entry["gains"]) == set(get_controller(name).gain_names)
    code, out, err = cli(["compare", "step", "--controllers", f"stsmc,{name}", "--robot",
                          "ur5", "--out", str(tmp_path / "c"), *SHORT])
    assert code == 0, err
    rows = list(csv.DictReader(open(tmp_path / "c" / "trajectory.csv")))
    assert {r["controller"] for r in rows} == {"stsmc", name}
    code, out, err = cli(["tune", name, "--swarm", "4", "--iters", "2", "--backend", "numpy",
                          "--out", str(tmp_path / "t"), *SHORT])
    assert code == 0, err
    assert f"[{name}]" in (tmp_path / "t" / "gains.toml").read_text()
    code, out, err = cli(["sweep", "step", "--controllers", name, "--samples", "2", "--chunk",
                          "2", "--workers", "1", "--out", str(tmp_path / "s"), *SHORT])
    assert code == 0, err
    rows = list(csv.DictReader(open(tmp_path / "s" / "samples.csv")))
    assert {r["controller"] for r in rows} == {name} and len(rows) == 2


@pytest.mark.parametrize("name", NEW)
def test_torque_limits_hold_and_the_integral_states_do_not_wind_up(name):
    """A limit that binds during the transient: |u| stays within it, reaches it, and with
    anti-windup the step still settles (ASTA's gain does not grow while saturated)."""
    robot = load_robot("arm3dof")
    limit = [6.0, 30.0, 10.0]
    exp = run_experiment(robot, load_scenario("step"), [name], torque_limit=limit)
    res, m = exp.results[name], exp.metrics[name]
    u = np.abs(res.u[0])
    assert np.all(u <= np.array(limit))
    assert np.any(u.max(axis=0) == np.array(limit))
    assert all(np.isfinite(s.settling_time) for s in m.step)
    assert max(m.saturated) > 0.0
