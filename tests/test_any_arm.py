"""Any arm: UR5, Panda (its seven arm joints) and the double pendulum, end to end, and
every listed arm with every built-in law.

Every controller settles the ``step`` scenario with the default gains derived from the mass
matrix along the path, the control period and the torque limits, on every listed arm (the
one exception, STSMC on Kinova at h = 0.01 s, is documented and warned about); tuning runs
(and improves) on a small swarm with per-joint gain vectors; continuous joints become
unbounded revolute joints with wrapped errors; the scene of a simulated run renders in the
browser.
"""

from __future__ import annotations

import numpy as np
import pytest

from arm3dof import available_robots, load_robot, load_scenario, run_experiment
from arm3dof.controllers import CONTROLLERS, Design
from arm3dof.controllers.gains import (
    default_caveat,
    default_gains,
    design_for,
    effective_inertia,
    tuning_bounds,
)
from arm3dof.exceptions import UnsupportedModel
from arm3dof.scenarios import resolve_scenario
from arm3dof.studies.pso import Objective, TuneConfig, tune

ROBOTS = ("ur5", "panda", "double_pendulum")
#: (controller, robot) pairs whose defaults do not settle the any-arm step within 10 s at
#: h = 0.01 s, and why (docs/controllers.md): the tanh-smoothed twisting term is weak near
#: the surface and Kinova's slowest mode under diagonal gains decays at about 0.6 1/s.
UNSETTLED_DEFAULTS = {("stsmc", "kinova")}
#: the settling time [s] the defaults are asked for on every listed arm (issue 21), and the
#: (controller, robot) pairs that take longer for a reason other than the coupling bound
#: (docs/controllers.md, "Defaults on every listed arm"): STSMC's smoothed twisting gain
#: falls off near the surface, and its cap is set on its largest value.
TARGET = 5.0
SLOW_DEFAULTS = {("stsmc", "double_pendulum")}


def coupling_bound(robot, h=0.01):
    """The shortest 2 % settling [s] diagonal gains can give the arm's slowest mode with its
    fastest stable at ``h`` (``8 h κ / RHO``, docs/controllers.md)."""
    setup = resolve_scenario(robot, load_scenario("step"))
    d = design_for(robot, setup.q0, passes=setup.passes)
    return 8 * h * (d.lam_max / d.lam_min) / Design.RHO


@pytest.fixture(scope="module", params=ROBOTS)
def robot(request):
    return load_robot(request.param)


def test_panda_is_reduced_to_its_seven_arm_joints():
    panda = load_robot("panda")
    assert panda.nv == 7
    assert set(panda.locked_joints) == {"panda_finger_joint1", "panda_finger_joint2"}
    with pytest.raises(UnsupportedModel, match="'panda_finger_joint2' mimics"):
        load_robot("panda", lock_joints=())  # a mimic joint would move freely
    assert load_robot("panda", lock_joints=["panda_finger_joint2"]).nv == 8
    two = load_robot("panda", joints=["panda_joint1", "panda_joint2"])
    assert two.joint_names == ["panda_joint1", "panda_joint2"]


@pytest.mark.parametrize("controller", ["pid", "smc", "stsmc"])
def test_every_controller_settles_a_step(robot, controller):
    sc = load_scenario("step").for_robot(robot)
    assert sc.n == robot.nv and sc.friction is None  # the thesis's friction is not carried over
    target = sc.reference.sample(np.array([0.0]))[0][0]
    np.testing.assert_allclose(target - np.array(sc.q0), 0.3)
    exp = run_experiment(robot, sc, [controller])
    res, m = exp.results[controller], exp.metrics[controller]
    assert not res.diverged.any()
    final_error = np.abs(res.e[0, -1])
    assert np.all(final_error <= 0.02 * 0.3), final_error
    assert all(np.isfinite(s.settling_time) for s in m.step), [s.settling_time for s in m.step]


def test_start_configuration_comes_from_the_srdf_and_stays_within_limits():
    panda = load_robot("panda")
    named = panda.named_configurations()
    sc = load_scenario("step").for_robot(panda)
    np.testing.assert_allclose(sc.q0, named["default"])
    q_ref = sc.reference.sample(np.array([0.0, 10.0]))[0]
    assert np.all(q_ref >= panda.lower) and np.all(q_ref <= panda.upper)
    # no SRDF: the middle of the limits where there are some, neutral elsewhere
    ur5 = load_robot("ur5")
    ur5_sc = load_scenario("step").for_robot(ur5)
    assert ur5_sc.q0 == tuple(ur5.named_configurations().get("default", ur5.neutral()))


