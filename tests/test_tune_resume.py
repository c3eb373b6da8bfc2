"""``tune --resume`` continues only the problem it was started on; a tuning run's work is
bounded as a product before it starts; what ``tune`` says beside the tuned gains (bound
warnings by joint name, the default gains' J off the thesis's presets, the native compile
outside the progress estimate)."""

from __future__ import annotations

import re

import numpy as np
import pytest

from arm3dof import load_robot, load_scenario
from arm3dof.cli import main
from arm3dof.exceptions import ConfigError
from arm3dof.model.mismatch import PlantChange
from arm3dof.studies import tuning

ARM = load_robot("arm3dof")
STEP = load_scenario("step").with_options(duration=0.1)
LONG = load_scenario("step").with_options(duration=100.0)  # 10,000 control periods


def plan(robot=ARM, scenario=STEP, controller="stsmc", **kw):
    kw = {"swarm": 2, "iters": 1, "backend": "numpy", **kw}
    return tuning.plan_tuning(robot, scenario, controller, **kw)


@pytest.fixture(scope="module")
def started(tmp_path_factory):
    out = tmp_path_factory.mktemp("tune") / "run"
    tuning.run_tuning(plan(), out)
    return out


def test_the_same_problem_resumes(started):
    tuning.check_resume(plan(iters=3), started)  # more iterations: the same problem


def _payload_urdf(tmp_path):
    text = ARM.urdf_path.read_text(encoding="utf-8")
    masses = list(re.finditer(r'<mass value="([^"]+)"', text))
    last = masses[-1]
    changed = (text[:last.start(1)] + repr(float(last.group(1)) * 1.5)
               + text[last.end(1):])
    path = tmp_path / "heavier.urdf"
    path.write_text(changed, encoding="utf-8")
    return path


@pytest.mark.parametrize("change, named", [
    (lambda tmp: {"scenario": STEP.with_options(duration=0.2)}, "duration"),
    (lambda tmp: {"plant": {"payload": 1.0}}, "plant"),
    (lambda tmp: {"switching": "sign"}, "options"),
    (lambda tmp: {"seed": 3}, "seed"),
    (lambda tmp: {"w": 0.2}, "w"),
    (lambda tmp: {"plants": (PlantChange(payload=0.5),)}, "robust plants"),
    (lambda tmp: {"robot": load_robot(urdf=_payload_urdf(tmp))}, "robot"),
])
def test_a_different_problem_is_refused_naming_what_differs(started, tmp_path, change,
                                                            named):
    before = (started / "checkpoint.npz").read_bytes()
    with pytest.raises(ConfigError) as err:
        tuning.check_resume(plan(**change(tmp_path)), started)
    line = str(err.value)
    assert "\n" not in line and "different tuning configuration" in line
    assert named in line and "in the checkpoint" in line
    assert (started / "checkpoint.npz").read_bytes() == before


def test_another_arm3dof_version_is_refused(started, monkeypatch):
    import arm3dof.version

    monkeypatch.setattr(arm3dof.version, "__version__", "0.0.0-other")
    with pytest.raises(ConfigError, match=r"arm3dof \(\"0\.0\.0-other\" now"):
        tuning.check_resume(plan(), started)


def test_another_controller_is_refused(started):
    with pytest.raises(ConfigError, match="controller"):
        tuning.check_resume(plan(controller="smc", bounds=None), started)


def test_the_cli_resume_of_another_duration_is_one_line(started, capfd):
    code = main(["tune", "stsmc", "--swarm", "2", "--iters", "2", "--backend", "numpy",
                 "--duration", "0.3", "--resume", str(started)])
    err = capfd.readouterr().err.strip().splitlines()
    assert code != 0 and len(err) == 1
    assert err[0].startswith("arm3dof: error: --resume") and "duration (0.3 now" in err[0]


@pytest.mark.parametrize("kw, words", [
    ({"swarm": 1000, "iters": 20000}, "simulations"),
    ({"swarm": 1000, "iters": 5000, "scenario": LONG}, "joint-steps"),
    ({"swarm": 20, "iters": 5000, "samples": 50, "scenario": LONG}, "joint-steps"),
])
def test_work_is_bounded_as_a_product_before_anything_is_drawn(kw, words, monkeypatch):
    from arm3dof.studies.sweep import draws

    monkeypatch.setattr(draws, "draw_samples", lambda *a, **k: pytest.fail("drawn"))
    with pytest.raises(ConfigError) as err:
        plan(**kw)
    line = str(err.value)
    assert words in line and "at most" in line and "\n" not in line
    if words == "joint-steps":
        assert re.search(r"about [\d.]+ (h|days|min) on the native loop", line), line


