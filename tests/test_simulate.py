"""The batched closed-loop simulator: time grid, result layout, RK4 plant, perturbations,
determinism, divergence (raise for one run, mark inside a batch), batch == runs alone."""

from __future__ import annotations

import dataclasses

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from arm3dof import PID, SMC, STSMC, load_gains, load_robot, load_scenario
from arm3dof.controllers import OpenLoop
from arm3dof.controllers.gains import tuning_bounds
from arm3dof.exceptions import ConfigError, Diverged
from arm3dof.model.dynamics import Dynamics
from arm3dof.model.perturbations import Disturbance, Friction, Pulse
from arm3dof.native.build import compiler
from arm3dof.simulate import simulate, time_grid
from arm3dof.simulate.references import Step
from arm3dof.simulate.result import SimResult

CLASSES = {"pid": PID, "smc": SMC, "stsmc": STSMC}
THESIS_ARM = load_robot("arm3dof")
# The native closed loop compiles in about a second per arm and law; it is only skipped
# where there is no C compiler.
NATIVE = compiler() is not None
BACKENDS = ["numpy", pytest.param("native", marks=pytest.mark.skipif(
    not NATIVE, reason="no C compiler here"))]
# a PID whose derivative gain makes RK4 at h = 0.01 s blow up within a few periods
DIVERGING_KD = 2000.0


@pytest.fixture(scope="module")
def dyn() -> Dynamics:
    return Dynamics(load_robot("arm3dof"))


@pytest.fixture(scope="module")
def step():
    return load_scenario("step")


def sim(dyn, ctrl, sc, **kw):
    """Simulate scenario ``sc`` with ``ctrl`` (keyword overrides win)."""
    opts = dict(duration=sc.duration, h=sc.h, substeps=sc.substeps, friction=sc.friction,
                disturbance=sc.disturbance, scenario=sc.name)
    opts.update(kw)
    return simulate(dyn, ctrl, sc.reference, np.array(sc.q0), np.array(sc.v0), **opts)


def thesis(dyn, name, **kw):
    return CLASSES[name](dyn, load_gains("thesis", name), **kw)


def pid_kd(dyn, kd):
    g = load_gains("thesis", "pid")
    return PID(dyn, {"kp": g["kp"], "ki": g["ki"], "kd": kd})


# -- time grid ----------------------------------------------------------------------------
def test_time_grid_is_whole_periods():
    t = time_grid(1.0, 0.1)
    assert t.shape == (11,)
    assert t[0] == 0.0
    np.testing.assert_allclose(np.diff(t), 0.1, rtol=1e-12)
    assert abs(t[-1] - 1.0) < 1e-12


@pytest.mark.parametrize(("duration", "h"), [(1.005, 0.01), (10.0, 0.003), (0.004, 0.01),
                                             (1.0, 0.0), (1.0, -0.01), (0.0, 0.01),
                                             (-1.0, 0.01), (float("nan"), 0.01),
                                             (1.0, float("inf"))])
def test_time_grid_rejects_bad_times(duration, h):
    with pytest.raises(ConfigError):
        time_grid(duration, h)


def test_simulate_rejects_partial_period(dyn, step):
    with pytest.raises(ConfigError, match="whole number"):
        sim(dyn, thesis(dyn, "smc"), step, duration=1.005)


@pytest.mark.parametrize("kw", [{"substeps": 0}, {"substeps": 1.5}, {"max_speed": 0.0},
                                {"h": 0.0}])
def test_simulate_rejects_bad_options(dyn, step, kw):
    with pytest.raises(ConfigError):
        sim(dyn, thesis(dyn, "smc"), step, duration=0.1, **kw)


def test_simulate_rejects_nonfinite_initial_state(dyn, step):
    with pytest.raises(ConfigError, match="finite"):
        simulate(dyn, thesis(dyn, "pid"), step.reference, np.array([5.0, np.nan, 1.0]),
                 duration=0.1)


def test_simulate_rejects_joint_count_mismatch(dyn):
    with pytest.raises(ConfigError):
        simulate(dyn, thesis(dyn, "pid"), Step([1.0, 2.0]), np.zeros(3), duration=0.1)


