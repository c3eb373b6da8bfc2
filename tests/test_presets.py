"""Presets (:mod:`arm3dof.presets`): the thesis's preset file, the registry (built-in,
installed by entry point, a lab's TOML file) and :func:`preset_for` by model content."""

from __future__ import annotations

import ast
import importlib
import json
import sys
from pathlib import Path

import pytest

import arm3dof
import arm3dof.presets.registry as registry
from arm3dof.controllers import CONTROLLERS
from arm3dof.exceptions import ConfigError, UnknownName
from arm3dof.presets import (
    BUILTIN_PRESETS,
    Preset,
    available_presets,
    fingerprint_digest,
    get_preset,
    load_preset,
    preset_for,
    preset_from_table,
)
from arm3dof.robots import BUNDLED_ROBOTS, bundled_urdf_dir, load_robot
from arm3dof.thesis import PRESET, PRESET_FILE

PACKAGE = Path(arm3dof.__file__).parent
#: The step columns of a thesis table row, in order (rise, settling, overshoot, undershoot).
STEP_KEYS = ("rise_time", "settling_time", "overshoot", "undershoot")

LAB_TOML = """
name = "mylab"
description = "the published gains of a lab's UR5"
label = "paper"
fingerprints = ["{digest}"]

[scenarios.step]
duration = 4.0
note = "the paper's values (Table 3) for its step"

[controllers.pid]
gains = {{ kp = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0], ki = 0.0, kd = 0.5 }}
bounds = {{ lower = [0.0, 0.0, 0.0], upper = [10.0, 1.0, 2.0] }}
shared = true

[controllers.pid.reported.step]
rise_time = [0.1, 0.2, 0.3, 0.4, 0.5, 0.6]
"""


@pytest.fixture
def fresh_registry(monkeypatch):
    """The registry as a new process finds it (no preset loaded, entry points unread)."""
    monkeypatch.setattr(registry, "_loaded", {})
    monkeypatch.setattr(registry, "_installed", None)


def _thesis_controllers() -> dict[str, type]:
    """The built-in laws that still carry the thesis's class attributes."""
    return {n: c for n, c in CONTROLLERS.items() if getattr(c, "thesis_gains", None) is not None}


# -- the thesis's preset against the laws it names -----------------------------------------
def test_thesis_preset_fits_the_laws_it_names():
    """Every controller of thesis/preset.toml is registered, its gains are the law's gain
    names, its bounds fit the law's thesis-arm vector, and its shared flag is the law's."""
    from arm3dof.controllers import CONTROLLERS

    assert set(PRESET.controllers) == {"pid", "smc", "stsmc", "istsmc"}
    for name, c in PRESET.controllers.items():
        cls = CONTROLLERS[name]
        assert set(PRESET.gains(name) or {}) == set(cls.gain_names), name
        lower, upper = c.bounds  # type: ignore[misc]
        assert len(lower) == len(upper) == cls.vector_size(3, per_joint=False), name
        assert c.shared is cls.schema.shared_vector, name
        if c.pso:
            assert c.pso["iterations"] == cls.iterations, name
            assert c.pso["cost_weight"] == cls.cost_weight, name


def test_thesis_preset_file_and_registry_agree():
    assert PRESET_FILE.parent == PACKAGE / "thesis" and PRESET_FILE.suffix == ".toml"
    assert get_preset("thesis") is PRESET
    assert load_preset(PRESET_FILE) == PRESET
    assert PRESET.scenarios["step"].duration == 10.0
    assert PRESET.reports("step") and not PRESET.reports("sine")
    assert "Tables 5.3–5.15" in PRESET.scenarios["step"].note
    rec = PRESET.reported("stsmc", "step")
    assert rec is not None and rec["metrics"]["undershoot"] == [0.0, 0.3758, 0.0]
    assert json.loads(json.dumps(rec)) == rec  # JSON-ready, as the manifest stores it
    assert PRESET.reported("stsmc", "sine") is None and PRESET.reported("ctc", "step") is None
    assert PRESET.reported("istsmc", "step") is None  # the thesis never ran it


def test_gains_are_fresh_copies():
    g = PRESET.gains("smc")
    assert g is not None
    g["c"][0] = -1.0  # type: ignore[index]
    assert PRESET.gains("smc")["c"][0] == 7.0617  # type: ignore[index]
    assert PRESET.gains("ctc") is None and PRESET.bounds("ctc") is None
    assert PRESET.bounds("pid") == ([0.1, 0.1, 0.1], [30.0, 20.0, 20.0])


