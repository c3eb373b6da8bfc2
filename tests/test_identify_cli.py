"""``arm3dof excite`` and ``arm3dof identify`` from the command line, and the shipped
``excite`` scenario."""

from __future__ import annotations

import numpy as np
import pytest

from _identify import excite_run, rewrite, robot
from _identify_cli import main
from arm3dof.identify.excitation import DEFAULT_ACCELERATION
from arm3dof.scenarios import available_scenarios, load_scenario
from arm3dof.simulate.references import Fourier


def test_shipped_excite_scenario_stays_inside_the_limits():
    assert "excite" in available_scenarios()
    sc = load_scenario("excite")
    assert isinstance(sc.reference, Fourier)
    r = robot("arm3dof")
    t = np.linspace(0.0, sc.duration, 4001)
    q, v, a = sc.reference.sample(t)
    assert np.all(q >= r.lower) and np.all(q <= r.upper)
    assert np.all(np.abs(v) <= 0.5 * np.asarray(r.model.velocityLimit) + 1e-9)
    assert np.abs(a).max() <= DEFAULT_ACCELERATION + 1e-9
    assert np.allclose(sc.q0, q[0]) and np.allclose(sc.v0, v[0])
    # periodic: the end joins the start
    qe, ve, _ = sc.reference.sample(np.array([sc.duration]))
    assert np.allclose(qe[0], q[0]) and np.allclose(ve[0], v[0])


def test_fourier_derivatives_are_consistent():
    sc = load_scenario("excite")
    t = np.linspace(0, 10, 20001)
    q, v, a = sc.reference.sample(t)
    dt = t[1] - t[0]
    assert np.allclose(np.gradient(q, dt, axis=0)[1:-1], v[1:-1], atol=1e-5)
    assert np.allclose(np.gradient(v, dt, axis=0)[1:-1], a[1:-1], atol=1e-4)


@pytest.mark.parametrize("name", ["ur5"])
def test_excite_writes_a_runnable_scenario(tmp_path, capsys, monkeypatch, name):
    out = tmp_path / "ex.toml"
    assert main(["excite", "--robot", name, "--out", str(out), "--seed", "3"], monkeypatch) == 0
    printed = capsys.readouterr().out
    assert "condition number" in printed
    first = out.read_bytes()
    assert main(["excite", "--robot", name, "--out", str(out)], monkeypatch) != 0
    err = capsys.readouterr().err
    assert "exists" in err
    assert main(["excite", "--robot", name, "--out", str(out), "--seed", "3", "--force"],
                monkeypatch) == 0
    assert out.read_bytes() == first  # same seed, same file
    sc = load_scenario(out).for_robot(robot(name))
    assert sc.n == robot(name).nv and isinstance(sc.reference, Fourier)


def test_identify_command(tmp_path, capsys, monkeypatch):
    run = excite_run("arm3dof", tmp_path / "run")
    out = tmp_path / "id"
    assert main(["identify", str(run), "--out", str(out), "--validate", str(run)],
                monkeypatch) == 0
    printed = capsys.readouterr().out
    for joint in robot("arm3dof").joint_names:
        assert joint in printed
    assert "condition number" in printed and "on validation" in printed
    assert sorted(p.name for p in out.iterdir()) == ["identified.toml", "model.urdf",
                                                       "torque_fit.png"]
    bad = rewrite(run / "trajectory.csv", lambda h, rows: (h, rows[:20]), tmp_path / "b.csv")
    code = main(["identify", str(bad), "--out", str(tmp_path / "no")], monkeypatch)
    err = capsys.readouterr().err.strip()
    assert code != 0 and "at least" in err and len(err.splitlines()) == 1
    assert not (tmp_path / "no").exists()