# -- the result ---------------------------------------------------------------------------
def test_result_layout_and_relations(dyn, step):
    ctrl = thesis(dyn, "smc")
    res = sim(dyn, ctrl, step, duration=1.0, joint_names=("a", "b", "c"))
    T = 101
    assert isinstance(res, SimResult)
    assert res.batch == 1
    assert res.t.shape == (T,) and res.t[0] == 0.0
    for name in ("q", "v", "u", "e", "s"):
        assert getattr(res, name).shape == (1, T, 3), name
    for name in ("q_ref", "v_ref", "a_ref"):
        assert getattr(res, name).shape == (T, 3), name
    assert res.diverged.shape == (1,) and not res.diverged[0]
    assert np.isnan(res.diverged_at[0])
    assert res.joint_names == ("a", "b", "c")
    assert res.controller == "smc" and res.scenario == "step" and res.h == 0.01
    # the initial state is the first sample, the reference is the step
    np.testing.assert_array_equal(res.q[0, 0], step.q0)
    np.testing.assert_array_equal(res.v[0, 0], 0.0)
    np.testing.assert_array_equal(res.q_ref, np.broadcast_to([6.0, 2.0, 3.0], (T, 3)))
    # e = q - q_ref and s = c e + (v - v_ref), sample by sample
    np.testing.assert_array_equal(res.e, res.q - res.q_ref[None])
    c = ctrl.gains["c"][0]
    np.testing.assert_allclose(res.s, c * res.e + (res.v - res.v_ref[None]), rtol=0,
                               atol=1e-12)


def test_result_arrays_are_read_only(dyn, step):
    res = sim(dyn, thesis(dyn, "stsmc"), step, duration=0.1)
    for name in ("t", "q", "v", "u", "e", "s", "q_ref", "diverged", "diverged_at"):
        with pytest.raises(ValueError):
            getattr(res, name)[..., 0] = 1.0


def test_pid_has_no_surface(dyn, step):
    assert sim(dyn, thesis(dyn, "pid"), step, duration=0.1).s is None


@pytest.mark.parametrize("name", sorted(CLASSES))
def test_recorded_torque_is_the_controller_on_the_recorded_state(dyn, step, name):
    """u[:, k] is what the controller computes from the state sampled at t[k]."""
    res = sim(dyn, thesis(dyn, name), step, duration=1.0)
    replay = thesis(dyn, name)
    replay.reset(res.h)
    for k in range(res.t.size):
        u, _ = replay.compute(res.q[:, k], res.v[:, k], res.q_ref[k], res.v_ref[k],
                              res.a_ref[k], False)
        np.testing.assert_allclose(u, res.u[:, k], rtol=1e-13, atol=1e-12)


# -- the plant integration ----------------------------------------------------------------
def _energy(robot, res):
    model, data = robot.model, robot.model.createData()
    dyn = Dynamics(robot)
    M = dyn.mass_matrix(res.q[0])
    kinetic = 0.5 * np.einsum("ti,tij,tj->t", res.v[0], M, res.v[0])
    potential = np.array([pin.computePotentialEnergy(model, data, q) for q in res.q[0]])
    return kinetic + potential


def test_rk4_conserves_energy_and_converges_with_substeps():
    """Open loop without friction conserves energy; the drift shrinks like RK4 (order 4)."""
    robot = load_robot("arm3dof")
    dyn = Dynamics(robot)
    drift = []
    for substeps in (1, 2, 4, 8):
        res = simulate(dyn, OpenLoop(dyn), Step([5.0, 1.0, 1.0]), np.array([5.0, 1.0, 1.0]),
                       duration=2.0, substeps=substeps)
        assert np.abs(res.v).max() > 1.0  # it really falls
        energy = _energy(robot, res)
        drift.append(np.abs(energy - energy[0]).max() / abs(energy[0]))
    assert drift[-1] < 1e-6
    for coarse, fine in zip(drift, drift[1:], strict=False):
        assert coarse / fine > 8.0  # halving the step: ~16x for order 4


