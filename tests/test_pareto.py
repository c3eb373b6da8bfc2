"""Tuning with several objectives (a Pareto front and its knee) and with a certificate."""

from __future__ import annotations

import csv
import math

import numpy as np
import pytest

from _cli import cli
from arm3dof import load_robot, load_scenario
from arm3dof.exceptions import ConfigError
from arm3dof.studies.objectives import StudyObjective
from arm3dof.studies.pareto import _non_dominated, pareto_front
from arm3dof.studies.tuning import plan_tuning, run_tuning
from arm3dof.util.tomlfile import read_toml


def test_non_dominated_by_hand():
    v = np.array([[1, 5], [2, 3], [3, 4], [4, 1], [2, 3], [5, 5]], dtype=float)
    assert sorted(_non_dominated(v).tolist()) == [0, 1, 3, 4]  # [3,4] and [5,5] dominated
    archive = np.column_stack([np.arange(6.0), v])
    archive = np.vstack([archive, [9.0, np.inf, 0.0]])  # a diverged point is left out
    front = pareto_front(archive, ("J", "tv"))
    assert front.values[:, 0].tolist() == sorted(front.values[:, 0].tolist())
    assert {tuple(x) for x in front.values} == {(1.0, 5.0), (2.0, 3.0), (4.0, 1.0)}
    # scaled to [0, 1]: (0, 1), (1/3, 1/2), (1, 0): the knee is (2, 3)
    assert tuple(front.values[front.knee]) == (2.0, 3.0)
    with pytest.raises(ValueError, match="no evaluated point"):
        pareto_front(np.array([[0.0, np.inf, 1.0]]), ("J", "tv"))


def test_objectives_must_name_j():
    robot, sc = load_robot("arm3dof"), load_scenario("step").with_options(duration=0.2)
    with pytest.raises(ConfigError, match="must name J"):
        StudyObjective(robot, sc, "stsmc", objectives=("tv",))
    with pytest.raises(ConfigError, match="super-twisting"):
        StudyObjective(robot, sc, "pid", certified=True)
    code, _, err = cli(["tune", "stsmc", "--objectives", "tv,peak"])
    assert code == 2 and "expected J" in err


def _tune(tmp_path, name, *extra):
    return cli(["tune", "stsmc", "--objectives", "J,tv", "--swarm", "12", "--iters", "6",
                "--duration", "2", "--backend", "numpy", "--out", str(tmp_path / name),
                *extra])


def test_a_front_of_j_and_tv_with_its_knee_as_the_gains(tmp_path):
    code, out, err = _tune(tmp_path, "a")
    assert code == 0, err
    rows = list(csv.DictReader(open(tmp_path / "a" / "pareto.csv")))
    assert len(rows) >= 5
    j, tv = (np.array([float(r[k]) for r in rows]) for k in ("J", "tv"))
    assert np.all(np.diff(j) >= 0) and np.all(np.diff(tv) <= 0)  # a trade-off, sorted by J
    (knee,) = [r for r in rows if r["knee"] == "1"]
    gains = read_toml(tmp_path / "a" / "gains.toml")["stsmc"]
    assert gains["k1"] == [float(knee[f"k1{i}"]) for i in (1, 2, 3)]
    assert "knee of the Pareto front" in (tmp_path / "a" / "gains.toml").read_text()
    assert "gains.toml is the knee" in out
    assert (tmp_path / "a" / "pareto.png").stat().st_size > 10_000


def test_an_interrupted_front_resumes_to_the_same_front(tmp_path, monkeypatch):
    assert _tune(tmp_path, "whole")[0] == 0
    from arm3dof.cli.common import Progress

    real = Progress.update

    def stop(self, it, best=None, note=""):
        real(self, it, best, note)
        if it == 3:
            raise KeyboardInterrupt

    monkeypatch.setattr(Progress, "update", stop)
    assert _tune(tmp_path, "part")[0] == 130
    monkeypatch.setattr(Progress, "update", real)
    code, _, err = cli(["tune", "stsmc", "--objectives", "J,tv", "--swarm", "12", "--iters",
                        "6", "--duration", "2", "--backend", "numpy", "--resume",
                        str(tmp_path / "part")])
    assert code == 0, err
    for name in ("pareto.csv", "gains.toml"):
        assert (tmp_path / "part" / name).read_bytes() == \
            (tmp_path / "whole" / name).read_bytes()


def test_certified_tuning_reaches_the_region_where_it_can(tmp_path):
    """One joint of the thesis arm (the others locked, no coupling): the swarm ends inside
    the necessary and sufficient region. The coupled 3-joint arm at h = 0.01 s, in the
    thesis's box, cannot get there: the written gains report how far outside they are."""
    one = load_robot("arm3dof", joints=["joint3"])
    sc = load_scenario("step").with_options(duration=1.0)
    plan = plan_tuning(one, sc, "stsmc", swarm=10, iters=4, seed=2,
                       bounds=([1.0, 100.0, 1.0], [100.0, 1e4, 20.0]), backend="numpy",
                       certified=True)
    run = run_tuning(plan, tmp_path / "one")
    assert run.violation == 0.0
    assert not run.tuned.metrics["stsmc"].diverged
    free = run_tuning(plan_tuning(one, sc, "stsmc", swarm=10, iters=4, seed=2,
                                  bounds=([1.0, 100.0, 1.0], [100.0, 1e4, 20.0]),
                                  backend="numpy"), tmp_path / "free")
    assert free.result.cost <= run.tuned.metrics["stsmc"].cost  # the certificate costs J
    arm = load_robot("arm3dof")
    boxed = plan_tuning(arm, sc, "stsmc", swarm=6, iters=2, backend="numpy", certified=True)
    run = run_tuning(boxed, tmp_path / "thesis")
    assert run.violation is not None and run.violation > 0
    assert math.isfinite(run.tuned.metrics["stsmc"].cost)