def test_default_gains_scale_with_the_effective_inertia(robot):
    q0 = np.array(load_scenario("step").for_robot(robot).q0)
    m = effective_inertia(robot, q0)
    minv = np.linalg.inv(
        __import__("arm3dof").Dynamics(robot).mass_matrix(q0)[0])
    np.testing.assert_allclose(m, 1.0 / np.diag(minv))
    design = design_for(robot, q0)
    np.testing.assert_allclose(design.inertia, m)
    a, b = design.pd_rates()
    g = default_gains("pid", robot, q0, wn=10.0)
    capped = np.asarray(g["kp"]) < a * m * (1 - 1e-12)
    np.testing.assert_allclose(np.asarray(g["kp"])[~capped], (a * m)[~capped])
    np.testing.assert_allclose(g["kd"], b * m)
    # the fastest mode keeps the velocity loop inside its zero-order-hold limit (2)
    assert b * design.lam_max * 0.01 <= Design.RHO + 1e-12 < 2.0
    # and a 0.3 rad error asks no joint for more than its URDF effort
    effort = robot.effort
    limited = effort > 0
    assert np.all(np.asarray(g["kp"])[limited] * 0.3 <= effort[limited] * (1 + 1e-12))


def test_one_decoupled_joint_keeps_the_textbook_pd():
    """λ_min = λ_max = 1 (one joint of inertia d): Kp = d ωn², Kd = 2 ζ d ωn."""
    d = np.array([2.0, 0.5])
    kp, kd = Design(inertia=d).pd_gains()
    np.testing.assert_allclose(kp, d * 100.0)
    np.testing.assert_allclose(kd, d * 30.0)


def test_the_coupling_range_comes_from_the_path():
    kinova = load_robot("kinova")
    q0 = np.array(load_scenario("step").for_robot(kinova).q0)
    near = design_for(kinova, q0)
    far = design_for(kinova, q0, target=q0 + 0.6)
    assert 0 < far.lam_min <= near.lam_min < 1.0 < near.lam_max <= far.lam_max
    # a coupled arm: its slowest mode under diagonal gains is ~RHO / (2 h κ)
    kappa = near.lam_max / near.lam_min
    assert near.slowest_rate() == pytest.approx(Design.RHO / (2 * 0.01 * kappa), rel=1e-9)


@pytest.mark.parametrize("name", list(CONTROLLERS))
@pytest.mark.parametrize("arm", available_robots())
def test_defaults_settle_the_step_on_every_listed_arm(arm, name):
    robot = load_robot(arm)
    sc = load_scenario("step").for_robot(robot)
    exp = run_experiment(robot, sc, [name], on_divergence="mark")
    res, m = exp.results[name], exp.metrics[name]
    assert not res.diverged.any()
    settle = [s.settling_time for s in m.step]
    if (name, arm) in UNSETTLED_DEFAULTS:
        assert not all(np.isfinite(settle))  # still true? then drop it from the list
        assert default_caveat(name, design_for(robot, np.array(sc.q0))) is not None
        assert np.all(np.abs(res.e[0, -1]) < 0.5 * 0.3)  # converging, not settled
        return
    assert all(np.isfinite(settle)), settle
    assert max(settle) < sc.duration
    if (name, arm) in SLOW_DEFAULTS:
        assert max(settle) > TARGET  # still true? then drop it from the list
        fine = run_experiment(robot, sc.with_options(h=0.002), [name], on_divergence="mark")
        assert max(s.settling_time for s in fine.metrics[name].step) <= TARGET
    elif name != "ctc" and coupling_bound(robot) > TARGET:
        assert max(settle) > TARGET  # the bound holds: no diagonal gains settle it sooner
    else:
        assert max(settle) <= TARGET


def test_unsettled_defaults_are_warned_about_with_a_pointer_to_tune(caplog):
    kinova = load_robot("kinova")
    sc = load_scenario("step").for_robot(kinova).with_options(duration=0.5)
    with caplog.at_level("WARNING", logger="arm3dof.controllers.gains"):
        run_experiment(kinova, sc, ["stsmc"])
    assert "arm3dof tune stsmc --robot kinova" in caplog.text
    caplog.clear()
    with caplog.at_level("WARNING", logger="arm3dof.controllers.gains"):
        run_experiment(load_robot("ur5"), sc, ["stsmc"])
    assert "arm3dof tune" not in caplog.text


def test_thesis_preset_is_refused_on_another_robot(robot):
    from arm3dof.exceptions import ConfigError

    with pytest.raises(ConfigError, match="thesis"):
        run_experiment(robot, load_scenario("step"), ["smc"], gains="thesis")