def test_substeps_refine_the_closed_loop(dyn, step):
    runs = [sim(dyn, thesis(dyn, "smc"), step, duration=2.0, friction=None, substeps=s)
            for s in (1, 2, 4)]
    d12 = np.abs(runs[0].q - runs[1].q).max()
    d24 = np.abs(runs[1].q - runs[2].q).max()
    assert d12 > 0.0
    assert d24 < d12 / 4


# -- perturbations ------------------------------------------------------------------------
@pytest.mark.parametrize("name", sorted(CLASSES))
def test_friction_changes_the_response(dyn, step, name):
    with_f = sim(dyn, thesis(dyn, name), step)
    without = sim(dyn, thesis(dyn, name), step, friction=None)
    assert np.abs(with_f.q - without.q).max() > 1e-3  # [rad]: visible on a plot
    # a heavier friction changes it more
    heavy = sim(dyn, thesis(dyn, name), step, friction=step.friction.scaled(10.0))
    assert np.abs(heavy.q - without.q).max() > np.abs(with_f.q - without.q).max()


def test_without_friction_smc_removes_the_steady_state_error(dyn, step):
    """Exact model cancellation: only the plant's friction leaves an error at the end."""
    without = sim(dyn, thesis(dyn, "smc"), step, friction=None)
    with_f = sim(dyn, thesis(dyn, "smc"), step)
    assert np.abs(without.e[0, -1]).max() < 1e-9
    assert np.abs(with_f.e[0, -1]).max() > 1e-6


@pytest.mark.parametrize("name", sorted(CLASSES))
def test_disturbance_pulse_changes_the_response(dyn, step, name):
    dist = load_scenario("disturbance")
    quiet = sim(dyn, thesis(dyn, name), step)
    hit = sim(dyn, thesis(dyn, name), dist)
    diff = np.abs(hit.q[0] - quiet.q[0])
    window = (quiet.t >= 2.0) & (quiet.t <= 3.0)
    before = quiet.t < 2.0  # only the 0.1 N·m noise acts before the pulse
    assert diff[window].max() > 0.04  # [rad]: the 10 N·m pulse shows on a plot
    assert diff[window].max() > 10 * diff[before].max()
    # and it recovers: back within 2 % of the step at the end
    size = np.abs(np.subtract([6.0, 2.0, 3.0], step.q0))
    assert np.all(np.abs(hit.e[0, -1]) < 0.02 * size)


def test_pulse_alone_acts_only_from_its_start(dyn, step):
    pulse = Disturbance(pulses=(Pulse(amplitude=10.0, start=2.0, end=2.5),))
    quiet = sim(dyn, thesis(dyn, "stsmc"), step)
    hit = sim(dyn, thesis(dyn, "stsmc"), step, disturbance=pulse)
    upto = quiet.t <= 2.0 + 1e-12  # the state at 2.0 s is sampled before the pulse acts
    np.testing.assert_array_equal(hit.q[0, upto], quiet.q[0, upto])
    assert not np.array_equal(hit.q[0, ~upto][:1], quiet.q[0, ~upto][:1])


