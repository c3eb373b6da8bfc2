"""Controllers: gain validation, broadcasting and batches, the PSO vector layout, switching
functions, the laws against hand-computed torques, the trapezoid integrals, the 'full' law,
torque limits, and closed-loop convergence of every controller with the thesis's gains."""

from __future__ import annotations

import numpy as np
import pytest

from arm3dof import PID, SMC, STSMC, load_gains, load_robot, load_scenario
from arm3dof.analysis.metrics import step_info
from arm3dof.controllers import CONTROLLERS, OpenLoop, get_controller, switch
from arm3dof.exceptions import InvalidGains, UnknownName
from arm3dof.model.dynamics import Dynamics
from arm3dof.simulate import simulate

CLASSES = {"pid": PID, "smc": SMC, "stsmc": STSMC}
ZERO = np.zeros(3)


@pytest.fixture(scope="module")
def dyn() -> Dynamics:
    return Dynamics(load_robot("arm3dof"))


@pytest.fixture(scope="module")
def step():
    return load_scenario("step")


def sim(dyn, ctrl, sc, **kw):
    opts = dict(duration=sc.duration, h=sc.h, substeps=sc.substeps, friction=sc.friction,
                disturbance=sc.disturbance)
    opts.update(kw)
    return simulate(dyn, ctrl, sc.reference, np.array(sc.q0), np.array(sc.v0), **opts)


def zero_gains(cls) -> dict[str, float]:
    return dict.fromkeys(cls.gain_names, 0.0)


# -- registry -----------------------------------------------------------------------------
def test_registry_holds_the_three_laws():
    assert {"pid", "smc", "stsmc"} <= set(CONTROLLERS)
    for name, cls in CLASSES.items():
        assert get_controller(name) is cls
        assert get_controller(name.upper()) is cls
        assert cls.name == name


def test_unknown_controller_lists_the_valid_ones():
    with pytest.raises(UnknownName) as info:
        get_controller("smcc")
    msg = str(info.value)
    assert "smcc" in msg and "'smc'" in msg  # the suggestion
    for name in CLASSES:
        assert name in msg


# -- gain validation ----------------------------------------------------------------------
@pytest.mark.parametrize("name", sorted(CLASSES))
def test_wrong_length_names_the_gain_and_what_is_allowed(dyn, name):
    cls = CLASSES[name]
    bad = cls.gain_names[1]
    gains = {**zero_gains(cls), bad: [1.0, 2.0]}
    with pytest.raises(InvalidGains) as info:
        cls(dyn, gains)
    msg = str(info.value)
    assert repr(bad) in msg and "2 values" in msg and "3" in msg


@pytest.mark.parametrize("name", sorted(CLASSES))
@pytest.mark.parametrize(("value", "words"), [(np.nan, "nan"), (np.inf, "inf"),
                                              (-0.5, ">= 0")])
def test_bad_value_names_the_gain_and_the_joint(dyn, name, value, words):
    cls = CLASSES[name]
    for gname in cls.gain_names:
        for joint in range(3):
            vec = [1.0, 1.0, 1.0]
            vec[joint] = value
            with pytest.raises(InvalidGains) as info:
                cls(dyn, {**zero_gains(cls), gname: vec})
            msg = str(info.value)
            assert repr(gname) in msg, msg
            assert f"joint {joint + 1}" in msg, msg
            assert words in msg, msg


def test_negative_gain_in_a_batch_row_names_the_joint(dyn):
    kp = np.ones((4, 3))
    kp[2, 1] = -1.0
    with pytest.raises(InvalidGains, match=r"'kp' of joint 2"):
        PID(dyn, {"kp": kp, "ki": 0.0, "kd": 0.0})


def test_missing_and_unknown_gains_are_named(dyn):
    with pytest.raises(InvalidGains, match=r"missing: \['kd'\]"):
        PID(dyn, {"kp": 1.0, "ki": 0.0})
    with pytest.raises(InvalidGains, match=r"unknown: \['kx'\]"):
        PID(dyn, {"kp": 1.0, "ki": 0.0, "kd": 0.0, "kx": 1.0})
    with pytest.raises(InvalidGains, match="not numeric"):
        PID(dyn, {"kp": "fast", "ki": 0.0, "kd": 0.0})


