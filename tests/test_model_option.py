"""``--model URDF`` / ``model=``: the controllers' model comes from a URDF while the plant
stays the robot (run, compare, tune, sweep, certify), and ``sweep --sil``."""

from __future__ import annotations

import json
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

from _cli import cli
from arm3dof import load_robot, load_scenario, run_experiment
from arm3dof.exceptions import ConfigError
from arm3dof.identify.controller_model import controller_model
from arm3dof.robots import bundled_urdf_dir
from arm3dof.studies.experiment import manifest

SHORT = ["--duration", "0.5"]


@pytest.fixture(scope="module")
def arm():
    return load_robot("arm3dof")


def _scaled_model(robot, scale: float, path: Path) -> Path:
    """The robot's URDF with every body ``scale`` times heavier (centres of mass kept)."""
    root = ET.fromstring(robot.urdf_path.read_text())
    for el in root.iter("mass"):
        el.set("value", repr(scale * float(el.get("value", "0"))))
    for el in root.iter("inertia"):
        for k, v in el.attrib.items():
            el.set(k, repr(scale * float(v)))
    path.write_text(ET.tostring(root, encoding="unicode"))
    return path


@pytest.fixture(scope="module")
def heavy(arm, tmp_path_factory) -> Path:
    return _scaled_model(arm, 1.3, tmp_path_factory.mktemp("model") / "model.urdf")


def _step(duration: float = 1.0):
    return load_scenario("step").with_options(duration=duration)


def test_the_robots_own_urdf_as_model_gives_the_same_numbers(arm):
    plain = run_experiment(arm, _step(), ["stsmc", "ctc"])
    same = run_experiment(arm, _step(), ["stsmc", "ctc"], model=arm.urdf_path)
    for name in ("stsmc", "ctc"):
        a, b = plain.results[name], same.results[name]
        assert a.q.tobytes() == b.q.tobytes() and a.u.tobytes() == b.u.tobytes()
        assert plain.gains[name] == same.gains[name]
    assert "model" not in manifest(plain)["options"]
    record = manifest(same)["options"]["model"]
    assert record["urdf"] == str(Path(arm.urdf_path).resolve())
    assert len(record["sha256"]) == 64


def test_a_heavier_model_scales_the_computed_torque(arm, heavy):
    """CTC's torque is linear in the model's inertial parameters: at the first instant (same
    state, same gains) the 1.3× model asks 1.3× the nominal torque; the plant is unchanged."""
    gains = {"ctc": {"kp": [100.0] * 3, "kd": [20.0] * 3}}
    nominal = run_experiment(arm, _step(), ["ctc"], gains=gains)
    model = run_experiment(arm, _step(), ["ctc"], gains=gains, model=heavy)
    u0, u1 = nominal.results["ctc"].u[0, 0], model.results["ctc"].u[0, 0]
    np.testing.assert_allclose(u1, 1.3 * u0, rtol=1e-9)
    assert not np.allclose(nominal.results["ctc"].q, model.results["ctc"].q)


def test_a_heavier_model_changes_stsmcs_feedforward_and_default_gains(arm, heavy):
    nominal = run_experiment(arm, _step(), ["stsmc"], gains={"stsmc": {
        "c": [5.0] * 3, "k1": [10.0] * 3, "k2": [1.0] * 3}})
    model = run_experiment(arm, _step(), ["stsmc"], model=heavy, gains={"stsmc": {
        "c": [5.0] * 3, "k1": [10.0] * 3, "k2": [1.0] * 3}})
    assert not np.allclose(nominal.results["stsmc"].u, model.results["stsmc"].u)
    ur5 = load_robot("ur5")
    path = _scaled_model(ur5, 1.5, heavy.parent / "ur5-heavy.urdf")
    sc = load_scenario("step").with_options(duration=0.2)
    base = run_experiment(ur5, sc, ["smc"]).gains["smc"]
    designed = run_experiment(ur5, sc, ["smc"], model=path).gains["smc"]
    assert base != designed  # default gains are designed on the model's mass matrix


