"""The ``arm3dof`` command end to end, in-process, in temporary directories: run, compare,
tune (with interruption and resume), check, robots, and the exit codes of user mistakes."""

from __future__ import annotations

import csv
import hashlib
import json
import math
from pathlib import Path

import numpy as np
import pytest

from _cli import cli
from arm3dof import __version__, load_gains, load_robot, load_scenario
from arm3dof.cli.common import Progress
from arm3dof.presets import get_preset
from arm3dof.studies.experiment import run_experiment

#: The thesis's step figures (Tables 5.3–5.15): controller -> metric -> per joint.
REPORTED = {n: get_preset("thesis").reported(n, "step")["metrics"]  # type: ignore[index]
            for n in ("pid", "smc", "stsmc")}

FILES = ("trajectory.csv", "metrics.json", "manifest.json")




def lines(text: str) -> list[str]:
    return [ln for ln in text.splitlines() if ln.strip()]


def one_clear_line(err: str, *words: str) -> None:
    assert "Traceback" not in err
    (line,) = lines(err)
    assert line.startswith("arm3dof: error: ")
    for w in words:
        assert w in line, (w, line)


@pytest.fixture
def no_figures(monkeypatch):
    """Skip the PNG set where a test is not about it (it is the slow part of a run)."""
    monkeypatch.setattr("arm3dof.studies.experiment._write_figures", lambda exp, out: [])


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("cli") / "run"
    argv = ["run", "step", "--controller", "stsmc", "--out", str(out)]
    code, stdout, stderr = cli(argv)
    return out, argv, code, stdout, stderr


@pytest.fixture(scope="module")
def compare_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("cli") / "compare"
    code, stdout, stderr = cli(["compare", "step", "--out", str(out)])
    return out, code, stdout, stderr


# -- run ----------------------------------------------------------------------------------
def test_run_writes_the_run_directory(run_dir):
    out, _, code, stdout, stderr = run_dir
    assert code == 0, stderr
    assert "Traceback" not in stderr
    for name in FILES:
        assert (out / name).is_file(), name
    pngs = sorted(out.glob("*.png"))
    assert pngs
    for png in pngs:
        data = png.read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 1000, png.name
    # every file the summary names is there, and nothing is left half-written
    listed = lines(stdout)[-1].strip().split(", ")
    assert set(listed) == {p.name for p in out.iterdir()}
    assert not [p for p in out.parent.iterdir() if p.name.startswith(".")]


def test_run_outputs_match_the_api(run_dir):
    out, _, code, stdout, _ = run_dir
    assert code == 0
    exp = run_experiment(load_robot("arm3dof"), load_scenario("step"), ["stsmc"])
    res = exp.results["stsmc"]
    with open(out / "trajectory.csv", newline="") as f:
        rows = list(csv.reader(f))
    header, body = rows[0], rows[1:]
    joints = load_robot("arm3dof").joint_names
    assert header[:2] == ["controller", "t"]
    assert header[2:5] == [f"q_{j}" for j in joints]
    assert len(body) == res.t.size
    assert {r[0] for r in body} == {"stsmc"}
    data = np.array([[float(x) for x in r[1:]] for r in body])
    np.testing.assert_array_equal(data[:, 0], res.t)
    np.testing.assert_array_equal(data[:, 1:4], res.q[0])  # repr floats: exact
    metrics = json.loads((out / "metrics.json").read_text())
    m = exp.metrics["stsmc"]
    assert metrics["stsmc"]["cost"] == m.cost
    for j in range(3):
        for key in ("rise_time", "settling_time", "overshoot", "undershoot"):
            assert metrics["stsmc"]["step"][j][key] == getattr(m.step[j], key)
    # the table printed is the one in metrics.json
    assert f"{m.step[0].settling_time:.4f}" in stdout and f"{m.cost:.4f}" in stdout


