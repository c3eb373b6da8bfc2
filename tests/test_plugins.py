"""Controllers as plug-ins: a user's file works in every command, the registry gives the
CLI its choices, and the Python API and the CLI simulate the same thing (``[plant]``)."""

from __future__ import annotations

import csv
import json
import shutil
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from _cli import cli
from arm3dof import load_robot, load_scenario, run_experiment
from arm3dof.controllers import CONTROLLERS, get_controller
from arm3dof.controllers.gains import resolve_gains, tuning_bounds
from arm3dof.exceptions import ConfigError, UnknownName
from arm3dof.presets import get_preset
from arm3dof.robots import available_robots, bundled_urdf_dir

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "controllers" / "pd_gravity.py"
SPEC = f"{EXAMPLE}:PDGravity"
SHORT = ["--duration", "0.5"]


# -- the example plug-in through every command ------------------------------------------------
def test_pd_gravity_runs_in_run_and_compare(tmp_path):
    code, out, err = cli(["run", "step", "--controller", SPEC, "--out", str(tmp_path / "r"),
                          *SHORT])
    assert code == 0, err
    assert "PD_GRAVITY" in out and "defaults from the mass matrix" in out
    manifest = json.loads((tmp_path / "r" / "manifest.json").read_text())
    entry = manifest["controllers"]["pd_gravity"]
    assert entry["source"] == f"{EXAMPLE.resolve()}:PDGravity"
    assert set(entry["gains"]) == {"kp", "kd"} and entry["reported"] is None
    code, out, err = cli(["compare", "step", "--controllers", f"stsmc,{SPEC}",
                          "--out", str(tmp_path / "c"), *SHORT])
    assert code == 0, err
    rows = list(csv.DictReader(open(tmp_path / "c" / "trajectory.csv")))
    assert {r["controller"] for r in rows} == {"stsmc", "pd_gravity"}
    # the thesis's table lists only the laws the thesis reports
    table = out.split("beside the thesis")[1]
    assert "STSMC" in table and "PD_GRAVITY" not in table


def test_pd_gravity_tunes_and_the_gains_run_again(tmp_path):
    out = tmp_path / "t"
    code, stdout, err = cli(["tune", SPEC, "--robot", "ur5", "--swarm", "4", "--iters", "2",
                             "--backend", "numpy", "--out", str(out), *SHORT])
    assert code == 0, err
    gains = (out / "gains.toml").read_text()
    assert "[pd_gravity]" in gains and "kp = [" in gains
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["kind"] == "tune" and manifest["tune"]["controller"] == "pd_gravity"
    assert len(manifest["tune"]["lower"]) == 12  # kp, kd for 6 joints
    code, stdout, err = cli(["run", "step", "--robot", "ur5", "--controller", SPEC,
                             "--gains", str(out / "gains.toml"), "--out", str(tmp_path / "r"),
                             *SHORT])
    assert code == 0, err
    assert str(out / "gains.toml") in stdout


def test_pd_gravity_sweeps_in_worker_processes(tmp_path):
    """A worker process starts with the built-ins only: it loads the class from its spec."""
    code, out, err = cli(["sweep", "step", "--controllers", f"smc,{SPEC}", "--samples", "4",
                          "--chunk", "2", "--workers", "2", "--out", str(tmp_path / "s"),
                          *SHORT])
    assert code == 0, err
    rows = list(csv.DictReader(open(tmp_path / "s" / "samples.csv")))
    assert sorted({r["controller"] for r in rows}) == ["pd_gravity", "smc"]
    assert len(rows) == 8 and all(r["diverged"] == "0" for r in rows)


def test_the_controllers_command_lists_the_registry():
    code, out, _ = cli(["controllers", "--load", SPEC])
    assert code == 0
    for name in ("pid", "smc", "stsmc", "pd_gravity"):
        assert name in out
    assert "kp (proportional [N·m/rad])" in out


# -- loading and its errors ------------------------------------------------------------------
def test_a_file_spec_loads_once_and_registers_its_name():
    a, b = get_controller(SPEC), get_controller(SPEC)
    assert a is b and CONTROLLERS["pd_gravity"] is a
    assert get_controller("PD_GRAVITY") is a  # by name now, any case


def test_bad_plugin_files_are_one_line_input_errors(tmp_path):
    bad = tmp_path / "bad.py"
    bad.write_text("raise RuntimeError('boom')\n")
    with pytest.raises(ConfigError, match="importing .* failed: RuntimeError: boom"):
        get_controller(f"{bad}:X")
    plain = tmp_path / "plain.py"
    plain.write_text("class NotAController:\n    pass\n")
    with pytest.raises(ConfigError, match="not a subclass"):
        get_controller(f"{plain}:NotAController")
    with pytest.raises(ConfigError, match="no class 'Nope'"):
        get_controller(f"{plain}:Nope")
    with pytest.raises(ConfigError, match="no file"):
        get_controller(f"{tmp_path / 'missing.py'}:X")
    clash = tmp_path / "clash.py"
    clash.write_text(textwrap.dedent("""
        from arm3dof import Controller
        class Mine(Controller):
            name = "smc"
            gain_names = ()
            @classmethod
            def default_gains(cls, design):
                return {}
            def compute(self, q, v, q_ref, v_ref, a_ref, moving):
                return 0 * q, None
    """))
    with pytest.raises(ConfigError, match="'smc' is taken"):
        get_controller(f"{clash}:Mine")
    code, _, err = cli(["run", "step", "--controller", f"{bad}:X", "--out",
                        str(tmp_path / "o")])
    assert code == 3 and "Traceback" not in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "o").exists()


