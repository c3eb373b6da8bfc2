"""Scenarios and gain presets: every shipped scenario loads and simulates, their contents
follow docs/model.md, unknown keys anywhere and malformed TOML are ConfigErrors, user files by
path, command-line overrides."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from arm3dof import load_gains, load_robot
from arm3dof.exceptions import ConfigError, InvalidGains, UnknownName
from arm3dof.model.perturbations import Disturbance, Friction
from arm3dof.scenarios import Scenario, available_scenarios, load_scenario
from arm3dof.simulate.references import Ramp, Setpoints, Sine
from arm3dof.studies.experiment import run_experiment

SPEC_SCENARIOS = {"step", "setpoint", "disturbance", "sine", "ramp", "openloop"}

#: a user scenario exercising every section (all keys valid)
FULL_TOML = """\
description = "a user scenario"
duration = 1.0
h = 0.01
substeps = 2
open_loop = false

[initial]
q = [5.0, 1.0, 1.0]
v = [0.0, 0.0, 0.0]

[reference]
kind = "step"
target = [5.5, 1.5, 2.0]

[friction]
viscous = 0.003
coulomb = [0.04, 0.04, 0.04]
law = "sign"
eps = 0.001

[[disturbance.pulse]]
amplitude = 5.0
start = 0.2
end = 0.4
joints = [0, 2]
shape = "half-sine"