@pytest.mark.parametrize("law", ["stsmc", "ctc", "smc"])
def test_native_loop_with_a_model_matches_numpy(arm, heavy, law):
    plant = {"mass_scale": 1.3, "friction_scale": 1.5}
    native = run_experiment(arm, _step(2.0), [law], model=heavy, backend="native",
                            plant=plant).results[law]
    numpy_ = run_experiment(arm, _step(2.0), [law], model=heavy, backend="numpy",
                            plant=plant).results[law]
    assert native.backend == "native"
    np.testing.assert_allclose(native.q, numpy_.q, atol=1e-9, rtol=0)


def _renamed(robot, path: Path, old: str, new: str) -> Path:
    text = robot.urdf_path.read_text().replace(f'name="{old}"', f'name="{new}"')
    text = text.replace(f'joint="{old}"', f'joint="{new}"')
    path.write_text(text)
    return path


def test_a_model_with_other_joints_is_refused_naming_them(arm, tmp_path):
    bad = _renamed(arm, tmp_path / "bad.urdf", "joint2", "elbow")
    with pytest.raises(ConfigError, match="missing from the model: joint2; not in the robot: "
                                          "elbow"):
        controller_model(arm, bad)
    with pytest.raises(ConfigError, match="other joints"):
        controller_model(arm, load_robot("ur5").urdf_path)
    with pytest.raises(ConfigError, match="not a file"):
        controller_model(arm, tmp_path / "missing.urdf")
    out = tmp_path / "run"
    code, _, err = cli(["run", "step", "--model", str(bad), "--out", str(out), *SHORT])
    assert code != 0 and "elbow" in err and not out.exists()


@pytest.mark.parametrize("command", [
    ["run", "step", "--controller", "stsmc"],
    ["compare", "step", "--controllers", "stsmc,ctc"],
    ["tune", "stsmc", "--swarm", "2", "--iters", "1"],
    ["certify", "stsmc", "--samples", "0"],
    ["sweep", "step", "--controllers", "stsmc", "--samples", "2", "--chunk", "2"],
])
def test_each_command_takes_a_model(heavy, tmp_path, command):
    out = tmp_path / "out"
    code, stdout, err = cli([*command, "--model", str(heavy), "--out", str(out), *SHORT])
    assert code == 0, err
    stored = json.loads((out / ("sweep.json" if command[0] == "sweep"
                                else "manifest.json")).read_text())
    record = stored.get("model") or stored["options"]["model"]
    assert Path(record["urdf"]) == heavy.resolve()
    if command[0] in ("run", "compare"):
        assert "controllers' model" in stdout


def _samples(out: Path) -> str:
    return (out / "samples.csv").read_text()


def test_sweep_resume_keeps_and_checks_the_model(arm, heavy, tmp_path):
    model = tmp_path / "model.urdf"
    model.write_bytes(heavy.read_bytes())
    out = tmp_path / "sweep"
    argv = ["sweep", "step", "--controllers", "stsmc", "--samples", "4", "--chunk", "2",
            "--model", str(model), *SHORT]
    assert cli([*argv, "--out", str(out)])[0] == 0
    full = _samples(out)
    plain = tmp_path / "plain"
    assert cli([*argv[:-4], *SHORT, "--out", str(plain)])[0] == 0
    assert _samples(plain) != full  # the model changed what the chunks hold
    chunks = sorted((out / "chunks").glob("chunk-00001-*.csv"))
    assert chunks
    chunks[0].unlink()
    code, _, err = cli(["sweep", "step", "--resume", str(out)])
    assert code == 0, err
    assert _samples(out) == full
    _scaled_model(arm, 1.2, model)  # the model file changes: a resume is refused
    chunks = sorted((out / "chunks").glob("chunk-00001-*.csv"))
    chunks[0].unlink()
    code, _, err = cli(["sweep", "step", "--resume", str(out)])
    assert code != 0 and "controllers' model" in err