def test_batch_rows_must_agree(dyn):
    with pytest.raises(InvalidGains, match="rows"):
        SMC(dyn, {"eta": np.ones((2, 3)), "k": np.ones((3, 3)), "c": 1.0})
    with pytest.raises(InvalidGains, match=r"\(B, 3\)"):
        SMC(dyn, {"eta": np.ones((2, 2)), "k": 1.0, "c": 1.0})


@pytest.mark.parametrize("kw", [{"law": "exact"}, {"switching": "sigmoid"}, {"eps": 0.0},
                                {"eps": -1.0}, {"torque_limit": 0.0},
                                {"torque_limit": [1.0, -1.0, 1.0]}])
def test_bad_options_are_rejected(dyn, kw):
    with pytest.raises(InvalidGains):
        SMC(dyn, load_gains("thesis", "smc"), **kw)


def test_full_law_is_for_sliding_mode_only(dyn):
    with pytest.raises(InvalidGains, match="sliding"):
        PID(dyn, load_gains("thesis", "pid"), law="full")


# -- broadcasting and batches -------------------------------------------------------------
def test_scalar_gain_broadcasts_to_every_joint(dyn):
    c = PID(dyn, {"kp": 2.5, "ki": [0.1], "kd": [[3.0]]})
    assert c.batch == 1
    np.testing.assert_array_equal(c.gains["kp"], [[2.5, 2.5, 2.5]])
    np.testing.assert_array_equal(c.gains["ki"], [[0.1, 0.1, 0.1]])
    np.testing.assert_array_equal(c.gains["kd"], [[3.0, 3.0, 3.0]])


def test_batch_gains_set_the_batch_and_broadcast_the_others(dyn):
    eta = np.arange(12.0).reshape(4, 3)
    c = SMC(dyn, {"eta": eta, "k": [1.0, 2.0, 3.0], "c": 5.0})
    assert c.batch == 4
    np.testing.assert_array_equal(c.gains["eta"], eta)
    np.testing.assert_array_equal(c.gains["k"], np.tile([1.0, 2.0, 3.0], (4, 1)))
    np.testing.assert_array_equal(c.gains["c"], np.full((4, 3), 5.0))
    u, s = c.compute(np.tile([5.0, 1.0, 1.0], (4, 1)), np.zeros((4, 3)), np.array([6, 2, 3.0]),
                     ZERO, ZERO, False)
    assert u.shape == (4, 3) and s.shape == (4, 3)


def test_openloop_is_zero_torque(dyn):
    c = OpenLoop(dyn, batch=3)
    c.reset(0.01)
    u, s = c.compute(np.ones((3, 3)), np.ones((3, 3)), ZERO, ZERO, ZERO, False)
    np.testing.assert_array_equal(u, np.zeros((3, 3)))
    assert s is None


# -- the PSO vector -----------------------------------------------------------------------
def test_vector_layouts_follow_the_thesis_tables():
    assert STSMC.vector_layout(3) == [("k1", 3), ("k2", 3), ("c", 3)]
    assert SMC.vector_layout(3) == [("eta", 3), ("k", 3), ("c", 3)]
    assert PID.vector_layout(3) == [("kp", 1), ("ki", 1), ("kd", 1)]  # shared by the joints
    assert [cls.vector_size(3) for cls in (STSMC, SMC, PID)] == [9, 9, 3]
    assert SMC.vector_size(6) == 18 and PID.vector_size(6) == 3


@pytest.mark.parametrize("name", sorted(CLASSES))
def test_vector_round_trip(dyn, name):
    cls = CLASSES[name]
    p = cls.vector_size(3)
    x = np.random.default_rng(7).uniform(0.1, 20.0, (5, p))
    gains = cls.gains_from_vector(x, 3)
    assert list(gains) == list(cls.gain_names)
    ctrl = cls(dyn, gains)
    assert ctrl.batch == 5
    np.testing.assert_array_equal(ctrl.gains_as_vector(), x)
    # one vector alone is a batch of one
    np.testing.assert_array_equal(cls(dyn, cls.gains_from_vector(x[2], 3)).gains_as_vector(),
                                  x[2:3])