def test_the_library_has_no_static_import_of_the_thesis_package():
    """Outside arm3dof/thesis/ nothing imports it (the registry names it as a string)."""
    found = []
    for path in sorted(PACKAGE.rglob("*.py")):
        rel = path.relative_to(PACKAGE)
        if rel.parts[0] == "thesis":
            continue
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.ImportFrom):
                mod = ("." * node.level) + (node.module or "")
                if mod.lstrip(".").split(".")[0] == "thesis" or mod.startswith("arm3dof.thesis"):
                    found.append(f"{rel}:{node.lineno}")
            elif isinstance(node, ast.Import):
                found += [f"{rel}:{node.lineno}" for a in node.names
                          if a.name.startswith("arm3dof.thesis")]
    assert found == []
    assert BUILTIN_PRESETS["thesis"] == "arm3dof.thesis:PRESET"


# -- preset_for: by model content ---------------------------------------------------------
@pytest.mark.parametrize("name", sorted(BUNDLED_ROBOTS))
def test_preset_for_the_thesis_arms_and_their_copies(tmp_path, name):
    assert preset_for(load_robot(name)) is PRESET
    copy = tmp_path / "my_arm.urdf"
    copy.write_text((bundled_urdf_dir() / BUNDLED_ROBOTS[name]).read_text())
    robot = load_robot(urdf=copy)
    assert robot.name == "my_arm" and preset_for(robot) is PRESET


def test_no_preset_for_a_modified_copy_a_reduced_arm_or_ur5(tmp_path):
    text = (bundled_urdf_dir() / "arm3dof.urdf").read_text()
    assert '<mass value="5.0"/>' in text
    heavier = tmp_path / "arm3dof.urdf"
    heavier.write_text(text.replace('<mass value="5.0"/>', '<mass value="5.5"/>', 1))
    assert preset_for(load_robot(urdf=heavier)) is None
    assert preset_for(load_robot("arm3dof", lock_joints=["joint3"])) is None
    assert preset_for(load_robot("ur5")) is None


# -- a lab's preset: a TOML file, by path or installed ------------------------------------
def _lab_file(tmp_path: Path) -> Path:
    path = tmp_path / "mylab.toml"
    path.write_text(LAB_TOML.format(digest=fingerprint_digest(load_robot("ur5"))))
    return path


def test_a_lab_preset_file(tmp_path, fresh_registry):
    path = _lab_file(tmp_path)
    lab = get_preset(path)
    assert isinstance(lab, Preset) and lab.name == "mylab" and lab.label == "paper"
    assert get_preset(str(path)) == lab
    assert lab.matches(load_robot("ur5")) and not lab.matches(load_robot("arm3dof"))
    assert not lab.matches(load_robot("ur5", lock_joints=["wrist_3_joint"]))
    assert lab.gains("pid") == {"kp": [1.0, 2.0, 3.0, 4.0, 5.0, 6.0], "ki": 0.0, "kd": 0.5}
    assert lab.controllers["pid"].shared
    rec = lab.reported("pid", "step")
    assert rec is not None and rec["duration"] == 4.0 and rec["preset"] == "mylab"
    assert preset_for(load_robot("ur5")) is None  # a file is not registered


def _install(tmp_path: Path, monkeypatch, entry: str) -> None:
    """A fake installed distribution ``mylab`` with an ``arm3dof.presets`` entry point."""
    site = tmp_path / "site"
    (site / "mylab_presets").mkdir(parents=True)
    lab = _lab_file(tmp_path)
    (site / "mylab_presets" / "preset.toml").write_text(lab.read_text())
    (site / "mylab_presets" / "__init__.py").write_text(
        "from pathlib import Path\n"
        "from arm3dof.presets import load_preset\n"
        "PRESET_FILE = Path(__file__).with_name('preset.toml')\n"
        "PRESET = load_preset(PRESET_FILE)\n")
    info = site / "mylab-1.0.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: mylab\nVersion: 1.0\n")
    (info / "entry_points.txt").write_text(f"[arm3dof.presets]\nmylab = {entry}\n")
    monkeypatch.syspath_prepend(str(site))
    importlib.invalidate_caches()
    monkeypatch.delitem(sys.modules, "mylab_presets", raising=False)


@pytest.mark.parametrize("entry", ["mylab_presets:PRESET", "mylab_presets:PRESET_FILE"])
def test_an_installed_preset_is_found_by_entry_point(tmp_path, monkeypatch, fresh_registry,
                                                     entry):
    """An object or a TOML path behind the entry point; preset_for then finds the lab's
    arm, and the thesis arm still gets the thesis's preset (built-ins first)."""
    _install(tmp_path, monkeypatch, entry)
    assert available_presets()["mylab"] == f"entry point {entry}"
    lab = get_preset("mylab")
    assert lab.name == "mylab"
    assert preset_for(load_robot("ur5")) is lab
    assert preset_for(load_robot("arm3dof")) is get_preset("thesis")


def test_an_installed_preset_may_not_take_a_built_in_name(tmp_path, monkeypatch,
                                                          fresh_registry):
    _install(tmp_path, monkeypatch, "mylab_presets:PRESET")
    info = tmp_path / "site" / "mylab-1.0.dist-info" / "entry_points.txt"
    info.write_text("[arm3dof.presets]\nthesis = mylab_presets:PRESET\n")
    with pytest.raises(ConfigError, match="built-in preset"):
        available_presets()


