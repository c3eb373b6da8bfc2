"""Chattering with a cause: the actuator and sensor models, the steady-state oscillation
metrics, and the describing-function prediction — each against a case computed by hand or
the direction theory gives."""

from __future__ import annotations

import math

import numpy as np
import pytest

from arm3dof import Dynamics, get_controller, load_gains, load_robot, load_scenario, simulate
from arm3dof.analysis.metrics import run_metrics
from arm3dof.analysis.oscillation import oscillation
from arm3dof.exceptions import ConfigError
from arm3dof.scenarios import resolve_scenario, scenario_from_dict
from arm3dof.simulate.actuator import Actuator
from arm3dof.simulate.sensor import Sensor
from arm3dof.theory.describing import limit_cycle, loop, predict, static_df

ARM = load_robot("arm3dof")
DYN = Dynamics(ARM)
STEP = load_scenario("step")


def _run(name: str, duration: float = 4.0, **kw):
    cls = get_controller(name)
    switching = kw.pop("switching", "tanh")
    ctrl = cls(DYN, load_gains("thesis", name), switching=switching)
    return simulate(DYN, ctrl, STEP.reference, np.array(STEP.q0), duration=duration,
                    friction=STEP.friction, **kw)


# -- the actuator ----------------------------------------------------------------------------
def test_actuator_lag_is_the_exponential_of_a_first_order_system():
    act = Actuator(tau=0.02)
    tau0, u = np.array([[1.0, -2.0]]), np.array([[3.0, 0.0]])
    for t in (0.0, 0.005, 0.02, 0.1):
        expected = u - (u - tau0) * math.exp(-t / 0.02)
        np.testing.assert_allclose(act.response(tau0, u, t), expected, rtol=0, atol=1e-15)


def test_rate_limited_lag_matches_a_fine_integration():
    act = Actuator(tau=0.01, rate_limit=50.0)
    tau0, u = np.array([[0.0, 1.0, 0.0]]), np.array([[2.0, 0.8, -0.1]])
    dt, x = 1e-6, tau0.copy()
    for step in range(1, 40001):  # tau τ' = u − τ with |τ'| <= R, explicit Euler
        x = x + dt * np.clip((u - x) / 0.01, -50.0, 50.0)
        if step % 10000 == 0:
            np.testing.assert_allclose(act.response(tau0, u, step * dt), x, atol=2e-5)
    # joint 1 asks 200 N·m/s at first: it ramps at 50 until |u − τ| = R τa = 0.5
    assert act.response(tau0, u, 0.01)[0, 0] == pytest.approx(0.5)


def test_pure_rate_limiter_and_inactive_actuator():
    act = Actuator(rate_limit=10.0)
    out = act.response(np.zeros((1, 2)), np.array([[1.0, -0.05]]), 0.01)
    np.testing.assert_allclose(out, [[0.1, -0.05]])
    assert not Actuator().active
    plain = _run("smc", duration=0.5)
    same = _run("smc", duration=0.5, actuator=Actuator())
    np.testing.assert_array_equal(plain.q, same.q)
    assert same.tau is None
    lagged = _run("smc", duration=0.5, actuator=Actuator(tau=0.01))
    assert lagged.tau is not None and not np.allclose(lagged.q, plain.q)
    np.testing.assert_array_equal(lagged.tau[0, 0], lagged.u[0, 0])  # starts at the command


def test_actuator_values_are_checked():
    with pytest.raises(ConfigError, match="tau"):
        Actuator(tau=-1.0)
    with pytest.raises(ConfigError, match="rate_limit"):
        Actuator(rate_limit=0.0)


