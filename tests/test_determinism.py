"""The same seed gives the same bytes: ``run disturbance --seed 3`` twice writes
byte-identical trajectory.csv / metrics.json / manifest.json (the manifest up to the
``--out`` path), another seed another noise sequence, and the same scene the same bytes."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np

from _scenes import scene_of
from arm3dof import load_robot

PY = sys.executable


def test_same_seed_same_bytes(tmp_path):
    """Two runs of the same command and seed write byte-identical outputs."""
    outs = {}
    for name in ("first-run", "second-run"):
        proc = subprocess.run([PY, "-m", "arm3dof", "run", "disturbance", "--seed", "3",
                               "--out", name], cwd=tmp_path, capture_output=True, text=True,
                              timeout=120)
        assert proc.returncode == 0, proc.stderr
        outs[name] = tmp_path / name
    a, b = outs["first-run"], outs["second-run"]
    for f in ("trajectory.csv", "metrics.json"):
        assert (a / f).read_bytes() == (b / f).read_bytes(), f
    ma, mb = (a / "manifest.json").read_bytes(), (b / "manifest.json").read_bytes()
    assert ma.replace(b'"first-run"', b'"OUT"') == mb.replace(b'"second-run"', b'"OUT"')
    manifest = json.loads(ma)
    assert str(tmp_path) not in ma.decode()  # no temp (staging) path
    assert manifest["command"] == ["arm3dof", "run", "disturbance", "--seed", "3", "--out",
                                   "first-run"]
    assert manifest["scenario"]["seed"] == 3
    assert manifest["scenario"]["table"]["disturbance"]["noise"]["amplitude"] == 0.1
    assert manifest["robot"]["urdf_sha256"]
    assert set(manifest["versions"]) >= {"python", "numpy", "pinocchio"}
    assert not any(k in ma.decode().lower() for k in ("timestamp", "date", "hostname"))


def test_the_seed_matters():
    """…and another seed gives another noise sequence (the seed reaches the disturbance)."""
    from arm3dof import load_robot as lr
    from arm3dof import load_scenario, run_experiment

    arm = lr("arm3dof")
    u = [run_experiment(arm, load_scenario("disturbance", seed=s).with_options(duration=0.5),
                        ["stsmc"]).results["stsmc"].u for s in (3, 3, 4)]
    np.testing.assert_array_equal(u[0], u[1])
    assert not np.array_equal(u[0], u[2])


def test_scene_bytes_are_deterministic():
    """The same scene, the same bytes (the object uuids are numbered, not random)."""
    ur5 = load_robot("ur5")
    assert scene_of(ur5) == scene_of(ur5)