def test_unknown_and_wrong_presets_are_refused(fresh_registry):
    with pytest.raises(UnknownName, match="unknown preset"):
        get_preset("nonsense")
    with pytest.raises(ConfigError, match="failed to load"):
        get_preset("arm3dof.nonsense:PRESET")
    with pytest.raises(ConfigError, match="not an arm3dof.presets.Preset"):
        get_preset("arm3dof.thesis:PRESET_FILE")


@pytest.mark.parametrize(("change", "message"), [
    ({"colour": "red"}, "unknown key"),
    ({"name": "my lab"}, "identifier"),
    ({"matches": "no_colon"}, "module:function"),
    ({"controllers": {"pid": {"gains": {"kp": "high"}}}}, "finite number"),
    ({"controllers": {"pid": {"gains": {"kp": [True]}}}}, "finite number"),
    ({"controllers": {"pid": {"bounds": {"lower": [1.0], "upper": [0.0]}}}}, "lower <= upper"),
    ({"controllers": {"pid": {"bounds": {"lower": [0.0], "upper": [1.0, 2.0]}}}},
     "equal lengths"),
    ({"controllers": {"pid": {"shared": "yes"}}}, "true or false"),
    ({"controllers": {"pid": {"reported": {"sine": {"rise_time": [0.1]}}}}}, "no \\[scenarios"),
    ({"controllers": {"pid": {"reported": {"step": {"rise_time": [0.1],
                                                    "overshoot": [1.0, 2.0]}}}}},
     "joint counts"),
    ({"controllers": {"pid": {"pso": {"swarms": 50}}}}, "unknown key"),
    ({"scenarios": {"step": {"duration": 0.0}}}, "duration must be > 0"),
])
def test_a_preset_table_is_checked(change, message):
    table = {"name": "mylab", "description": "", "scenarios": {"step": {"duration": 1.0}},
             "controllers": {}}
    table.update(change)
    with pytest.raises(ConfigError, match=message):
        preset_from_table(table, "mylab.toml")


def test_a_hook_that_does_not_load_is_one_clear_error():
    lab = preset_from_table({"name": "mylab", "matches": "arm3dof.nowhere:is_it",
                             "controllers": {}})
    with pytest.raises(ConfigError, match="preset hook 'arm3dof.nowhere:is_it'"):
        lab.matches(load_robot("arm3dof"))


# -- the manifest records the preset as data ----------------------------------------------
def test_manifest_stores_the_preset_and_the_figures_given():
    from arm3dof.outputs.manifest import build_manifest, controller_record
    from arm3dof.scenarios.resolve import resolve_scenario
    from arm3dof.scenarios.scenario import load_scenario

    robot = load_robot("arm3dof")
    setup = resolve_scenario(robot, load_scenario("step"))
    cls = CONTROLLERS["smc"]
    gains = {"eta": [1.0] * 3, "k": [1.0] * 3, "c": [1.0] * 3}
    given = {"preset": "x", "scenario": "step", "metrics": {"rise_time": [1.0, 2.0, 3.0]}}
    records = {"smc": controller_record(cls, gains, {}, reported=given),
               "stsmc": controller_record(CONTROLLERS["stsmc"], gains, {})}
    m = build_manifest("run", setup, records, preset=PRESET)
    assert m["robot"]["preset"] == "thesis"
    assert m["controllers"]["smc"]["reported"] == given  # the study's figures, as given
    assert m["controllers"]["stsmc"]["reported"] is None  # none given: none stored
    assert list(m["controllers"]["stsmc"])[-2:] == ["reported", "diverged_at"]
    bare = build_manifest("run", setup, {"smc": controller_record(cls, gains, {})})
    assert bare["robot"]["preset"] is None and bare["controllers"]["smc"]["reported"] is None


def test_a_run_records_its_presets_figures_for_the_scenario():
    """The study knows the preset: a thesis step's manifest carries Tables 5.3–5.15 for the
    laws the thesis reports, a sine none."""
    from arm3dof import run_experiment
    from arm3dof.scenarios.scenario import load_scenario
    from arm3dof.studies.experiment import manifest

    robot = load_robot("arm3dof")
    step = load_scenario("step").with_options(duration=0.2)
    m = manifest(run_experiment(robot, step, ["stsmc", "ctc"]))
    assert m["robot"]["preset"] == "thesis"
    assert m["controllers"]["stsmc"]["reported"] == PRESET.reported("stsmc", "step")
    assert m["controllers"]["ctc"]["reported"] is None
    sine = load_scenario("sine").with_options(duration=0.2)
    assert manifest(run_experiment(robot, sine, ["stsmc"]))["controllers"]["stsmc"][
        "reported"] is None  # the thesis reports no sine