# -- the sensor --------------------------------------------------------------------------------
def test_encoder_quantises_and_the_difference_is_the_slope_of_the_counts():
    sen = Sensor(resolution=0.01, velocity="difference").start(
        np.zeros((1, 2)), np.zeros((1, 2)), 0.1)
    q1, v1 = sen.measure(np.array([[0.0149, -0.026]]), np.array([[9.0, 9.0]]))
    np.testing.assert_allclose(q1, [[0.01, -0.03]])
    np.testing.assert_allclose(v1, [[9.0, 9.0]])  # the first sample: the true speed
    q2, v2 = sen.measure(np.array([[0.0351, -0.026]]), np.zeros((1, 2)))
    np.testing.assert_allclose(q2, [[0.04, -0.03]])
    np.testing.assert_allclose(v2, [[0.3, 0.0]])  # (0.04 − 0.01) / 0.1


def test_levant_differentiator_recovers_a_sines_derivative():
    h, w = 1e-3, 2 * math.pi
    sen = Sensor(velocity="levant", lipschitz=1.2 * w**2, substeps=10).start(
        np.zeros((1, 1)), np.full((1, 1), w), h)
    errors = []
    for k in range(3000):
        t = k * h
        _, v = sen.measure(np.full((1, 1), math.sin(w * t)), np.zeros((1, 1)))
        if t > 0.5:
            errors.append(abs(float(v[0, 0]) - w * math.cos(w * (t - h))))
    assert max(errors) < 0.05 * w  # within 5 % of the speed's amplitude


def test_sensor_noise_is_seeded():
    def draw(seed):
        sen = Sensor(noise=1e-3, seed=seed).start(np.zeros((2, 3)), np.zeros((2, 3)), 0.01)
        return sen.measure(np.zeros((2, 3)), np.zeros((2, 3)))[0]

    np.testing.assert_array_equal(draw(4), draw(4))
    assert not np.array_equal(draw(4), draw(5))
    assert np.std(draw(4)) == pytest.approx(1e-3, rel=0.8)


def test_scenario_tables_are_parsed_checked_and_described():
    data = {"initial": {"q": [5.0, 1.0, 1.0]}, "reference": {"kind": "step",
            "target": [6.0, 2.0, 3.0]}, "actuator": {"tau": 0.02, "rate_limit": 500.0},
            "sensor": {"resolution": 0.001, "velocity": "difference"}}
    sc = scenario_from_dict(data, "chatter", seed=3)
    assert sc.actuator == Actuator(tau=0.02, rate_limit=500.0)
    assert sc.sensor == Sensor(resolution=0.001, velocity="difference", seed=3)
    text = resolve_scenario(ARM, sc).describe()
    assert "20 ms lag" in text and "500 N·m/s rate limit" in text
    assert "0.001 rad encoder" in text and "finite difference" in text
    with pytest.raises(ConfigError, match=r"\[actuator\]: unknown key"):
        scenario_from_dict({**data, "actuator": {"lag": 1}}, "x")
    with pytest.raises(ConfigError, match="velocity must be one of"):
        scenario_from_dict({**data, "sensor": {"velocity": "psychic"}}, "x")


# -- the oscillation metrics -----------------------------------------------------------------
def test_oscillation_of_a_known_signal():
    t = np.arange(0, 10.0 + 1e-9, 0.01)
    u = np.column_stack([3.0 + 2.0 * np.sin(2 * math.pi * 7.3 * t),
                         np.full_like(t, 5.0), 0.5 * t])
    osc = oscillation(t, u, None, settled_at=1.0)
    assert osc.start == 5.0  # never before half the run
    assert osc.frequency[0] == pytest.approx(7.3, abs=0.05)
    assert osc.amplitude_u[0] == pytest.approx(2.0, rel=0.01)
    assert osc.hf_power[0] < 0.01  # 7.3 Hz is below 10 Hz (leakage of the window aside)
    assert math.isnan(osc.frequency[1]) and osc.amplitude_u[1] == 0.0  # constant
    assert math.isnan(osc.frequency[2])  # a drift peaks in the lowest bin
    fast = oscillation(t, np.column_stack([np.sign(np.sin(2 * math.pi * 25 * t + 0.1))]),
                       None, settled_at=float("nan"))
    assert fast.hf_power[0] > 0.99 and fast.frequency[0] == pytest.approx(25.0, abs=0.1)