def test_run_manifest_records_the_configuration(run_dir):
    out, _, code, _, _ = run_dir
    assert code == 0
    man = json.loads((out / "manifest.json").read_text())
    robot = load_robot("arm3dof")
    assert man["arm3dof"] == __version__
    assert man["robot"]["name"] == "arm3dof"
    assert man["robot"]["joints"] == robot.joint_names
    assert man["robot"]["urdf_sha256"] == hashlib.sha256(
        Path(robot.urdf_path).read_bytes()).hexdigest()
    sc = man["scenario"]
    assert (sc["name"], sc["duration"], sc["h"], sc["substeps"], sc["seed"]) == (
        "step", 10.0, 0.01, 1, 0)
    gains = {k: np.asarray(v).tolist() for k, v in load_gains("thesis", "stsmc").items()}
    assert man["controllers"]["stsmc"]["gains"] == gains
    assert {"python", "numpy", "pinocchio"} <= set(man["versions"])


def test_run_manifest_records_the_command(run_dir):
    out, argv, code, _, _ = run_dir
    assert code == 0
    assert json.loads((out / "manifest.json").read_text())["command"] == ["arm3dof", *argv]


# -- compare ------------------------------------------------------------------------------
def test_compare_prints_the_thesis_table(compare_dir):
    out, code, stdout, stderr = compare_dir
    assert code == 0, stderr
    metrics = json.loads((out / "metrics.json").read_text())
    assert set(metrics) == {"pid", "smc", "stsmc"}
    text = stdout.split("beside the thesis", 1)[1]
    rows = [ln.split() for ln in lines(text)[1:] if ln[0] != "-" and "[" in ln]
    rows = [r for r in rows if r[-1] != "diff"]
    keys = ("rise_time", "settling_time", "overshoot", "undershoot")
    expected = [(name, j, i) for name in ("pid", "smc", "stsmc") for j in range(3)
                for i in range(4)]
    assert len(rows) == len(expected)
    for row, (name, j, i) in zip(rows, expected, strict=True):
        ours = metrics[name]["step"][j][keys[i]]
        theirs = REPORTED[name][keys[i]][j]
        assert float(row[-2]) == pytest.approx(theirs, abs=5e-5)
        if math.isnan(ours):
            assert row[-3] == "—"
        else:
            assert float(row[-3]) == pytest.approx(ours, abs=5e-5)
            assert float(row[-1]) == pytest.approx(ours - theirs, abs=5e-5)
    for name in ("PID", "SMC", "STSMC"):
        assert name in text


def test_compare_writes_every_controller(compare_dir):
    out, code, _, _ = compare_dir
    assert code == 0
    with open(out / "trajectory.csv", newline="") as f:
        labels = [r[0] for r in list(csv.reader(f))[1:]]
    assert {lab: labels.count(lab) for lab in set(labels)} == {"pid": 1001, "smc": 1001,
                                                                 "stsmc": 1001}
    assert list(out.glob("*.png"))


# -- the output directory -----------------------------------------------------------------
def test_existing_nonempty_out_is_refused_without_force(tmp_path, no_figures):
    out = tmp_path / "out"
    out.mkdir()
    keep = out / "notes.txt"
    keep.write_text("mine")
    code, stdout, err = cli(["run", "step", "--duration", "0.5", "--out", str(out)])
    assert code == 3
    one_clear_line(err, str(out), "--force")
    assert [p.name for p in out.iterdir()] == ["notes.txt"] and keep.read_text() == "mine"
    # --force replaces only a directory arm3dof wrote (issue 14): not this one
    code, _, err = cli(["run", "step", "--duration", "0.5", "--out", str(out), "--force"])
    assert code == 3
    one_clear_line(err, str(out), "not written by arm3dof")
    assert [p.name for p in out.iterdir()] == ["notes.txt"] and keep.read_text() == "mine"
    # a run directory with the user's notes in it: the notes are kept
    keep.unlink()
    out.rmdir()
    code, _, err = cli(["run", "step", "--duration", "0.5", "--out", str(out)])
    assert code == 0, err
    keep.write_text("mine")
    # a second forced run replaces the files
    before = (out / "manifest.json").read_text()
    code, _, _ = cli(["run", "step", "--duration", "1.0", "--out", str(out), "--force"])
    assert code == 0
    assert (out / "manifest.json").read_text() != before
    assert json.loads((out / "manifest.json").read_text())["scenario"]["duration"] == 1.0
    assert keep.read_text() == "mine"