def test_sweep_sil_runs_the_exported_c(tmp_path):
    ctrl = tmp_path / "ctrl"
    assert cli(["export", "stsmc", "--out", str(ctrl)])[0] == 0
    runs = {}
    for what, extra in (("c", ["--sil", str(ctrl)]), ("py", [])):
        out = tmp_path / what
        code, _, err = cli(["sweep", "step", "--controllers", "stsmc", "--samples", "3",
                            "--chunk", "2", "--out", str(out), *SHORT, *extra])
        assert code == 0, err
        runs[what] = np.genfromtxt(out / "samples.csv", delimiter=",", names=True,
                                   dtype=None, encoding="utf-8")
    stored = json.loads((tmp_path / "c" / "sweep.json").read_text())
    assert stored["sil"]["dir"] == str(ctrl.resolve()) and len(stored["sil"]["sha256"]) == 64
    np.testing.assert_allclose(runs["c"]["iae"], runs["py"]["iae"], rtol=1e-9)
    np.testing.assert_allclose(runs["c"]["cost"], runs["py"]["cost"], rtol=1e-9)
    code, _, err = cli(["sweep", "step", "--controllers", "smc", "--samples", "2",
                        "--sil", str(ctrl), "--out", str(tmp_path / "other"), *SHORT])
    assert code != 0 and "stsmc" in err and not (tmp_path / "other").exists()
    code, _, err = cli(["sweep", "step", "--resume", str(tmp_path / "c")])
    assert code == 0, err


def test_a_sweep_refuses_a_model_its_workers_cannot_load(arm):
    import dataclasses

    from arm3dof.model.mismatch import PlantChange, plant_model
    from arm3dof.studies.sweep import plan_sweep

    built = dataclasses.replace(arm, model=plant_model(arm, PlantChange(mass_scale=1.3)))
    with pytest.raises(ConfigError, match="pass the URDF path"):
        plan_sweep(arm, _step(0.5), ["stsmc"], 2, 0, model=built)


def test_a_tune_resume_needs_the_same_model(heavy, tmp_path):
    out = tmp_path / "tune"
    argv = ["tune", "stsmc", "--swarm", "2", "--iters", "1", *SHORT]
    assert cli([*argv, "--model", str(heavy), "--out", str(out)])[0] == 0
    code, _, err = cli([*argv[:-2], "--iters", "2", *SHORT, "--resume", str(out)])
    assert code != 0 and "model" in err
    code, _, err = cli([*argv[:-2], "--iters", "2", *SHORT, "--model", str(heavy),
                        "--resume", str(out)])
    assert code == 0, err


def test_an_export_with_a_model_runs_in_the_loop_as_the_model_run(tmp_path):
    """``export --model`` bakes the model's terms into the C: in the loop (``--sil``) it gives
    the run with ``--model`` to rounding; without ``--model`` the run refuses the directory."""
    model = tmp_path / "heavier.urdf"
    text = (bundled_urdf_dir() / "arm3dof.urdf").read_text()
    model.write_text(text.replace('<mass value="5.0"/>', '<mass value="6.5"/>'))
    ctrl = tmp_path / "ctrl"
    code, _, err = cli(["export", "stsmc", "--model", str(model), "--out", str(ctrl)])
    assert code == 0, err
    short = ["--duration", "0.5", "--viz", "none", "--controller", "stsmc"]
    code, _, err = cli(["run", "step", "--model", str(model), *short, "--out",
                        str(tmp_path / "m")])
    assert code == 0, err
    code, _, err = cli(["run", "step", "--model", str(model), "--sil", str(ctrl), *short,
                        "--out", str(tmp_path / "s")])
    assert code == 0, err
    q = [np.loadtxt(tmp_path / d / "trajectory.csv", delimiter=",", skiprows=1,
                    usecols=range(2, 5)) for d in ("m", "s")]
    assert np.abs(q[0] - q[1]).max() <= 1e-9
    code, _, err = cli(["run", "step", "--sil", str(ctrl), *short, "--out",
                        str(tmp_path / "n")])
    assert code == 3 and "another controller model" in err
