"""The MuJoCo plant from a scenario's ``[plant]`` table and ``--plant mujoco``: every
command runs on it (thesis arm and UR5), the MuJoCo keys are refused on the Pinocchio plant,
and the Python API and the CLI give the same J."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import numpy as np
import pytest

from _cli import cli
from arm3dof import load_robot, load_scenario
from arm3dof.exceptions import ConfigError
from arm3dof.model.mismatch import PlantChange, parse_plant_table
from arm3dof.studies.experiment import run_experiment

pytest.importorskip("mujoco")

SHORT = ["--duration", "0.5"]


def _metrics(out: Path) -> dict:
    return json.loads((out / "metrics.json").read_text())


def _manifest(out: Path) -> dict:
    return json.loads((out / "manifest.json").read_text())


# -- [plant] keys ---------------------------------------------------------------------------
def test_plant_table_takes_the_engine_and_its_keys():
    change = parse_plant_table({"engine": "mujoco", "armature": [0.1, 0.2, 0.3],
                                "damping": 0.5, "limits": True, "motor_lag": 0.004})
    assert change.engine == "mujoco" and not change.is_nominal
    opts = change.mujoco
    assert opts is not None
    assert opts.armature == (0.1, 0.2, 0.3) and opts.damping == 0.5 and opts.limits
    assert opts.motor_lag == 0.004 and opts.frictionloss == 0.0
    table = change.as_dict()
    assert table["engine"] == "mujoco" and table["armature"] == [0.1, 0.2, 0.3]
    assert parse_plant_table(table) == change  # the manifest's table reads back
    assert "armature" in change.engine_words() and "MuJoCo" in change.engine_words()
    hash(change)


def test_the_pinocchio_plants_table_is_unchanged():
    nominal = parse_plant_table({"payload": 1.0})
    assert nominal.engine == "pinocchio" and nominal.mujoco is None
    assert nominal.as_dict() == {"payload": 1.0, "mass_scale": 1.0, "friction_scale": 1.0}
    assert PlantChange().is_nominal and PlantChange(engine="pinocchio").is_nominal
    assert nominal.engine_words() == ""


@pytest.mark.parametrize("table, match", [
    ({"armature": 0.1}, r"armature: only the MuJoCo plant takes this key"),
    ({"engine": "pinocchio", "damping": 0.1, "limits": True},
     r"damping, limits: only the MuJoCo plant takes these keys.*pinocchio plant does not"),
    ({"engine": "bullet"}, r"engine must be one of pinocchio, mujoco"),
    ({"engine": "mujoco", "armature": -1}, r"armature must be"),
    ({"engine": "mujoco", "motor_lag": "fast"}, r"motor_lag must be"),
    ({"engine": "mujoco", "armatur": 0.1}, r"unknown key"),
])
def test_plant_table_refusals(table, match):
    with pytest.raises(ConfigError, match=match):
        parse_plant_table(table)


def test_without_mujoco_one_line_says_which_extra(monkeypatch):
    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec",
                        lambda name, *a: None if name == "mujoco" else real(name, *a))
    with pytest.raises(ConfigError, match=r'pip install "arm3dof\[mujoco\]"') as err:
        parse_plant_table({"engine": "mujoco"})
    assert "\n" not in str(err.value)


def test_a_scenario_file_with_the_mujoco_plant(tmp_path):
    src = tmp_path / "mj.toml"
    import arm3dof.scenarios as scenarios

    step = (Path(scenarios.__file__).parent / "step.toml").read_text(encoding="utf-8")
    src.write_text(step.replace("duration = 10.0", "duration = 0.5")
                   + '\n[plant]\nengine = "mujoco"\narmature = 0.2\n', encoding="utf-8")
    code, _, err = cli(["run", str(src), "--controllers", "pid", "--out",
                        str(tmp_path / "a")])
    assert code == 0, err
    plant = _manifest(tmp_path / "a")["plant"]
    assert plant["engine"] == "mujoco" and plant["armature"] == 0.2
    # the same step with the options on the command line gives the same J
    code, _, err = cli(["run", "step", "--controllers", "pid", "--duration", "0.5",
                        "--plant", "mujoco", "--armature", "0.2", "--out",
                        str(tmp_path / "b")])
    assert code == 0, err
    assert _metrics(tmp_path / "a")["pid"]["cost"] == _metrics(tmp_path / "b")["pid"]["cost"]


# -- the commands ---------------------------------------------------------------------------
@pytest.mark.parametrize("robot, law", [("arm3dof", "stsmc"), ("ur5", "pid")])
def test_run_on_mujoco_gives_the_apis_j(tmp_path, robot, law):
    code, _, err = cli(["run", "step", "--robot", robot, "--controllers", law, *SHORT,
                        "--plant", "mujoco", "--out", str(tmp_path / "m")])
    assert code == 0, err
    j_cli = _metrics(tmp_path / "m")[law]["cost"]
    assert _manifest(tmp_path / "m")["plant"]["engine"] == "mujoco"
    arm = load_robot(robot)
    exp = run_experiment(arm, load_scenario("step").with_options(duration=0.5), [law],
                         plant={"engine": "mujoco"})
    assert exp.results[law].backend == "mujoco"
    assert exp.metrics[law].cost == j_cli
    # the Pinocchio plant: close (the same rigid body) but another engine
    pin_exp = run_experiment(arm, load_scenario("step").with_options(duration=0.5), [law])
    assert pin_exp.results[law].backend in ("native", "numpy")
    j_pin = pin_exp.metrics[law].cost
    assert j_pin != j_cli and abs(j_pin - j_cli) < 1e-2 * j_pin


def test_armature_on_the_command_line_changes_the_run(tmp_path):
    runs = {}
    for name, extra in (("ideal", []), ("armature", ["--armature", "0.5"]),
                        ("lag", ["--motor-lag", "0.02", "--damping", "1"])):
        code, _, err = cli(["run", "step", "--controllers", "smc", *SHORT, "--plant",
                            "mujoco", *extra, "--out", str(tmp_path / name)])
        assert code == 0, err
        runs[name] = _metrics(tmp_path / name)["smc"]["cost"]
    assert len(set(runs.values())) == 3, runs
    assert _manifest(tmp_path / "lag")["plant"]["motor_lag"] == 0.02


def test_compare_on_mujoco_ur5(tmp_path):
    code, out, err = cli(["compare", "step", "--robot", "ur5", *SHORT, "--plant", "mujoco",
                          "--out", str(tmp_path / "c")])
    assert code == 0, err
    metrics = _metrics(tmp_path / "c")
    assert len(metrics) >= 3 and all(np.isfinite(m["cost"]) for m in metrics.values())
    assert "MuJoCo" in out or _manifest(tmp_path / "c")["plant"]["engine"] == "mujoco"


@pytest.mark.parametrize("argv, match", [
    (["--armature", "0.1"], "only the MuJoCo plant takes"),
    (["--plant", "pinocchio", "--joint-limits"], "only the MuJoCo plant takes"),
    (["--plant", "mujoco", "--backend", "native"], "MuJoCo plant has its own loop"),
    (["--plant", "bullet"], "invalid choice"),
])
def test_run_refusals_are_one_line(tmp_path, argv, match):
    out = tmp_path / "x"
    code, _, err = cli(["run", "step", "--controllers", "pid", *SHORT, *argv,
                        "--out", str(out)])
    assert code != 0
    assert match in err
    lines = [ln for ln in err.strip().splitlines() if match in ln]
    assert len(lines) == 1
    assert not out.exists()


@pytest.mark.parametrize("robot", ["arm3dof", "ur5"])
def test_tune_on_mujoco(tmp_path, robot):
    code, _, err = cli(["tune", "pid", "--robot", robot, "--swarm", "4", "--iters", "2",
                        *SHORT, "--plant", "mujoco", "--out", str(tmp_path / "t")])
    assert code == 0, err
    assert (tmp_path / "t" / "gains.toml").is_file()
    manifest = (tmp_path / "t" / "manifest.json").read_text()
    assert '"engine": "mujoco"' in manifest


def test_tune_refuses_a_pinocchio_backend_before_writing(tmp_path):
    out = tmp_path / "t"
    code, _, err = cli(["tune", "pid", "--swarm", "2", "--iters", "1", *SHORT, "--backend",
                        "numpy", "--plant", "mujoco", "--out", str(out)])
    assert code != 0 and "has its own loop" in err
    assert not out.exists()


def test_tuned_j_is_the_mujoco_runs_j(tmp_path):
    """The swarm's J on MuJoCo (simulate + cost_j, no native cost path) is what a run of
    the tuned gains on MuJoCo reports."""
    from arm3dof.scenarios import resolve_scenario
    from arm3dof.studies.pso import Objective

    robot = load_robot("arm3dof")
    sc = load_scenario("step").with_options(duration=0.5)

    setup = resolve_scenario(robot, sc, {"engine": "mujoco", "armature": 0.1})
    obj = Objective(robot, setup, "pid")
    gains = {"kp": [60.0, 60.0, 60.0], "ki": [10.0, 10.0, 10.0], "kd": [5.0, 5.0, 5.0]}
    j_obj = obj.cost_of(gains)
    gains_file = tmp_path / "g.toml"
    gains_file.write_text("[pid]\nkp = [60.0, 60.0, 60.0]\nki = [10.0, 10.0, 10.0]\n"
                          "kd = [5.0, 5.0, 5.0]\n", encoding="utf-8")
    code, _, err = cli(["run", "step", "--controllers", "pid", *SHORT, "--gains",
                        str(gains_file), "--plant", "mujoco", "--armature", "0.1", "--out",
                        str(tmp_path / "r")])
    assert code == 0, err
    assert _metrics(tmp_path / "r")["pid"]["cost"] == pytest.approx(j_obj, rel=1e-12)


@pytest.mark.parametrize("robot", ["arm3dof", "ur5"])
def test_sweep_on_mujoco(tmp_path, robot):
    base = ["sweep", "step", "--robot", robot, "--samples", "3", "--controllers", "pid",
            *SHORT]
    code, _, err = cli([*base, "--plant", "mujoco", "--armature", "0.3",
                        "--out", str(tmp_path / "m")])
    assert code == 0, err
    spec = json.loads((tmp_path / "m" / "sweep.json").read_text())
    assert spec["scenario"]["data"]["plant"] == {"engine": "mujoco", "armature": 0.3}
    code, _, err = cli([*base, "--out", str(tmp_path / "p")])
    assert code == 0, err
    spec_p = json.loads((tmp_path / "p" / "sweep.json").read_text())
    assert "plant" not in spec_p["scenario"]["data"]  # the Pinocchio sweep as before
    m = (tmp_path / "m" / "samples.csv").read_text()
    p = (tmp_path / "p" / "samples.csv").read_text()
    assert m.count("\n") == p.count("\n") and m != p  # the armature changed the runs


def test_sweep_on_mujoco_in_processes_gives_the_same_rows(tmp_path):
    rows = []
    for name, extra in (("one", []), ("two", ["--workers", "2", "--chunk", "2"])):
        code, _, err = cli(["sweep", "step", "--samples", "4", "--controllers", "smc",
                            *SHORT, "--plant", "mujoco", *extra, "--out",
                            str(tmp_path / name)])
        assert code == 0, err
        rows.append((tmp_path / name / "samples.csv").read_text())
    assert rows[0] == rows[1]


@pytest.mark.parametrize("robot", ["arm3dof", "ur5"])
def test_certify_on_mujoco(tmp_path, robot):
    code, out, err = cli(["certify", "stsmc", "--robot", robot, "--samples", "1", *SHORT,
                          "--plant", "mujoco", "--out", str(tmp_path / "c")])
    assert code == 0, err
    assert (tmp_path / "c" / "certificate.json").is_file()
    code, _, err = cli(["certify", "stsmc", "--samples", "1", *SHORT, "--damping", "1",
                        "--out", str(tmp_path / "x")])
    assert code != 0 and "only the MuJoCo plant takes" in err


# -- the Python API -------------------------------------------------------------------------
def test_simulate_refuses_what_the_engine_cannot_take():
    from _mujoco_cases import run_kwargs, setup
    from arm3dof.model.mujoco_options import MujocoOptions
    from arm3dof.simulate import simulate, simulate_cost

    robot, res, plant, controller = setup("arm3dof")
    kw = {**run_kwargs(robot, res), "duration": 0.1}
    args = (plant, controller("pid"), res.scenario.reference, res.q0)
    with pytest.raises(ConfigError, match='need engine="mujoco"'):
        simulate(*args, mujoco=MujocoOptions(armature=0.1), **kw)
    with pytest.raises(ConfigError, match="own loop"):
        simulate(*args, engine="mujoco", backend="numpy", **kw)
    with pytest.raises(ConfigError, match="pinocchio or mujoco"):
        simulate(*args, engine="bullet", **kw)
    kw.pop("scenario"), kw.pop("joint_names"), kw.pop("actuator"), kw.pop("sensor")
    assert simulate_cost(*args, w=0.05, engine="mujoco", **kw) is None