def test_each_factor_under_its_bound_but_the_product_over_is_refused():
    with pytest.raises(ConfigError, match="joint-steps"):
        plan(scenario=LONG, swarm=1000, iters=4000)  # 4e6 runs: under MAX_EVALUATIONS


def test_samples_are_drawn_once_the_work_is_checked():
    p = plan(samples=3, controller="pid")
    assert len(p.plants) == 3 and p.objective() is p.objective()  # built once, in the plan
    with pytest.raises(ConfigError, match="not both"):
        plan(samples=3, plants=(PlantChange(),))


def test_bound_words_name_joints_like_the_tables():
    p = plan()  # STSMC on the thesis arm: one gain per joint
    words = tuning.bound_words(p, [("k1", 2, "upper"), ("k2", 0, "lower")])
    assert words == ["k1[joint3] on its upper bound", "k2[joint1] on its lower bound"]
    shared = plan(controller="pid")  # PID on the thesis arm: one gain for every joint
    assert tuning.bound_words(shared, [("kp", 0, "lower")]) == ["kp on its lower bound"]


def test_off_the_thesis_arm_tune_prints_the_default_gains_j(tmp_path, capfd):
    code = main(["tune", "pid", "--robot", "ur5", "--swarm", "2", "--iters", "1",
                 "--duration", "0.2", "--backend", "numpy", "--out", str(tmp_path / "u")])
    out, err = capfd.readouterr()
    assert code == 0, err
    assert "thesis's gains" not in out and "thesis gains'" not in out
    m = re.search(r"default gains: J = ([\d.e+-]+) \(w = 0\.1\), tuned: best J = ", out)
    assert m, out
    import json

    manifest = json.loads((tmp_path / "u" / "manifest.json").read_text())
    j = manifest["tune"]["default_gains_cost"]
    assert j == pytest.approx(float(m.group(1)), rel=1e-5)
    from arm3dof.studies.experiment import run_experiment

    ur5 = load_robot("ur5")  # J of the default gains' own run, as `arm3dof run` gives it
    ref = run_experiment(ur5, load_scenario("step").with_options(duration=0.2), ["pid"],
                         backend="numpy")
    assert j == pytest.approx(ref.metrics["pid"].cost, rel=1e-9)
    assert "over the default gains'" in out


def test_on_the_thesis_arm_the_hint_names_the_thesis_gains(tmp_path, capfd):
    code = main(["tune", "stsmc", "--swarm", "2", "--iters", "1", "--duration", "0.2",
                 "--backend", "numpy", "--out", str(tmp_path / "t")])
    out, err = capfd.readouterr()
    assert code == 0, err
    assert "with the thesis's gains:" in out and "over the thesis gains'" in out
    assert "default gains: J" not in out


def test_the_native_loop_is_loaded_before_the_progress_estimate_starts(tmp_path,
                                                                       monkeypatch, capfd):
    from arm3dof.cli import common
    from arm3dof.studies.pso import Objective

    order: list[str] = []
    real_prepare, real_init = Objective.prepare, common.Progress.__init__

    def prepare(self, x):
        order.append("prepare")
        evaluations = self.evaluations
        real_prepare(self, x)
        assert self.evaluations == evaluations  # the warm-up is not counted

    def init(self, *a, **k):
        order.append("progress")
        real_init(self, *a, **k)

    monkeypatch.setattr(Objective, "prepare", prepare)
    monkeypatch.setattr(common.Progress, "__init__", init)
    code = main(["tune", "pid", "--swarm", "2", "--iters", "1", "--duration", "0.2",
                 "--out", str(tmp_path / "p")])
    assert code == 0, capfd.readouterr().err
    assert order == ["prepare", "progress"]


def test_a_tuned_result_is_the_same_with_checkpoints_spaced_out(tmp_path, monkeypatch):
    """Checkpoints are written at most every CHECKPOINT_EVERY s (and always last): the
    result and the final checkpoint are those of writing one after every iteration."""
    from arm3dof.studies import pso

    runs = {}
    for every in (0.0, 1e9):
        monkeypatch.setattr(pso, "CHECKPOINT_EVERY", every)
        out = tmp_path / f"every{every:g}"
        runs[every] = tuning.run_tuning(plan(iters=3, controller="pid"), out).result
        with np.load(out / "checkpoint.npz") as ck:
            assert int(ck["iteration"]) == 3
    np.testing.assert_array_equal(runs[0.0].vector, runs[1e9].vector)
    assert runs[0.0].history == runs[1e9].history