def test_existing_empty_out_is_used(tmp_path, no_figures):
    out = tmp_path / "empty"
    out.mkdir()
    code, _, err = cli(["run", "step", "--duration", "0.5", "--out", str(out)])
    assert code == 0, err
    assert {p.name for p in out.iterdir()} == set(FILES)


def test_default_out_is_a_new_runs_directory(tmp_path, monkeypatch, no_figures):
    monkeypatch.chdir(tmp_path)
    for _ in range(2):
        assert cli(["run", "step", "--duration", "0.5"])[0] == 0
    runs = sorted((tmp_path / "runs").iterdir())
    assert len(runs) == 2 and all(p.name.startswith("step-stsmc") for p in runs)


def test_out_that_is_a_file_is_refused_even_with_force(tmp_path, no_figures):
    out = tmp_path / "afile"
    out.write_text("x")
    code, _, err = cli(["run", "step", "--duration", "0.5", "--out", str(out), "--force"])
    assert code == 3
    one_clear_line(err, str(out))
    assert out.read_text() == "x"
    assert [p.name for p in tmp_path.iterdir()] == ["afile"]  # no staging left behind


def test_out_that_is_a_file_is_refused(tmp_path, no_figures):
    out = tmp_path / "afile"
    out.write_text("x")
    code, _, err = cli(["run", "step", "--duration", "0.5", "--out", str(out)])
    assert code == 3
    one_clear_line(err, str(out))
    assert out.read_text() == "x"


# -- user mistakes ------------------------------------------------------------------------
@pytest.mark.parametrize(("argv", "words"), [
    (["run", "stpe"], ["unknown scenario 'stpe'", "step", "openloop"]),
    (["run", "missing.toml"], ["missing.toml"]),
    (["run", "step", "--robot", "ur6"], ["unknown robot 'ur6'", "arm3dof"]),
    (["run", "step", "--robot", "double_pendulum", "--gains", "thesis"],
     ["thesis", "'double_pendulum'"]),
    (["run", "step", "--h", "0.003"], ["whole number"]),
    (["run", "step", "--gains", "nope.toml"], ["nope.toml"]),
    (["compare", "stpe"], ["unknown scenario"]),
    (["tune", "pid", "--scenario", "stpe"], ["unknown scenario"]),
    (["check", "--robot", "ur6"], ["unknown robot"]),
])
def test_input_errors_exit_3_with_one_line(tmp_path, monkeypatch, argv, words):
    monkeypatch.chdir(tmp_path)
    code, _, err = cli([*argv, "--out", str(tmp_path / "o")] if argv[0] != "check" else argv)
    assert code == 3
    one_clear_line(err, *words)
    assert not (tmp_path / "o").exists() and not (tmp_path / "runs").exists()


@pytest.mark.parametrize(("argv", "words"), [
    (["run", "step", "--controller", "lqr"], ["--controller", "'lqr'"]),
    (["tune", "lqr"], ["'lqr'"]),
    (["run", "step", "--switching", "relay"], ["--switching", "'relay'"]),
    (["run"], ["scenario"]),
    (["fly"], ["'fly'"]),
    ([], ["COMMAND"]),
])
def test_usage_errors_exit_2_without_traceback(argv, words):
    code, out, err = cli(argv)
    assert code == 2
    assert "Traceback" not in err and out == ""
    last = lines(err)[-1]
    assert "error:" in last
    for w in words:
        assert w in last, (w, last)


@pytest.mark.parametrize("argv", [["run", "disturbance"], ["tune", "pid", "--swarm", "4",
                                                            "--iters", "1"]])
def test_negative_seed_is_a_clear_error(tmp_path, no_figures, argv):
    out = tmp_path / "o"
    code, _, err = cli([*argv, "--seed", "-1", "--duration", "0.5", "--out", str(out)])
    assert code == 2  # argparse rejects it before anything runs
    assert "Traceback" not in err and "seed" in lines(err)[-1]