@pytest.mark.parametrize("name", sorted(CLASSES))
def test_per_joint_vector_round_trip(dyn, name):
    cls = CLASSES[name]
    assert cls.vector_layout(3, per_joint=True) == [(g, 3) for g in cls.gain_names]
    assert cls.vector_size(3, per_joint=True) == 9
    x = np.random.default_rng(3).uniform(0.1, 20.0, (4, 9))
    ctrl = cls(dyn, cls.gains_from_vector(x, 3, per_joint=True))
    np.testing.assert_array_equal(ctrl.gains_as_vector(per_joint=True), x)
    np.testing.assert_array_equal(ctrl.gains[cls.gain_names[1]], x[:, 3:6])


def test_vector_order_is_name_by_name():
    x = np.arange(9.0)
    g = STSMC.gains_from_vector(x, 3)
    np.testing.assert_array_equal(g["k1"], [[0, 1, 2]])
    np.testing.assert_array_equal(g["k2"], [[3, 4, 5]])
    np.testing.assert_array_equal(g["c"], [[6, 7, 8]])


def test_wrong_vector_length_explains_the_layout():
    with pytest.raises(InvalidGains) as info:
        SMC.gains_from_vector(np.ones(8), 3)
    msg = str(info.value)
    assert "9" in msg and "8" in msg and "eta[3]" in msg


# -- switching functions ------------------------------------------------------------------
def test_switching_functions():
    s = np.array([-2.0, -0.5, -0.1, 0.0, 0.25, 3.0])
    np.testing.assert_array_equal(switch(s, "sign", 0.5), [-1, -1, -1, 0, 1, 1])
    np.testing.assert_array_equal(switch(s, "sat", 0.5), [-1, -1, -0.2, 0, 0.5, 1])
    np.testing.assert_allclose(switch(s, "tanh", 0.5), np.tanh(s / 0.5), rtol=1e-15)
    # all three agree in sign and are bounded by 1
    for kind in ("sign", "sat", "tanh"):
        sw = switch(s, kind, 0.5)
        assert np.all(np.abs(sw) <= 1.0)
        np.testing.assert_array_equal(np.sign(sw), np.sign(s))


def test_default_boundary_layers_follow_the_appendix_code(dyn):
    assert SMC(dyn, load_gains("thesis", "smc")).eps == 0.9
    assert STSMC(dyn, load_gains("thesis", "stsmc")).eps == 0.6


# -- the laws against hand-computed torques -----------------------------------------------
Q = np.array([[5.2, 1.3, 0.7], [4.0, -0.5, 2.0]])
V = np.array([[0.3, -0.2, 0.5], [-1.0, 0.4, 0.1]])
QR = np.array([6.0, 2.0, 3.0])


def two_rows(gains):
    """The gains as a batch of two runs (one per row of Q, V)."""
    return {g: np.tile(np.broadcast_to(np.asarray(v, dtype=float), (3,)), (2, 1))
            for g, v in gains.items()}


@pytest.mark.parametrize("switching", ["sign", "tanh", "sat"])
def test_smc_torque_by_hand(dyn, switching):
    eta, k, c = np.array([2.0, 15.0, 17.0]), np.array([2.5, 17.0, 2.0]), np.array([7, 5.5, 11])
    ctrl = SMC(dyn, two_rows({"eta": eta, "k": k, "c": c}), switching=switching, eps=0.9)
    ctrl.reset(0.01)
    u, s = ctrl.compute(Q, V, QR, ZERO, ZERO, False)
    s_hand = c * (Q - QR) + V
    np.testing.assert_allclose(s, s_hand, rtol=1e-15)
    sw = {"sign": np.sign(s_hand), "tanh": np.tanh(s_hand / 0.9),
          "sat": np.clip(s_hand / 0.9, -1, 1)}[switching]
    u_hand = dyn.gravity(Q) - k * s_hand - eta * sw
    np.testing.assert_allclose(u, u_hand, rtol=1e-12, atol=1e-12)


