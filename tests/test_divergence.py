"""A diverged law: ``run --viz html`` still draws the scene (the diverged arm stops where
it diverged), and a robust tuning statistic over plants that diverge costs inf, not NaN."""

from __future__ import annotations

import warnings

import numpy as np

from _urdfs import put
from arm3dof import load_robot
from arm3dof.cli import main

ARM = load_robot("arm3dof")


def test_a_diverged_run_still_gets_its_scene(tmp_path, monkeypatch, capfd):
    """``run --controller all --viz html`` with one law diverging: the scene refused the
    NaNs and nothing was written; now the diverged arm stops where it diverged."""
    monkeypatch.chdir(tmp_path)
    put(tmp_path / "huge.toml", "[pid]\nkp = 1e9\nki = 1e9\nkd = 1e9\n"
        "[smc]\neta = [0.1]\nk = [20.0]\nc = [5.0]\n")
    code = main(["run", "step", "--controllers", "pid,smc", "--gains", "huge.toml",
                 "--duration", "0.5", "--viz", "html", "--out", "out"])
    assert code == 4
    assert "PID diverged at t" in capfd.readouterr().err
    assert (tmp_path / "out" / "scene.html").stat().st_size > 100_000


def test_a_robust_quantile_of_diverged_plants_is_inf_not_nan():
    """Found by the CLI fuzz test: ``--statistic 0.9`` interpolated between two diverged
    plants (inf − inf) and gave the particle the cost NaN, with a RuntimeWarning; a
    particle that diverges on any plant costs inf."""
    from arm3dof import load_scenario
    from arm3dof.model.mismatch import PlantChange
    from arm3dof.studies.pso import Objective

    plants = [PlantChange(payload=p) for p in (0.0, 1.0, 2.0)]
    obj = Objective(ARM, load_scenario("step").with_options(duration=0.2), "stsmc",
                    plants=plants, statistic=0.9, backend="numpy")
    x = np.array([[1e9] * 9, [15, 15, 15, 0.1, 0.1, 0.1, 5, 5, 5]], dtype=float)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        cost = obj(x)
    assert cost[0] == np.inf and np.isfinite(cost[1])