def test_unknown_names_suggest_one():
    with pytest.raises(UnknownName, match="Did you mean 'stsmc'"):
        get_controller("stsmcc")
    code, _, err = cli(["run", "step", "--controller", "stmsc"])
    assert code == 2 and "did you mean 'stsmc'" in err


def test_an_entry_point_plugin_is_found_by_name(tmp_path, monkeypatch):
    """An installed package's ``arm3dof.controllers`` entry point (a dist-info on sys.path)."""
    pkg = tmp_path / "site"
    (pkg / "mypd").mkdir(parents=True)
    shutil.copy(EXAMPLE, pkg / "mypd" / "__init__.py")
    info = pkg / "mypd-1.0.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: mypd\nVersion: 1.0\n")
    (info / "entry_points.txt").write_text(
        "[arm3dof.controllers]\npd_gravity = mypd:PDGravity\n")
    monkeypatch.syspath_prepend(str(pkg))
    import arm3dof.controllers.registry as registry

    monkeypatch.setattr(registry, "_entry_points_loaded", False)
    cls = get_controller("pd_gravity")
    assert cls.__module__ == "mypd" and cls.source == "mypd:PDGravity"
    sys.modules.pop("mypd", None)


# -- the spec drives defaults and bounds on every arm ------------------------------------------
@pytest.mark.parametrize("name", ["pid", "smc", "stsmc", "pd_gravity"])
def test_every_law_has_defaults_and_bounds_on_any_arm(name):
    cls = get_controller(SPEC) if name == "pd_gravity" else get_controller(name)
    ur5 = load_robot("ur5")
    q0 = ur5.neutral()
    gains = resolve_gains(cls, ur5, q0, None)
    assert set(gains) == set(cls.gain_names) and all(len(v) == 6 for v in gains.values())
    lo, hi = tuning_bounds(cls, ur5, q0)
    assert lo.shape == hi.shape == (cls.vector_size(6, per_joint=True),)
    assert np.all(lo < hi)
    arm = load_robot("arm3dof")
    lo, hi = tuning_bounds(cls, arm)
    if (published := get_preset("thesis").bounds(cls.name)) is not None:
        np.testing.assert_array_equal(lo, published[0])
    assert lo.size == cls.vector_size(3, per_joint=False)


# -- one path from configuration to study ---------------------------------------------------
def test_the_api_applies_a_scenarios_plant_table_like_the_cli(tmp_path):
    path = tmp_path / "heavy.toml"
    text = (ROOT / "src" / "arm3dof" / "scenarios" / "step.toml").read_text()
    path.write_text(text + "\n[plant]\npayload = 3.0\n")
    arm = load_robot("arm3dof")
    heavy = run_experiment(arm, load_scenario(path).with_options(duration=1.0), ["smc"])
    nominal = run_experiment(arm, load_scenario("step").with_options(duration=1.0), ["smc"])
    assert not np.allclose(heavy.results["smc"].q, nominal.results["smc"].q)
    assert "payload 3 kg" in heavy.setup.describe()
    code, _, err = cli(["run", str(path), "--controller", "smc", "--duration", "1",
                        "--out", str(tmp_path / "cli")])
    assert code == 0, err
    rows = list(csv.DictReader(open(tmp_path / "cli" / "trajectory.csv")))
    q = np.array([[float(r[f"q_{j}"]) for j in arm.joint_names] for r in rows])
    np.testing.assert_array_equal(q, heavy.results["smc"].q[0])
    manifest = json.loads((tmp_path / "cli" / "manifest.json").read_text())
    assert manifest["plant"]["payload"] == 3.0


def test_the_thesis_arm_by_path_is_the_thesis_arm(tmp_path):
    copy = tmp_path / "my_arm.urdf"
    shutil.copy(bundled_urdf_dir() / "arm3dof.urdf", copy)
    code, out, err = cli(["run", "step", "--urdf", str(copy), "--controller", "stsmc",
                          "--out", str(tmp_path / "r"), *SHORT])
    assert code == 0, err
    assert "step from [5, 1, 1] rad to [6, 2, 3] rad" in out
    assert "STSMC the thesis's preset" in out


def test_another_arm_is_told_which_scenario_it_ran(tmp_path):
    code, out, err = cli(["run", "step", "--robot", "ur5", "--controller", "smc",
                          "--out", str(tmp_path / "r"), *SHORT])
    assert code == 0, err
    first = out.splitlines()[0]
    assert "[5, 1, 1]" not in first and "friction on" not in first
    assert "+0.3 rad on every joint" in first and "the any-arm version of 'step'" in first
    manifest = json.loads((tmp_path / "r" / "manifest.json").read_text())
    assert manifest["scenario"]["adapted"] is True
    assert manifest["scenario"]["description"] in first


@pytest.mark.parametrize("robot", [r for r in available_robots() if r != "arm3dof"])
def test_tune_runs_on_every_listed_arm(robot, tmp_path):
    code, out, err = cli(["tune", "smc", "--robot", robot, "--swarm", "3", "--iters", "1",
                          "--backend", "numpy", "--duration", "0.2", "--out",
                          str(tmp_path / "t")])
    assert code == 0, err
    assert "Traceback" not in err and (tmp_path / "t" / "gains.toml").is_file()


def test_any_arm_scenarios_keep_the_times_given():
    """--h/--duration/--substeps were lost when a scenario was adapted to another arm."""
    sc = load_scenario("step").with_options(duration=1.0, h=0.005, substeps=2)
    adapted = sc.for_robot(load_robot("ur5"))
    assert (adapted.duration, adapted.h, adapted.substeps) == (1.0, 0.005, 2)