@pytest.mark.parametrize("controller", ["pid", "stsmc"])
def test_tuning_runs_with_per_joint_vectors(robot, controller):
    sc = load_scenario("step").for_robot(robot).with_options(duration=2.0)
    lower, upper = tuning_bounds(controller, robot, np.array(sc.q0))
    assert lower.size == 3 * robot.nv  # per-joint gains, the dimension scales with n
    obj = Objective(robot, sc, controller, 0.05, backend="numpy")
    cfg = TuneConfig(controller, sc.name, 6, 3, 0, tuple(lower), tuple(upper), 0.05)
    result = tune(obj, cfg)
    assert all(b <= a for a, b in zip(result.history, result.history[1:], strict=False))
    assert np.isfinite(result.cost)
    assert len(result.gains[next(iter(result.gains))]) == robot.nv


def test_continuous_joints_wrap_their_error():
    kinova = load_robot("kinova")
    assert kinova.nq == kinova.nv == 6
    wrap = kinova.wrap_mask()
    assert wrap.sum() == len(kinova.continuous_joints) == 3
    sc = load_scenario("step").for_robot(kinova).with_options(duration=1.0)
    exp = run_experiment(kinova, sc, ["pid"])
    res = exp.results["pid"]
    assert np.all(np.abs(res.e[0][:, wrap]) <= np.pi)


@pytest.mark.browser
def test_simulated_mesh_robot_scene_renders(tmp_path):
    """The scene of a real (simulated) Panda run shows its meshes in headless Chromium."""
    from test_browser import ARTIFACTS, CHROMIUM, CHROMIUM_FLAGS, OpenScene, changed

    if not CHROMIUM.exists():
        pytest.skip(f"{CHROMIUM} is missing (run scripts/install_browser.sh)")
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        pytest.skip("playwright is not installed")
    from arm3dof.viz.scene import SceneTrack, write_scene_html

    panda = load_robot("panda")
    sc = load_scenario("step").for_robot(panda).with_options(duration=1.0)
    res = run_experiment(panda, sc, ["smc"]).results["smc"]
    path = write_scene_html(tmp_path / "panda.html", panda, res.t, [SceneTrack("SMC", res.q[0])],
                            q_ref=res.q_ref, fps=20.0)
    ARTIFACTS.mkdir(exist_ok=True)
    with sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=str(CHROMIUM), args=CHROMIUM_FLAGS,
                                     headless=True)
        try:
            page = OpenScene(browser, path)
            assert page.eval("viewer.animator.duration") == pytest.approx(1.0, abs=1e-4)
            page.show_time(1.0)
            shot = page.screenshot(ARTIFACTS / "scene_panda_run.png")
            page.set_arms_visible(False)
            empty = page.screenshot(ARTIFACTS / "scene_panda_no_arms.png")
            assert changed(shot, empty) > 0.01
            page.check_offline_and_clean(path)
            page.close()
        finally:
            browser.close()


def test_a_panda_urdf_loaded_as_a_user_would_is_warned_about_and_ctc_settles_it(caplog):
    """``--urdf panda.urdf`` (no SRDF, the first finger free) starts from the middle of the limits,
    where joints 1 and 3 are coaxial: under diagonal gains the slowest mode decays at about
    0.3 1/s at h = 0.01 s. Every diagonal law is warned about; computed torque settles; at
    h = 0.002 s the same defaults settle too."""
    from arm3dof.robots.catalog import erd_robots_dir

    root = erd_robots_dir()
    panda = load_robot(urdf=root / "panda_description/urdf/panda.urdf", package_dirs=[root])
    assert panda.nv == 8  # the second finger mimics the first: locked by default
    sc = load_scenario("step").for_robot(panda)
    design = design_for(panda, np.array(sc.q0))
    assert design.slowest_rate() < 0.5
    for name in CONTROLLERS:
        assert (default_caveat(name, design) is None) == (name == "ctc"), name
    with caplog.at_level("WARNING", logger="arm3dof.controllers.gains"):
        exp = run_experiment(panda, sc, ["smc", "ctc"])
    assert "arm3dof tune smc --robot panda" in caplog.text and "tune ctc" not in caplog.text
    settle = {n: np.array([s.settling_time for s in m.step]) for n, m in exp.metrics.items()}
    assert not np.all(np.isfinite(settle["smc"]))
    assert np.all(settle["ctc"] < 1.0)  # NaN (not settled) fails this too
    fine = run_experiment(panda, sc.with_options(h=0.002), ["smc"])
    assert np.all(np.array([s.settling_time for s in fine.metrics["smc"].step]) < sc.duration)
