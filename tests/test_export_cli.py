"""``arm3dof export``, ``run --sil`` and ``arm3dof realtime`` on the command line.

The two commands are added to the command table here as the lead adds them to
:data:`arm3dof.cli.COMMANDS` (until then this is the only way to reach them by name)."""

from __future__ import annotations

import json
import shutil
import time
from pathlib import Path

import numpy as np
import pytest

import arm3dof.cli as cli_pkg
from _cli import cli

ENTRIES = (("export", "add_parser", {
    "export": "export a controller as a self-contained C99 library"}),
    ("realtime", "add_parser", {
        "realtime": "rehearse an exported controller in a fixed-rate real-time loop"}))
pytestmark = pytest.mark.skipif(shutil.which("cc") is None, reason="needs a C compiler")


@pytest.fixture(autouse=True)
def _commands(monkeypatch):
    known = {m for m, _, _ in cli_pkg.COMMANDS}
    monkeypatch.setattr(cli_pkg, "COMMANDS", cli_pkg.COMMANDS + tuple(
        e for e in ENTRIES if e[0] not in known))


def test_export_writes_the_directory_and_benches(tmp_path):
    out = tmp_path / "ctrl"
    code, text, err = cli(["export", "stsmc", "--torque-limit", "50", "--out", str(out),
                           "--bench"])
    assert code == 0, err
    for name in ("arm3dof_controller.h", "arm3dof_controller.c", "arm3dof_controller.hpp",
                 "CMakeLists.txt", "README.md", "manifest.json"):
        assert (out / name).is_file()
    meta = json.loads((out / "manifest.json").read_text())
    assert meta["controller"] == "stsmc" and meta["h"] == 0.01 and meta["nv"] == 3
    assert meta["options"]["torque_limit"] == [50.0, 50.0, 50.0]
    assert len(meta["robot"]["fingerprint"]) == 64
    header = (out / "arm3dof_controller.h").read_text()
    assert "#define ARM3DOF_NV 3" in header and "#define ARM3DOF_NX 6" in header
    assert "#define ARM3DOF_H 0.01" in header
    gains = meta["gains"]["k1"]
    assert all(f"{x:.6g}" in (out / "README.md").read_text() for x in gains)
    line = [w for w in text.splitlines() if w.startswith("arm3dof_step:")]
    assert line and float(line[0].split()[1]) > 0


def test_export_of_a_plugin_and_run_sil(tmp_path):
    spec = f"{Path(__file__).parent.parent}/examples/controllers/pd_gravity.py:PDGravity"
    out = tmp_path / "pd"
    code, _, err = cli(["export", spec, "--robot", "ur5", "--out", str(out)])
    assert code == 0, err
    code, text, err = cli(["run", "step", "--robot", "ur5", "--controller", spec,
                           "--duration", "0.3", "--sil", str(out), "--out",
                           str(tmp_path / "run")])
    assert code == 0, err
    code2, text2, _ = cli(["run", "step", "--robot", "ur5", "--controller", spec,
                           "--duration", "0.3", "--out", str(tmp_path / "run2")])
    assert code2 == 0
    a = np.loadtxt(tmp_path / "run" / "trajectory.csv", delimiter=",", skiprows=1,
                   usecols=range(1, 7))
    b = np.loadtxt(tmp_path / "run2" / "trajectory.csv", delimiter=",", skiprows=1,
                   usecols=range(1, 7))
    assert np.abs(a - b).max() <= 1e-9


def test_run_sil_refuses_another_law_before_writing(tmp_path):
    out = tmp_path / "ctrl"
    assert cli(["export", "stsmc", "--out", str(out)])[0] == 0
    code, _, err = cli(["run", "step", "--controller", "pid", "--sil", str(out),
                        "--out", str(tmp_path / "run")])
    assert code == 3
    assert "exported for the law 'stsmc', this run's is 'pid'" in err
    assert len(err.strip().splitlines()) == 1
    assert not (tmp_path / "run").exists()


def test_export_refuses_a_law_without_control(tmp_path):
    plugin = tmp_path / "law.py"
    plugin.write_text("""
import numpy as np
from arm3dof import Controller

class Old(Controller):
    name = "old"
    gain_names = ("kp",)

    @classmethod
    def default_gains(cls, design):
        return {"kp": design.inertia}

    def compute(self, q, v, q_ref, v_ref, a_ref, moving):
        return -self.gains["kp"] * (q - q_ref), None
""")
    code, _, err = cli(["export", f"{plugin}:Old", "--out", str(tmp_path / "x")])
    assert code == 3
    assert "cannot export old: it implements compute(), not control()" in err
    assert not (tmp_path / "x").exists()


def test_realtime_rehearsal(tmp_path):
    out = tmp_path / "ctrl"
    assert cli(["export", "pid", "--out", str(out)])[0] == 0
    start = time.monotonic()
    code, text, err = cli(["realtime", str(out), "step", "--duration", "0.5", "--out",
                           str(tmp_path / "rt")])
    wall = time.monotonic() - start
    assert code == 0, err
    assert wall >= 0.5  # real time: 51 periods of 10 ms
    timing = json.loads((tmp_path / "rt" / "timing.json").read_text())
    assert timing["steps"] == 51 and timing["period_ns"] == 1e7
    assert 0 < timing["compute_p50"] <= timing["compute_max"]
    assert timing["jitter_p50"] <= timing["jitter_p99"] <= timing["jitter_max"]
    assert 0 <= timing["missed"] <= 51
    assert (tmp_path / "rt" / "timing.png").stat().st_size > 0
    rows = np.loadtxt(tmp_path / "rt" / "trajectory.csv", delimiter=",", skiprows=1)
    assert rows.shape[0] == 51
    wake = rows[:, -3]
    assert np.all(np.diff(wake) > 0) and wake[-1] >= 0.5e9 - 1e7
    assert "period jitter p50 / p99 / max" in text and "missed deadlines" in text


def test_realtime_refuses_another_robot(tmp_path):
    out = tmp_path / "ctrl"
    assert cli(["export", "pid", "--out", str(out)])[0] == 0
    code, _, err = cli(["realtime", str(out), "--robot", "ur5", "--duration", "0.1",
                        "--out", str(tmp_path / "rt")])
    assert code == 3 and "exported for another robot (arm3dof" in err
    assert not (tmp_path / "rt").exists()