[disturbance.noise]
amplitude = 0.1
kind = "gaussian"
joints = []
seed = 7
"""


@pytest.fixture(scope="module")
def robot():
    return load_robot("arm3dof")


def write(tmp_path: Path, text: str, name: str = "mine.toml") -> Path:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def insert_after(text: str, header: str, line: str) -> str:
    """``text`` with ``line`` added right after the line ``header`` (or at the top)."""
    if header == "":
        return line + "\n" + text
    assert header in text.splitlines()
    return text.replace(header + "\n", header + "\n" + line + "\n", 1)


# -- the shipped scenarios ----------------------------------------------------------------
def test_the_spec_scenarios_are_shipped():
    assert SPEC_SCENARIOS <= set(available_scenarios())
    assert "gains" not in available_scenarios()


@pytest.mark.parametrize("name", available_scenarios())
def test_every_shipped_scenario_loads_and_simulates(robot, name):
    sc = load_scenario(name)
    assert isinstance(sc, Scenario) and sc.name == name and sc.description
    assert sc.n == 3 and sc.duration > 0 and sc.h > 0 and sc.substeps >= 1
    exp = run_experiment(robot, sc, ["pid", "smc", "stsmc"])
    expected = {"openloop"} if sc.open_loop else {"pid", "smc", "stsmc"}
    assert set(exp.results) == expected
    for label, res in exp.results.items():
        assert not res.diverged.any(), label
        assert np.all(np.isfinite(res.q)) and np.all(np.isfinite(res.u)), label
        assert res.t.size == round(sc.duration / sc.h) + 1
        np.testing.assert_array_equal(res.q[0, 0], sc.q0)
        if not sc.open_loop:  # every controller tracks: small error over the last second
            last = res.t >= sc.duration - 1.0
            assert np.abs(res.e[0, last]).max() < 0.05, label


def test_step_scenario_is_the_thesis_step():
    sc = load_scenario("step")
    assert sc.q0 == (5.0, 1.0, 1.0) and sc.v0 == (0.0, 0.0, 0.0)
    assert (sc.duration, sc.h, sc.substeps) == (10.0, 0.01, 1)
    q_ref, v_ref, a_ref = sc.reference.sample(np.array([0.0, 5.0, 10.0]))
    np.testing.assert_array_equal(q_ref, [[6.0, 2.0, 3.0]] * 3)
    assert not v_ref.any() and not a_ref.any()
    assert sc.friction == Friction(viscous=(0.003,) * 3, coulomb=(0.04,) * 3)
    assert sc.disturbance is None and not sc.open_loop


def test_setpoint_scenario_jumps_at_five_seconds():
    sc = load_scenario("setpoint")
    assert isinstance(sc.reference, Setpoints)
    q_ref = sc.reference.sample(np.array([0.0, 4.99, 5.0, 10.0]))[0]
    np.testing.assert_array_equal(q_ref, [[6, 2, 3], [6, 2, 3], [7, 2.5, 3.5], [7, 2.5, 3.5]])


def test_disturbance_scenario_is_the_thesis_payload():
    sc = load_scenario("disturbance")
    assert isinstance(sc.disturbance, Disturbance)
    (pulse,) = sc.disturbance.pulses
    assert (pulse.amplitude, pulse.start, pulse.end) == (10.0, 2.0, 2.5)
    assert sc.disturbance.noise is not None and sc.disturbance.noise.amplitude == 0.1
    t = np.arange(1001) * 0.01
    tau_d = sc.disturbance.sample(t, 3)
    inside = (t >= 2.0) & (t < 2.5)
    assert np.all(np.abs(tau_d[inside] - 10.0) <= 0.1)
    assert np.all(np.abs(tau_d[~inside]) <= 0.1)
    assert np.abs(tau_d[~inside]).max() > 0.05  # the noise is there


def test_sine_ramp_and_openloop_scenarios():
    assert isinstance(load_scenario("sine").reference, Sine)
    assert isinstance(load_scenario("ramp").reference, Ramp)
    sc = load_scenario("openloop")
    assert sc.open_loop and sc.q0 == (5.0, 1.0, 1.0)
    for name in ("sine", "ramp"):  # they start on the initial configuration
        s = load_scenario(name)
        np.testing.assert_allclose(s.reference.sample(np.array([0.0]))[0][0], s.q0)


def test_openloop_scenario_falls(robot):
    exp = run_experiment(robot, load_scenario("openloop"), ["stsmc"])
    res = exp.results["openloop"]
    np.testing.assert_array_equal(res.u, 0.0)
    assert np.abs(res.q[0, -1] - res.q[0, 0]).max() > 1.0  # the arm falls [rad]


# -- gain presets -------------------------------------------------------------------------
def test_thesis_gains_are_the_spec_tables():
    st = load_gains("thesis", "stsmc")
    np.testing.assert_array_equal(st["k1"], [4.2638, 15, 18.7927])
    np.testing.assert_array_equal(st["k2"], [0.10440, 0.1, 0.6321])
    np.testing.assert_array_equal(st["c"], [5.5, 5.5021, 14.7123])
    smc = load_gains("thesis", "smc")
    np.testing.assert_array_equal(smc["eta"], [2.0011, 15.4403, 17.4387])
    np.testing.assert_array_equal(smc["k"], [2.5131, 16.8960, 1.9549])
    np.testing.assert_array_equal(smc["c"], [7.0617, 5.5, 10.9145])
    assert load_gains("thesis", "pid") == {"kp": 21.2747, "ki": 0.1, "kd": 4.2631}
    assert load_gains(None, "pid") == load_gains("thesis", "pid")


def test_user_gains_file(tmp_path, robot):
    path = write(tmp_path, "[smc]\neta = 1.0\nk = [2.0, 3.0, 4.0]\nc = 5.0\n", "g.toml")
    assert load_gains(path, "smc") == {"eta": 1.0, "k": [2.0, 3.0, 4.0], "c": 5.0}
    assert load_gains(str(path), "smc") == load_gains(path, "smc")
    with pytest.raises(ConfigError, match=r"no \[pid\] table"):
        load_gains(path, "pid")
    with pytest.raises(ConfigError, match="neither a preset"):
        load_gains(tmp_path / "missing.toml", "smc")


def test_unknown_gain_key_in_a_gains_file_is_an_error(tmp_path, robot):
    path = write(tmp_path, "[pid]\nkp = 1.0\nki = 0.1\nkd = 1.0\nkdd = 2.0\n", "g.toml")
    with pytest.raises(InvalidGains, match="kdd"):
        run_experiment(robot, load_scenario("step").with_options(duration=0.1), ["pid"],
                       gains=str(path))


# -- unknown keys and malformed files -----------------------------------------------------
@pytest.mark.parametrize(("header", "key"), [
    ("", "durations"),
    ("[initial]", "qq"),
    ("[reference]", "targets"),
    ("[friction]", "static"),
    ("[[disturbance.pulse]]", "amplitud"),
    ("[disturbance.noise]", "sigma"),
])
def test_unknown_key_anywhere_is_a_config_error_naming_it(tmp_path, header, key):
    load_scenario(write(tmp_path, FULL_TOML))  # the base file is valid
    text = insert_after(FULL_TOML, header, f"{key} = 1")
    with pytest.raises(ConfigError, match=repr(key).replace("[", r"\[")):
        load_scenario(write(tmp_path, text))


def test_unknown_disturbance_table_is_named(tmp_path):
    text = FULL_TOML + "\n[disturbance.payload]\nmass = 1.0\n"
    with pytest.raises(ConfigError, match="'payload'"):
        load_scenario(write(tmp_path, text))


def test_unknown_reference_kind_lists_the_kinds(tmp_path):
    text = FULL_TOML.replace('kind = "step"', 'kind = "stair"')
    with pytest.raises(UnknownName) as info:
        load_scenario(write(tmp_path, text))
    assert isinstance(info.value, ConfigError)
    for kind in ("step", "setpoints", "ramp", "sine"):
        assert kind in str(info.value)


def test_key_of_another_reference_kind_is_unknown(tmp_path):
    text = FULL_TOML.replace('target = [5.5, 1.5, 2.0]', 'target = [5.5, 1.5, 2.0]\nslope = 1.0')
    with pytest.raises(ConfigError, match="'slope'"):
        load_scenario(write(tmp_path, text))


@pytest.mark.parametrize("text", ["duration = \n", "[initial\nq = [1]\n", "q = [1, 2\n",
                                  'description = "unterminated\n'])
def test_malformed_toml_is_a_config_error(tmp_path, text):
    path = write(tmp_path, text)
    with pytest.raises(ConfigError, match="malformed TOML") as info:
        load_scenario(path)
    assert str(path) in str(info.value)


@pytest.mark.parametrize(("old", "new", "words"), [
    ("substeps = 2", "substeps = 0", "substeps"),
    ("substeps = 2", "substeps = 1.5", "substeps"),
    ("h = 0.01", "h = -0.01", "h"),
    ("duration = 1.0", 'duration = "long"', "duration"),
    ("open_loop = false", 'open_loop = "no"', "open_loop"),
    ("q = [5.0, 1.0, 1.0]", 'q = ["a", 1.0, 1.0]', "initial.q"),
    ("target = [5.5, 1.5, 2.0]", "target = [5.5, 1.5]", "reference.target"),
    ("viscous = 0.003", "viscous = -0.003", "friction"),
    ('law = "sign"', 'law = "stick"', "friction law"),
])
def test_invalid_values_are_config_errors(tmp_path, old, new, words):
    assert old in FULL_TOML
    with pytest.raises(ConfigError, match=words):
        load_scenario(write(tmp_path, FULL_TOML.replace(old, new)))


def test_missing_initial_positions(tmp_path):
    text = FULL_TOML.replace("q = [5.0, 1.0, 1.0]\n", "")
    with pytest.raises(ConfigError, match="needs q"):
        load_scenario(write(tmp_path, text))


@pytest.mark.parametrize(("old", "new", "words"), [
    ("joints = [0, 2]", 'joints = ["a"]', "pulse.joints"),
    ("joints = [0, 2]", "joints = 1", "pulse.joints"),
    ("joints = [0, 2]", "joints = [0.5]", "pulse.joints"),
    ("joints = []", 'joints = "all"', "noise.joints"),
    ("seed = 7", 'seed = "x"', "noise.seed"),
    ("seed = 7", "seed = 1.5", "noise.seed"),
    ('kind = "step"', "kind = []", "reference kind"),
])
def test_non_numeric_values_are_config_errors_naming_the_key(tmp_path, old, new, words):
    assert old in FULL_TOML
    with pytest.raises(ConfigError, match=words):
        load_scenario(write(tmp_path, FULL_TOML.replace(old, new, 1)))


@pytest.mark.parametrize(("old", "new", "words"), [
    ('shape = "half-sine"', 'shape = "square"', "shape"),
    ('kind = "gaussian"', 'kind = "pink"', "kind"),
    ("joints = [0, 2]", "joints = [0, 3]", "joints"),
])
def test_bad_disturbance_values_fail_by_the_time_it_runs(tmp_path, robot, old, new, words):
    with pytest.raises(ConfigError, match=words):
        sc = load_scenario(write(tmp_path, FULL_TOML.replace(old, new, 1)))
        run_experiment(robot, sc.with_options(duration=0.1), ["pid"])


@pytest.mark.parametrize("how", ["file", "argument"])
def test_negative_noise_seed_is_a_config_error(tmp_path, robot, how):
    with pytest.raises(ConfigError, match="seed"):
        if how == "file":
            sc = load_scenario(write(tmp_path, FULL_TOML.replace("seed = 7", "seed = -1")))
        else:
            sc = load_scenario("disturbance", seed=-1)
        run_experiment(robot, sc.with_options(duration=0.1), ["pid"])


# -- user files and names -----------------------------------------------------------------
def test_user_scenario_by_path(tmp_path, robot):
    path = write(tmp_path, FULL_TOML)
    for spec in (path, str(path)):
        sc = load_scenario(spec)
        assert sc.name == "mine" and sc.description == "a user scenario"
        assert (sc.duration, sc.h, sc.substeps) == (1.0, 0.01, 2)
        assert sc.friction.coulomb == (0.04,) * 3
        (pulse,) = sc.disturbance.pulses
        assert pulse.joints == (0, 2) and pulse.shape == "half-sine"
        assert sc.disturbance.noise.seed == 7 and sc.disturbance.noise.kind == "gaussian"
    exp = run_experiment(robot, load_scenario(path), ["smc"])
    res = exp.results["smc"]
    assert res.t.size == 101 and res.scenario == "mine"
    np.testing.assert_array_equal(res.q_ref[-1], [5.5, 1.5, 2.0])


def test_scalar_values_broadcast_to_the_joints(tmp_path):
    text = ("[initial]\nq = [5.0, 1.0, 1.0]\n[reference]\nkind = \"step\"\ntarget = 2.0\n"
            "[friction]\ncoulomb = 0.04\n")
    sc = load_scenario(write(tmp_path, text))
    np.testing.assert_array_equal(sc.reference.sample(np.array([0.0]))[0], [[2.0, 2.0, 2.0]])
    assert sc.friction.coulomb == (0.04,) * 3 and sc.friction.viscous == (0.0,) * 3
    assert (sc.duration, sc.h, sc.substeps) == (10.0, 0.01, 1)  # the defaults


def test_unknown_scenario_name_suggests_and_lists():
    with pytest.raises(UnknownName) as info:
        load_scenario("stpe")
    msg = str(info.value)
    assert "'stpe'" in msg and "Did you mean 'step'" in msg
    for name in SPEC_SCENARIOS:
        assert name in msg


def test_missing_toml_file_is_a_config_error(tmp_path):
    with pytest.raises(ConfigError, match="not found"):
        load_scenario(tmp_path / "nope.toml")


# -- overrides ----------------------------------------------------------------------------
def test_with_options_applies_h_and_substeps(robot):
    base = load_scenario("step")
    sc = base.with_options(h=0.005, substeps=3, duration=1.0)
    assert (sc.h, sc.substeps, sc.duration) == (0.005, 3, 1.0)
    assert (base.h, base.substeps, base.duration) == (0.01, 1, 10.0)  # a copy
    assert base.with_options() == base
    res = run_experiment(robot, sc, ["smc"]).results["smc"]
    assert res.h == 0.005 and res.t.size == 201
    np.testing.assert_allclose(np.diff(res.t), 0.005, rtol=1e-9)
    # the plant step matters: 3 substeps differ (slightly) from 1
    one = run_experiment(robot, sc.with_options(substeps=1), ["smc"]).results["smc"]
    assert 0 < np.abs(one.q - res.q).max() < 1e-3


@pytest.mark.parametrize("kw", [{"h": 0.0}, {"h": -0.01}, {"substeps": 0}, {"substeps": 2.0},
                                {"substeps": True}, {"duration": 0.0}, {"duration": "1"}])
def test_with_options_rejects_bad_values(kw):
    with pytest.raises(ConfigError):
        load_scenario("step").with_options(**kw)


@pytest.mark.parametrize("kw", [{"duration": 1.005}, {"h": 0.003}, {"h": 0.3}])
def test_duration_not_whole_periods_is_a_config_error(robot, kw):
    with pytest.raises(ConfigError, match="whole number"):
        sc = load_scenario("step").with_options(**kw)
        run_experiment(robot, sc, ["pid"])


def test_duration_not_whole_periods_in_a_file(tmp_path, robot):
    path = write(tmp_path, FULL_TOML.replace("duration = 1.0", "duration = 1.005"))
    with pytest.raises(ConfigError, match="whole number"):
        run_experiment(robot, load_scenario(path), ["pid"])


def test_seed_override_changes_only_unseeded_noise(tmp_path, robot):
    sc = load_scenario("disturbance")
    t = np.arange(101) * 0.01
    n0 = sc.disturbance.sample(t, 3)
    assert sc.with_options(seed=5).disturbance.noise.seed == 5
    assert not np.array_equal(sc.with_options(seed=5).disturbance.sample(t, 3), n0)
    np.testing.assert_array_equal(load_scenario("disturbance", seed=5).disturbance.sample(t, 3),
                                  sc.with_options(seed=5).disturbance.sample(t, 3))
    user = load_scenario(write(tmp_path, FULL_TOML))  # seed = 7 in the file wins
    assert user.with_options(seed=5).disturbance.noise.seed == 7
    assert load_scenario(write(tmp_path, FULL_TOML), seed=5).disturbance.noise.seed == 7


# -- another arm --------------------------------------------------------------------------
def test_for_robot_keeps_the_scenario_on_the_thesis_arms(robot):
    sc = load_scenario("step")
    assert sc.for_robot(robot) is sc
    assert sc.for_robot(load_robot("arm3dof-rods")) is sc


def test_for_robot_rebuilds_the_step_relative_to_the_start():
    arm = load_robot("double_pendulum")
    sc = load_scenario("step").for_robot(arm)
    assert sc.n == arm.nv == 2 and sc.robot == "double_pendulum"
    target = sc.reference.sample(np.array([0.0, sc.duration]))[0]
    np.testing.assert_allclose(target, [np.add(sc.q0, 0.3)] * 2)  # step.toml: offset 0.3
    assert sc.friction is None  # the thesis's coefficients belong to its 5 kg links
    assert sc.for_robot(arm) is sc
    res = run_experiment(arm, sc.with_options(duration=2.0), ["smc"]).results["smc"]
    assert not res.diverged.any() and res.q.shape[2] == 2


def test_unknown_any_arm_key_is_named_when_loaded(tmp_path):
    text = FULL_TOML + "\n[any_arm]\noffest = 0.5\n"
    with pytest.raises(ConfigError, match="'offest'"):
        load_scenario(write(tmp_path, text))


@pytest.mark.parametrize("robot", ["panda", "ur5", "double_pendulum"])
def test_an_excitation_for_another_joint_count_says_how_to_make_one(robot):
    """The shipped excitation has Fourier coefficients for the 3-DOF arm's joints: on an arm
    with another joint count the refusal names the scenario and the command that writes one
    (it used to say ``any_arm.start has 3 values``, a key the user never wrote)."""
    arm = load_robot(robot)
    with pytest.raises(ConfigError) as info:
        load_scenario("excite").for_robot(arm)
    msg = str(info.value)
    assert "'excite'" in msg and f"arm3dof excite --robot {robot}" in msg
    assert f"has {arm.nv}" in msg and "\n" not in msg