def test_same_seed_same_results_other_seed_differs(dyn):
    dist = load_scenario("disturbance")
    a = sim(dyn, thesis(dyn, "stsmc"), dist)
    b = sim(dyn, thesis(dyn, "stsmc"), load_scenario("disturbance"))
    for name in ("q", "v", "u", "s"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    other = sim(dyn, thesis(dyn, "stsmc"), dist.with_options(seed=1))
    assert not np.array_equal(a.q, other.q)
    again = sim(dyn, thesis(dyn, "stsmc"), dist.with_options(seed=1))
    np.testing.assert_array_equal(other.q, again.q)


def test_smooth_friction_law_is_close_to_sign(dyn, step):
    sign = sim(dyn, thesis(dyn, "smc"), step)
    smooth = sim(dyn, thesis(dyn, "smc"), step,
                 friction=dataclasses.replace(step.friction, law="smooth"))
    none = sim(dyn, thesis(dyn, "smc"), step, friction=None)
    d = np.abs(sign.q - smooth.q).max()
    assert 0 < d < np.abs(sign.q - none.q).max()


def test_friction_with_zero_coefficients_is_no_friction(dyn, step):
    a = sim(dyn, thesis(dyn, "pid"), step, friction=Friction(viscous=0.0, coulomb=0.0))
    b = sim(dyn, thesis(dyn, "pid"), step, friction=None)
    np.testing.assert_array_equal(a.q, b.q)


def test_wrapped_joint_takes_the_short_way_round(dyn, step):
    """A step of 2π on a continuous joint is no step at all; unwrapped, the joint travels."""
    target = np.array([5.0 + 2 * np.pi, 2.0, 3.0])
    wrap = np.array([True, False, False])
    kw = dict(duration=3.0, friction=None)
    wrapped = simulate(dyn, thesis(dyn, "smc"), Step(target), np.array(step.q0), wrap=wrap, **kw)
    assert not wrapped.diverged.any()
    assert np.abs(wrapped.q[0, :, 0] - 5.0).max() < 1e-2
    assert np.abs(wrapped.e[0, :, 0]).max() < 1e-2  # the recorded error is wrapped too
    plain = simulate(dyn, thesis(dyn, "smc"), Step(target), np.array(step.q0),
                     on_divergence="mark", **kw)
    assert plain.e[0, 0, 0] == pytest.approx(-2 * np.pi)
    assert np.nanmax(np.abs(plain.q[0, :, 0] - 5.0)) > 1.0  # sets off the long way round
    np.testing.assert_allclose(wrapped.q[0, -1, 1:], target[1:], atol=0.02)


# -- divergence ---------------------------------------------------------------------------
def test_single_run_divergence_raises_naming_the_time(dyn, step):
    with pytest.raises(Diverged) as info:
        sim(dyn, pid_kd(dyn, DIVERGING_KD), step)
    err = info.value
    assert 0.0 < err.time <= step.duration
    assert abs(err.time / step.h - round(err.time / step.h)) < 1e-9  # a control instant
    assert f"t = {err.time:.4g} s" in str(err)
    assert err.runs == [0]
    assert err.exit_code == 4


def test_single_run_divergence_can_be_marked(dyn, step):
    res = sim(dyn, pid_kd(dyn, DIVERGING_KD), step, on_divergence="mark")
    assert res.diverged[0] and np.isfinite(res.diverged_at[0])


def test_slow_speed_limit_counts_as_divergence(dyn, step):
    with pytest.raises(Diverged, match=r"\|v\| > 0.5"):
        sim(dyn, thesis(dyn, "smc"), step, max_speed=0.5)


@pytest.mark.parametrize("backend", BACKENDS)
def test_batch_marks_diverged_runs_and_the_others_carry_on(dyn, step, backend):
    g = load_gains("thesis", "pid")
    kd = np.array([[g["kd"]], [DIVERGING_KD], [2 * g["kd"]], [DIVERGING_KD / 4]])
    res = sim(dyn, PID(dyn, {"kp": g["kp"], "ki": g["ki"], "kd": kd}), step, backend=backend)
    assert res.batch == 4
    np.testing.assert_array_equal(res.diverged, [False, True, False, True])
    for b in (1, 3):
        k = int(round(res.diverged_at[b] / res.h))
        assert 0 < k < res.t.size
        assert res.t[k] == res.diverged_at[b]
        for name in ("q", "v", "u", "e"):
            arr = getattr(res, name)[b]
            assert np.all(np.isfinite(arr[:k])), name
            assert np.all(np.isnan(arr[k:])), name
        with pytest.raises(Diverged) as info:  # alone, it raises at the same time
            sim(dyn, pid_kd(dyn, float(kd[b, 0])), step, backend=backend)
        assert info.value.time == res.diverged_at[b]
    for b in (0, 2):
        assert np.isnan(res.diverged_at[b])
        alone = sim(dyn, pid_kd(dyn, float(kd[b, 0])), step, backend=backend)
        for name in ("q", "v", "u", "e"):
            np.testing.assert_array_equal(getattr(res, name)[b], getattr(alone, name)[0])
        single = res.run(b)
        assert single.batch == 1
        np.testing.assert_array_equal(single.q, alone.q)


def test_batch_divergence_can_raise_naming_the_runs(dyn, step):
    g = load_gains("thesis", "pid")
    kd = np.array([[g["kd"]], [DIVERGING_KD], [DIVERGING_KD]])
    with pytest.raises(Diverged) as info:
        sim(dyn, PID(dyn, {"kp": g["kp"], "ki": g["ki"], "kd": kd}), step,
            on_divergence="raise")
    assert info.value.runs == [1, 2]


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("name", sorted(CLASSES))
def test_batch_equals_runs_alone(dyn, name, backend):
    """Per-row gains and per-row initial states: each row is bit-identical to its run alone."""
    sc = load_scenario("disturbance").with_options(duration=2.0)
    cls = CLASSES[name]
    base = cls.gains_from_vector(cls(dyn, load_gains("thesis", name)).gains_as_vector(), 3)
    scale = np.array([[1.0], [0.8], [1.2]])
    gains = {g: v * scale for g, v in base.items()}
    q0 = np.array(sc.q0) + np.array([[0.0, 0.0, 0.0], [0.1, -0.1, 0.2], [-0.2, 0.1, 0.0]])
    res = simulate(dyn, cls(dyn, gains), sc.reference, q0, duration=sc.duration,
                   friction=sc.friction, disturbance=sc.disturbance, backend=backend)
    assert res.batch == 3 and not res.diverged.any()
    for b in range(3):
        alone = simulate(dyn, cls(dyn, {g: v[b] for g, v in gains.items()}), sc.reference,
                         q0[b], duration=sc.duration, friction=sc.friction,
                         disturbance=sc.disturbance, backend=backend)
        for attr in ("q", "v", "u"):
            np.testing.assert_array_equal(getattr(res, attr)[b], getattr(alone, attr)[0])


@pytest.mark.skipif(not NATIVE, reason="no C compiler here")
@pytest.mark.parametrize("name", sorted(CLASSES))
def test_native_and_numpy_plants_agree(dyn, name):
    sc = load_scenario("disturbance")
    runs = [sim(dyn, thesis(dyn, name), sc, substeps=2, backend=b) for b in ("numpy", "native")]
    np.testing.assert_allclose(runs[1].q, runs[0].q, rtol=0, atol=1e-9)
    np.testing.assert_allclose(runs[1].u, runs[0].u, rtol=1e-9, atol=1e-8)


def test_unknown_backend_is_a_config_error(dyn, step):
    with pytest.raises(ConfigError, match="backend"):
        sim(dyn, thesis(dyn, "pid"), step, duration=0.1, backend="cuda")


# -- property: within the PSO bounds, finite or a clean divergence, nothing else ----------
@settings(max_examples=8, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(name=st.sampled_from(sorted(CLASSES)),
       u=st.lists(st.floats(0.0, 1.0), min_size=4 * 9, max_size=4 * 9))
def test_gains_within_pso_bounds_give_finite_results_or_clean_divergence(dyn, name, u):
    cls = CLASSES[name]
    lower, upper = tuning_bounds(name, THESIS_ARM)
    p = lower.size
    x = lower + (upper - lower) * np.asarray(u[: 4 * p]).reshape(4, p)
    sc = load_scenario("step").with_options(duration=2.0)
    batch = sim(dyn, cls(dyn, cls.gains_from_vector(x, 3)), sc)
    assert batch.diverged.dtype == bool
    for b in range(4):
        try:
            alone = sim(dyn, cls(dyn, cls.gains_from_vector(x[b], 3)), sc)
        except Diverged as err:
            assert batch.diverged[b]
            assert batch.diverged_at[b] == err.time
            assert 0.0 < err.time <= sc.duration
            k = int(round(err.time / sc.h))
            assert np.all(np.isfinite(batch.q[b, :k])) and np.all(np.isnan(batch.q[b, k:]))
        else:
            assert not batch.diverged[b] and np.isnan(batch.diverged_at[b])
            for attr in ("q", "v", "u"):
                arr = getattr(alone, attr)
                assert np.all(np.isfinite(arr))
                np.testing.assert_array_equal(getattr(batch, attr)[b], arr[0])
            assert np.abs(alone.v).max() <= 1e3