def test_an_actuator_lag_slows_and_grows_the_limit_cycle():
    """Relay-type SMC: a longer lag gives a slower cycle of larger amplitude (joint 3)."""
    cycles = [run_metrics(_run("smc", switching="sign",
                               actuator=Actuator(tau=ta))).oscillation for ta in (0.005, 0.05)]
    assert cycles[1].frequency[2] < cycles[0].frequency[2]
    assert cycles[1].amplitude_s[2] > cycles[0].amplitude_s[2]


def test_a_coarser_encoder_chatters_more_with_differenced_speed():
    amps = [run_metrics(_run("smc", sensor=Sensor(resolution=r, velocity="difference")))
            for r in (1e-4, 1e-3, 1e-2)]
    for joint in (1, 2):
        a = [m.oscillation.amplitude_u[joint] for m in amps]
        assert a[0] < a[1] < a[2]
        tv = [m.chattering[joint] for m in amps]
        assert tv[0] < tv[1] < tv[2]


# -- the describing function -------------------------------------------------------------------
def test_static_describing_functions_by_hand():
    for a in (0.1, 1.0, 7.0):
        assert static_df(np.sign, a) == pytest.approx(4 / (math.pi * a), rel=1e-5)
        assert static_df(lambda x: 2.5 * x, a) == pytest.approx(2.5, rel=1e-9)
    # saturation of slope 1 and level 1 at amplitude 2: (2/π)(asin(1/2) + (1/2)√(3/4))
    sat = static_df(lambda x: np.clip(x, -1, 1), 2.0)
    assert sat == pytest.approx(2 / math.pi * (math.asin(0.5) + 0.5 * math.sqrt(0.75)),
                                rel=1e-5)


def test_loop_by_hand_and_the_balance_holds_at_the_predicted_cycle():
    b, c, ta, h, w = 6.7, 10.9, 0.02, 0.01, 80.0
    expected = b * (1j * w + c) * np.exp(-1j * w * h / 2) / ((1j * w) ** 2 * (1 + 1j * w * ta))
    assert loop(w, b, c, ta, h) == pytest.approx(complex(expected))
    k, eta = 1.95, 17.4

    def gain(a, omega):
        return k + 4 * eta / (math.pi * a)

    cyc = limit_cycle(gain, b, c, ta, h)
    assert cyc is not None
    omega = 2 * math.pi * cyc.frequency
    assert abs(1 + gain(cyc.amplitude, omega) * loop(omega, b, c, ta, h)) < 1e-6
    # the relay's amplitude in closed form at that frequency: 4η / (π (1/|W| − k))
    assert cyc.amplitude == pytest.approx(
        4 * eta / (math.pi * (1 / abs(loop(omega, b, c, ta, h)) - k)), rel=1e-6)
    # a boundary layer bounds the law's gain (k + η/ε at most): with a short lag the loop
    # gain stays below 1 where the phase is −180°, and no cycle is predicted
    def layer(a, omega):
        return k + eta * static_df(lambda x: np.tanh(x / 0.9), a)

    assert limit_cycle(layer, b, c, 0.005, h) is None
    assert limit_cycle(layer, b, c, 0.05, h) is not None  # a long lag brings it back


def test_the_prediction_is_close_to_the_simulated_cycle():
    """SMC (sign) with a 50 ms lag: joint 3's predicted and simulated cycles agree to 30 %."""
    ctrl = get_controller("smc")(DYN, load_gains("thesis", "smc"), switching="sign")
    (pred,) = [predict(ctrl, np.array(STEP.reference.targets[0]), 0.05, 0.01)]
    assert pred is not None and pred[2] is not None
    measured = run_metrics(_run("smc", switching="sign", actuator=Actuator(tau=0.05)))
    osc = measured.oscillation
    assert pred[2].amplitude == pytest.approx(osc.amplitude_s[2], rel=0.3)
    assert pred[2].frequency == pytest.approx(osc.frequency[2], rel=0.3)
    pid = get_controller("pid")(DYN, load_gains("thesis", "pid"))
    assert predict(pid, np.zeros(3), 0.05, 0.01) is None  # no describing function
