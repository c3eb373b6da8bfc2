"""The views a run offers from the command and the API: ``--viz live`` (meshcat's own server,
stopped at the end), ``--speed``, the disturbance window on the figures, and an experiment
shown in a notebook."""

from __future__ import annotations

import urllib.request

import pytest

from _cli import cli
from arm3dof import load_robot, load_scenario
from arm3dof.studies import experiment
from arm3dof.studies.experiment import run_experiment
from arm3dof.viz.scene import scene_metadata


@pytest.fixture
def no_figures(monkeypatch):
    monkeypatch.setattr("arm3dof.studies.experiment._write_figures", lambda exp, out: [])


def test_viz_live_serves_the_run_and_stops_the_server(tmp_path, monkeypatch, no_figures):
    """The real server is started; ``wait`` (Ctrl-C in use) is replaced by a fetch of the
    viewer page, then the scene is closed: the server is gone afterwards."""
    from arm3dof.viz.scene import live as live_mod

    seen: dict[str, object] = {}

    def wait(self, timeout=None, poll=0.2):
        with urllib.request.urlopen(self.url, timeout=10) as page:
            seen["status"] = page.status
        seen["speed"] = self.metadata["speed"]
        seen["tracks"] = self.metadata["tracks"]
        self.close()
        seen["running after"] = self.running
        return "interrupted"

    monkeypatch.setattr(live_mod.LiveScene, "wait", wait)
    out = tmp_path / "run"
    code, stdout, err = cli(["run", "step", "--controller", "pid,stsmc", "--duration", "0.5",
                             "--viz", "live", "--speed", "0.5", "--out", str(out)])
    assert code == 0, err
    assert seen["status"] == 200
    assert seen["speed"] == 0.5
    assert seen["tracks"] == ["PID", "STSMC"]
    assert seen["running after"] is False
    assert "live 3-D scene at http://127.0.0.1:" in stdout
    assert "live scene stopped (interrupted)" in stdout
    assert (out / "scene.html").is_file()  # the static scene stays


def test_speed_sets_the_scenes_initial_speed(tmp_path, no_figures):
    out = tmp_path / "run"
    code, _, err = cli(["run", "step", "--duration", "0.2", "--viz", "html", "--speed", "2",
                        "--out", str(out)])
    assert code == 0, err
    assert scene_metadata((out / "scene.html").read_text(encoding="utf-8"))["speed"] == 2.0


def test_the_default_speed_is_the_scenes(tmp_path, no_figures):
    from arm3dof.viz.scene.controls import DEFAULT_SPEED

    code, usage, _ = cli(["run", "--help"])
    assert f"(default {DEFAULT_SPEED:g}:" in " ".join(usage.split())
    out = tmp_path / "run"
    assert cli(["run", "step", "--duration", "0.2", "--viz", "html", "--out", str(out)])[0] == 0
    meta = scene_metadata((out / "scene.html").read_text(encoding="utf-8"))
    assert meta["speed"] == DEFAULT_SPEED


@pytest.mark.parametrize("speed", ["0", "-1", "11", "nan", "fast"])
def test_a_bad_speed_is_refused_before_anything_is_created(tmp_path, speed):
    out = tmp_path / "run"
    code, _, err = cli(["run", "step", "--viz", "html", "--speed", speed, "--out", str(out)])
    assert code == 2
    assert "--speed" in err and "(0, 10]" in err
    assert not out.exists()


def test_the_figures_shade_the_scenarios_disturbance(monkeypatch, tmp_path):
    robot = load_robot("arm3dof")
    calls: list[object] = []

    def fake(runs, out_dir, prefix="", **kw):
        calls.append(kw.get("disturbance_window"))
        return []

    monkeypatch.setattr("arm3dof.viz.plots.write_figure_set", fake)
    for name in ("disturbance", "step"):
        sc = load_scenario(name).with_options(duration=0.2)
        exp = run_experiment(robot, sc, ["pid"])
        experiment._write_figures(exp, tmp_path)
    pulses, none = calls
    assert none is None
    assert pulses and all(hasattr(p, "start") and hasattr(p, "end") for p in pulses)  # type: ignore[union-attr]


def test_an_experiment_shows_its_metrics_in_a_notebook():
    exp = run_experiment(load_robot("arm3dof"), load_scenario("step").with_options(duration=0.3),
                         ["pid", "smc"])
    html = exp._repr_html_()
    assert "cost J" in html and "step · arm3dof" in html
    assert html.count("<h4>") == 2 and "PID" in html and "SMC" in html