def test_stsmc_torque_and_trapezoid_integral_by_hand(dyn):
    k1, k2, c = np.array([4.0, 15.0, 18.0]), np.array([0.5, 1.0, 2.0]), np.array([5.5, 5.5, 14])
    h = 0.1
    ctrl = STSMC(dyn, {"k1": k1, "k2": k2, "c": c}, switching="sign")
    ctrl.reset(h)
    q = np.array([[5.0, 1.0, 1.0]])
    # sign(s) = +, +, - gives term = -k2 sign(s) = -k2, -k2, +k2 and, by the trapezoid rule
    # from a zero previous sample, w = -h/2 k2, w - h k2, w + 0 = -0.5, -1.5, -1.5 (h k2)
    targets = [np.array([4.0, 0.0, 0.0]), np.array([4.0, 0.0, 0.0]), np.array([6.0, 2.0, 3.0])]
    w_hand = [-0.5 * h * k2, -1.5 * h * k2, -1.5 * h * k2]
    for qr, w in zip(targets, w_hand, strict=True):
        u, s = ctrl.compute(q, np.zeros((1, 3)), qr, ZERO, ZERO, False)
        sw = np.sign(s)
        u_hand = dyn.gravity(q) - k1 * np.sqrt(np.abs(s)) * sw + w
        np.testing.assert_allclose(u, u_hand, rtol=1e-12, atol=1e-12)


def test_pid_integral_is_trapezoidal_by_hand(dyn):
    """z_k = z_{k-1} + h/2 (e_k + e_{k-1}), e_{-1} = 0: errors 1, 2, 4 give 0.05, 0.2, 0.5."""
    h = 0.1
    ctrl = PID(dyn, {"kp": 0.0, "ki": [1.0, 2.0, 3.0], "kd": 0.0})
    ctrl.reset(h)
    q = np.array([[5.0, 1.0, 1.0]])
    for err, z in [(1.0, 0.05), (2.0, 0.2), (4.0, 0.5)]:
        u, s = ctrl.compute(q, np.zeros((1, 3)), q[0] - err, ZERO, ZERO, False)
        assert s is None
        np.testing.assert_allclose(dyn.gravity(q) - u, [[1.0 * z, 2.0 * z, 3.0 * z]],
                                   rtol=1e-12)
    ctrl.reset(h)  # a reset clears the integral and the previous sample
    u, _ = ctrl.compute(q, np.zeros((1, 3)), q[0] - 1.0, ZERO, ZERO, False)
    np.testing.assert_allclose(dyn.gravity(q) - u, [[0.05, 0.1, 0.15]], rtol=1e-12)


def test_position_error_wraps_on_continuous_joints(dyn):
    """With joint 1 marked continuous, an error of 2π − 0.1 rad is −0.1 rad."""
    ctrl = PID(dyn, {"kp": 10.0, "ki": 0.0, "kd": 0.0})
    q = np.array([[5.0, 1.0, 1.0]])
    q_ref = q[0] - np.array([2 * np.pi - 0.1, 2 * np.pi - 0.1, 0.3])
    ctrl.reset(0.01, wrap=np.array([True, False, False]))
    u, _ = ctrl.compute(q, np.zeros((1, 3)), q_ref, ZERO, ZERO, False)
    e = np.array([[-0.1, 2 * np.pi - 0.1, 0.3]])
    np.testing.assert_allclose(u, dyn.gravity(q) - 10.0 * e, rtol=1e-12, atol=1e-12)
    ctrl.reset(0.01)  # no wrap: the plain difference
    u, _ = ctrl.compute(q, np.zeros((1, 3)), q_ref, ZERO, ZERO, False)
    e = np.array([[2 * np.pi - 0.1, 2 * np.pi - 0.1, 0.3]])
    np.testing.assert_allclose(u, dyn.gravity(q) - 10.0 * e, rtol=1e-12, atol=1e-12)


def test_pid_torque_by_hand(dyn):
    kp, ki, kd = 21.0, 0.0, 4.0
    ctrl = PID(dyn, two_rows({"kp": kp, "ki": ki, "kd": kd}))
    ctrl.reset(0.01)
    u, _ = ctrl.compute(Q, V, QR, ZERO, ZERO, False)
    np.testing.assert_allclose(u, dyn.gravity(Q) - kp * (Q - QR) - kd * V, rtol=1e-12,
                               atol=1e-12)


def test_feedforward_of_a_moving_reference(dyn):
    """With zero gains the torque is M(q) θ̈r + C(q, θ̇) θ̇r + G(q)."""
    vr, ar = np.array([0.4, -0.3, 0.2]), np.array([1.0, 0.5, -2.0])
    ctrl = PID(dyn, two_rows(zero_gains(PID)))
    ctrl.reset(0.01)
    u, _ = ctrl.compute(Q, V, QR, vr, ar, True)
    M, C = dyn.mass_matrix(Q), dyn.coriolis_matrix(Q, V)
    hand = np.einsum("bij,j->bi", M, ar) + np.einsum("bij,j->bi", C, vr) + dyn.gravity(Q)
    np.testing.assert_allclose(u, hand, rtol=1e-11, atol=1e-11)