def test_diverged_run_exits_4_naming_the_time(tmp_path):
    gains = tmp_path / "g.toml"
    gains.write_text("[pid]\nkp = 21.2747\nki = 0.1\nkd = 2000.0\n")
    out = tmp_path / "o"
    code, _, err = cli(["run", "step", "--controller", "pid", "--gains", str(gains), "--out",
                        str(out)])
    assert code == 4
    one_clear_line(err, "diverged at t = ", " s", str(out))
    # what was simulated until then is written, and the manifest says where it diverged
    manifest = json.loads((out / "manifest.json").read_text())
    at = manifest["controllers"]["pid"]["diverged_at"]
    assert 0 < at < 10
    rows = list(csv.DictReader(open(out / "trajectory.csv")))
    assert math.isfinite(float(rows[0]["q_joint1"])) and rows[-1]["q_joint1"] == "nan"


def test_interrupted_run_exits_130(tmp_path, monkeypatch):
    def stop(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr("arm3dof.studies.experiment.run_experiment", stop)
    out = tmp_path / "o"
    code, _, err = cli(["run", "step", "--out", str(out)])
    assert code == 130
    assert "interrupted" in err and "Traceback" not in err
    assert not out.exists()


def test_version():
    code, out, _ = cli(["--version"])
    assert code == 0 and out.strip() == f"arm3dof {__version__}"


# -- tune ---------------------------------------------------------------------------------
TUNE = ["tune", "pid", "--swarm", "4", "--iters", "3", "--duration", "1.0", "--seed", "2"]


def read_history(path: Path) -> list[list[str]]:
    with open(path, newline="") as f:
        return list(csv.reader(f))


def test_tune_end_to_end_interrupt_resume_and_use(tmp_path, monkeypatch, no_figures):
    # an uninterrupted run
    a = tmp_path / "a"
    code, stdout, err = cli([*TUNE, "--out", str(a)])
    assert code == 0, err
    for name in ("gains.toml", "history.csv", "metrics.json", "manifest.json",
                 "checkpoint.npz"):
        assert (a / name).is_file(), name
    assert not list(a.glob("*.png"))  # figures only with --plots (below) or --report
    assert "--plots" in stdout
    hist = read_history(a / "history.csv")
    assert hist[0] == ["iteration", "best_cost", "mean_cost"] and len(hist) == 4
    best = [float(r[1]) for r in hist[1:]]
    assert best == sorted(best, reverse=True)
    tuned = load_gains(a / "gains.toml", "pid")
    assert set(tuned) == {"kp", "ki", "kd"}
    metrics = json.loads((a / "metrics.json").read_text())
    assert set(metrics) == {"tuned", "thesis_gains"}
    assert metrics["tuned"]["cost"] == best[-1]  # the tuned gains rerun give the best J
    assert f"{best[-1]:.6g}" in stdout

    # the same run, interrupted after its first iteration ...
    b = tmp_path / "b"
    real_update = Progress.update

    def update(self, it, best_cost):
        real_update(self, it, best_cost)
        if it == 1:
            raise KeyboardInterrupt

    monkeypatch.setattr("arm3dof.cli.common.Progress.update", update)
    code, _, err = cli([*TUNE, "--out", str(b)])
    assert code == 130
    assert "Traceback" not in err and f"--resume {b}" in err
    assert len(read_history_from_checkpoint(b)) == 1
    assert (b / "gains.toml").is_file()  # the best gains so far
    monkeypatch.setattr("arm3dof.cli.common.Progress.update", real_update)

    # ... and resumed: the same gains and history as the uninterrupted run, bit for bit
    code, _, err = cli([*TUNE, "--resume", str(b)])
    assert code == 0, err
    assert load_gains(b / "gains.toml", "pid") == tuned
    assert read_history(b / "history.csv") == hist

    # the tuned gains file drives `run`, which reproduces tune's own evaluation
    r = tmp_path / "r"
    code, _, err = cli(["run", "step", "--controller", "pid", "--duration", "1.0", "--gains",
                        str(a / "gains.toml"), "--out", str(r)])
    assert code == 0, err
    run_metrics = json.loads((r / "metrics.json").read_text())["pid"]
    assert run_metrics["cost"] == metrics["tuned"]["cost"]
    for x, y in zip(run_metrics["step"], metrics["tuned"]["step"], strict=True):
        np.testing.assert_array_equal([x[k] for k in sorted(x)], [y[k] for k in sorted(y)])


def read_history_from_checkpoint(out: Path) -> list[float]:
    with np.load(out / "checkpoint.npz") as ck:
        return list(ck["history"])


def test_tune_plots_draws_the_convergence_and_the_tuned_response(tmp_path):
    out = tmp_path / "t"
    code, stdout, err = cli([*TUNE, "--plots", "--out", str(out)])
    assert code == 0, err
    pngs = {p.name for p in out.glob("*.png")}
    assert {"convergence.png", "positions.png", "torques.png", "overview.png"} <= pngs
    assert "--plots also" not in stdout
    assert all(name in stdout for name in pngs)


def test_tune_refuses_a_nonempty_out(tmp_path):
    out = tmp_path / "t"
    out.mkdir()
    (out / "x").write_text("x")
    code, _, err = cli([*TUNE, "--out", str(out)])
    assert code == 3
    one_clear_line(err, "--force")


def test_tune_resume_without_checkpoint(tmp_path):
    code, _, err = cli([*TUNE, "--resume", str(tmp_path)])
    assert code == 3
    one_clear_line(err, "checkpoint")


# -- check and robots ---------------------------------------------------------------------
@pytest.mark.parametrize("robot", ["arm3dof", "arm3dof-rods"])
def test_check_passes_on_the_bundled_arms(robot):
    code, out, err = cli(["check", "--robot", robot, "--states", "50"])
    assert code == 0, out + err
    assert "PASS" in out and "FAIL" not in out


def _robot_rows(out: str) -> dict[str, str]:
    rows = {}
    for ln in lines(out)[1:]:
        name, joints, *_ = ln.split()
        rows[name] = joints
    return rows


def test_robots_lists_arms_with_joint_counts(monkeypatch):
    names = ["arm3dof", "arm3dof-rods", "double_pendulum"]
    monkeypatch.setattr("arm3dof.robots.available_robots", lambda: names)
    code, out, err = cli(["robots"])
    assert code == 0, err
    assert lines(out)[0].split()[:2] == ["name", "joints"]
    rows = _robot_rows(out)
    assert list(rows) == names
    for name in names:
        assert rows[name] == str(load_robot(name).nv)


@pytest.mark.slow
def test_robots_lists_every_available_robot():
    from arm3dof.robots import available_robots

    code, out, err = cli(["robots"])
    assert code == 0, err
    rows = _robot_rows(out)
    assert list(rows) == available_robots()
    assert rows["arm3dof"] == "3" and rows["arm3dof-rods"] == "3"
    for name, joints in rows.items():
        assert joints == "?" or int(joints) >= 1, name


@pytest.mark.parametrize("extra", [["--robot", "ur5"], ["--scenario", "FILE"]])
def test_the_run_tune_suggests_runs_as_printed(tmp_path, monkeypatch, no_figures, extra):
    """A review: for a scenario file tune suggested `arm3dof run NAME` (unknown scenario)
    and for another arm it dropped the robot; the suggested command now runs as printed."""
    import shlex

    monkeypatch.chdir(tmp_path)
    if extra[-1] == "FILE":
        (tmp_path / "s2.toml").write_text(
            'duration = 1.0\nh = 0.01\n[initial]\nq = [5.0, 0.5, 1.0]\n'
            '[reference]\nkind = "step"\ntarget = [6.0, 2.0, 3.0]\n')
        extra = ["--scenario", "s2.toml"]
    code, stdout, err = cli(["tune", "asta", *extra, "--swarm", "4", "--iters", "1",
                             "--duration", "0.5", "--out", "t"])
    assert code == 0, err
    line = next(x for x in stdout.splitlines() if "(use: arm3dof run " in x)
    suggested = shlex.split(line.split("(use: arm3dof ", 1)[1].split(")", 1)[0])
    code, _, err = cli([*suggested, "--out", "r"])
    assert code == 0, err