@pytest.mark.parametrize("name", ["smc", "stsmc"])
def test_full_law_adds_the_equivalent_control_term(dyn, name):
    """full − thesis = −M(q) (c ∘ ė), the term the Lyapunov argument needs."""
    cls = CLASSES[name]
    gains = load_gains("thesis", name)
    outs = {}
    for law in ("thesis", "full"):
        ctrl = cls(dyn, two_rows(gains), law=law)
        ctrl.reset(0.01)
        outs[law] = ctrl.compute(Q, V, QR, ZERO, ZERO, False)[0]
    c = np.asarray(gains["c"])
    hand = -np.einsum("bij,bj->bi", dyn.mass_matrix(Q), c * V)
    np.testing.assert_allclose(outs["full"] - outs["thesis"], hand, rtol=1e-11, atol=1e-11)


# -- closed loop --------------------------------------------------------------------------
def _within_two_percent(res, sc):
    size = np.abs(np.asarray(res.q_ref[-1]) - np.asarray(sc.q0))
    assert np.all(np.abs(res.e[0, -1]) < 0.02 * size)
    for j in range(3):
        info = step_info(res.t, res.q[0, :, j], float(res.q_ref[-1, j]))
        assert np.isfinite(info.settling_time) and info.settling_time < sc.duration


@pytest.mark.parametrize("name", sorted(CLASSES))
def test_thesis_gains_drive_the_step_within_two_percent(thesis_arm, step, name):
    dyn = Dynamics(thesis_arm.robot)
    res = sim(dyn, CLASSES[name](dyn, load_gains("thesis", name)), step)
    assert not res.diverged.any()
    _within_two_percent(res, step)


@pytest.mark.parametrize("name", ["smc", "stsmc"])
def test_full_law_differs_and_still_converges(dyn, step, name):
    cls = CLASSES[name]
    thesis = sim(dyn, cls(dyn, load_gains("thesis", name)), step)
    full = sim(dyn, cls(dyn, load_gains("thesis", name), law="full"), step)
    assert np.abs(full.q - thesis.q).max() > 1e-2  # [rad]: a different response
    _within_two_percent(full, step)


@pytest.mark.parametrize("switching", ["sign", "sat"])
@pytest.mark.parametrize("name", ["smc", "stsmc"])
def test_other_switching_functions_converge(dyn, step, name, switching):
    res = sim(dyn, CLASSES[name](dyn, load_gains("thesis", name), switching=switching), step)
    _within_two_percent(res, step)


@pytest.mark.parametrize("name", sorted(CLASSES))
def test_torque_limits_hold_to_the_last_sample(dyn, step, name):
    # joint 2 needs ~17.6 N·m to hold the arm at the target: 15 N·m binds to the very end
    limit = np.array([5.0, 15.0, 8.0])
    free = sim(dyn, CLASSES[name](dyn, load_gains("thesis", name)), step)
    assert np.all(np.abs(free.u).max(axis=(0, 1)) > limit)  # the limit will bind
    assert np.abs(free.u[0, -1, 1]) > limit[1]
    # without anti-windup: with it, PID stops integrating while joint 2 cannot hold the arm,
    # which then falls through the vertical pose and diverges (tests/test_saturation.py)
    res = sim(dyn, CLASSES[name](dyn, load_gains("thesis", name), torque_limit=limit,
                                 anti_windup=False), step)
    assert not res.diverged.any()
    u = res.u[0]
    assert np.all(np.abs(u) <= limit)
    np.testing.assert_array_equal(np.abs(u).max(axis=0), limit)  # reached on every joint
    assert np.abs(u[-1, 1]) == limit[1]  # still saturated at the last sample


def test_scalar_torque_limit(dyn, step):
    res = sim(dyn, SMC(dyn, load_gains("thesis", "smc"), torque_limit=12.0), step,
              duration=2.0, on_divergence="mark")
    u = res.u[np.isfinite(res.u)]
    assert np.abs(u).max() <= 12.0
    assert np.abs(u).max() == 12.0
