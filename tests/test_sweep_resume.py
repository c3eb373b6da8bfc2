"""A sweep's resume continues only what was started, and runs only the code the user names.

Classes covered (each with several members, not one example):

* plug-ins: a resume imports a plug-in (file or module) only when the user names it again
  or passes ``--trust-plugins``, never one named only in ``sweep.json``, and never a file
  whose bytes changed;
* the problem: a URDF changed between runs, an edited ``sweep.json`` (any key, any type,
  another format or version), another seed, scenario or gains, a chunk whose checksum is
  valid but whose content is not this sweep's: refused in one line or recomputed with a
  warning, never a traceback, never mixed;
(bounded work and the progress rate: tests/test_sweep_bounds.py).
"""

from __future__ import annotations

import csv
import hashlib
import io
import json
import re
import shutil
import textwrap
from pathlib import Path

import pytest

from _cli import cli
from _sweeps import one_line_error, urdf_with_mass
from arm3dof.exceptions import ConfigError
from arm3dof.robots import load_robot
from arm3dof.scenarios import load_scenario
from arm3dof.studies.sweep import plugins as sweep_plugins
from arm3dof.studies.sweep import run_sweep
from arm3dof.studies.sweep.config import config_digest

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "controllers" / "pd_gravity.py"
BASE = ["sweep", "step", "--samples", "6", "--chunk", "2", "--duration", "0.3", "--seed", "4"]


def _interrupt(out: Path, chunk: int = 1) -> None:
    """Make ``out`` an interrupted sweep: one chunk and the assembled files gone."""
    next((out / "chunks").glob(f"chunk-{chunk:05d}-*.csv")).unlink()
    for name in ("samples.csv", "summary.json", "boxplots.png"):
        (out / name).unlink()


def _write_config(out: Path, config: dict, *, redigest: bool = True) -> None:
    if redigest:
        config["digest"] = config_digest(config)
    (out / "sweep.json").write_text(json.dumps(config))


def _snapshot(out: Path) -> dict[str, bytes]:
    return {str(p.relative_to(out)): p.read_bytes() for p in sorted(out.rglob("*"))
            if p.is_file() and p.name != ".lock"}


@pytest.fixture(scope="module")
def _plugin_sweeps(tmp_path_factory):
    """Once per module: a finished sweep with the example plug-in (its own copy of the
    file) and an interrupted copy of it."""
    root = tmp_path_factory.mktemp("plugin")
    src = root / "plug" / "pd_gravity_copy.py"
    src.parent.mkdir()
    shutil.copy(EXAMPLE, src)
    spec = f"{src}:PDGravity"
    whole, part = root / "whole", root / "part"
    for out in (whole, part):
        code, _, err = cli([*BASE, "--controllers", f"smc,{spec}", "--out", str(out)])
        assert code == 0, err
    _interrupt(part)
    return whole, part, spec, src


@pytest.fixture()
def plugin_sweep(_plugin_sweeps, tmp_path):
    """The plug-in sweeps, the interrupted one copied for this test (the plug-in file is
    put back as it was after the test)."""
    whole, part, spec, src = _plugin_sweeps
    mine = tmp_path / "part"
    shutil.copytree(part, mine)
    data = src.read_bytes()
    yield whole, mine, spec, src
    src.write_bytes(data)


# -- plug-ins: only what the user names runs -------------------------------------------------
def test_resume_refuses_a_plugin_it_was_not_told_to_run(plugin_sweep):
    whole, part, spec, src = plugin_sweep
    before = _snapshot(part)
    line = one_line_error(*cli([*BASE, "--resume", str(part)])[::2])
    assert f"would execute the plug-in file {src.resolve()}" in line
    assert f"--controllers {src.resolve()}:PDGravity" in line and "--trust-plugins" in line
    assert _snapshot(part) == before  # refused before anything was touched
    # a built-in named alone does not allow the plug-in either
    line = one_line_error(*cli([*BASE, "--resume", str(part), "--controllers", "smc"])[::2])
    assert "would execute" in line


@pytest.mark.parametrize("allow", [["--controllers", "{spec}"],
                                   ["--controllers", "smc,{spec}"],
                                   ["--trust-plugins"]])
def test_resume_runs_the_plugin_the_user_allows(plugin_sweep, allow):
    whole, part, spec, _ = plugin_sweep
    code, _, err = cli([*BASE, "--resume", str(part), *[a.format(spec=spec) for a in allow]])
    assert code == 0, err
    for name in ("samples.csv", "summary.json"):
        assert (part / name).read_bytes() == (whole / name).read_bytes()


@pytest.mark.parametrize("allow", [["--controllers", "{spec}"], ["--trust-plugins"]])
def test_a_plugin_file_changed_since_the_start_is_refused(plugin_sweep, allow):
    """Named or trusted, a file whose bytes changed would mix two laws in one sweep."""
    whole, part, spec, src = plugin_sweep
    src.write_text(src.read_text() + "\n# edited\n")
    line = one_line_error(*cli([*BASE, "--resume", str(part),
                                 *[a.format(spec=spec) for a in allow]])[::2])
    assert f"{src.resolve()} changed since the sweep started" in line
    src.unlink()
    line = one_line_error(*cli([*BASE, "--resume", str(part),
                                 *[a.format(spec=spec) for a in allow]])[::2])
    assert "is gone" in line


@pytest.mark.parametrize("named", ["stsmc", "pid,smc", "{other}:PDGravity"])
def test_naming_a_controller_the_sweep_does_not_use_is_refused(plugin_sweep, tmp_path,
                                                               named):
    whole, part, spec, _ = plugin_sweep
    other = tmp_path / "other.py"
    shutil.copy(EXAMPLE, other)
    line = one_line_error(*cli([*BASE, "--resume", str(part), "--controllers",
                                 named.format(other=other)])[::2])
    assert "the sweep does not use" in line


def _forged(tmp_path: Path, source: str, digest: str) -> Path:
    """A sweep directory someone sent: a built-in sweep whose sweep.json (digest
    recomputed, as anyone can) names ``source`` as its controller."""
    out = tmp_path / "sent"
    code, _, err = cli([*BASE, "--controllers", "smc", "--out", str(out)])
    assert code == 0, err
    config = json.loads((out / "sweep.json").read_text())
    config["sources"] = [source]
    config["plugins"] = {source: digest}
    _write_config(out, config)
    _interrupt(out)
    return out


@pytest.mark.parametrize("kind", ["file", "module", "module-in-cwd"])
def test_a_plugin_named_only_in_sweep_json_is_never_imported(tmp_path, monkeypatch, kind):
    evil_dir = tmp_path / "evil"
    evil_dir.mkdir()
    marker = tmp_path / "EXECUTED"
    code = textwrap.dedent(f"""
        from pathlib import Path
        Path({str(marker)!r}).write_text("ran")
        from arm3dof.controllers.smc import SMC as Evil
    """)
    name = f"evil_{kind.replace('-', '_')}"
    (evil_dir / f"{name}.py").write_text(code)
    if kind == "file":
        source = f"{(evil_dir / f'{name}.py').resolve()}:Evil"
    else:
        source = f"{name}:Evil"
        if kind == "module":
            monkeypatch.syspath_prepend(str(evil_dir))
        else:
            monkeypatch.chdir(evil_dir)
            monkeypatch.syspath_prepend("")
    digest = hashlib.sha256((evil_dir / f"{name}.py").read_bytes()).hexdigest()
    out = _forged(tmp_path, source, digest)
    line = one_line_error(*cli([*BASE, "--resume", str(out)])[::2])
    assert "would execute" in line and "--trust-plugins" in line
    assert (str(evil_dir) in line) if kind == "file" else (f"the module {name}" in line)
    assert not marker.exists()


def test_an_installed_entry_point_loads_without_asking(monkeypatch):
    """Installed packages' plug-ins are installed code; other modules are not."""
    with pytest.raises(ConfigError, match="would execute the module pkg.laws"):
        sweep_plugins.check_plugins(["smc", "pkg.laws:Mine"], {}, None, False, "d")
    monkeypatch.setattr(sweep_plugins, "_installed", lambda: {"pkg.laws:Mine"})
    sweep_plugins.check_plugins(["smc", "pkg.laws:Mine"], {}, None, False, "d")


def test_trust_plugins_needs_resume(tmp_path):
    line = one_line_error(*cli([*BASE, "--trust-plugins", "--out", str(tmp_path / "x")])[::2])
    assert "--trust-plugins goes with --resume" in line
    assert not (tmp_path / "x").exists()


# -- the problem: what the chunks were computed for ------------------------------------------
@pytest.fixture(scope="module")
def _builtin_sweeps(tmp_path_factory):
    root = tmp_path_factory.mktemp("builtin")
    whole, part = root / "whole", root / "part"
    for out in (whole, part):
        code, _, err = cli([*BASE, "--controllers", "smc,stsmc", "--out", str(out)])
        assert code == 0, err
    _interrupt(part)
    return whole, part


@pytest.fixture()
def builtin_sweep(_builtin_sweeps, tmp_path):
    """A finished built-in sweep and an interrupted copy of it for this test alone."""
    whole, part = _builtin_sweeps
    mine = tmp_path / "part"
    shutil.copytree(part, mine)
    return whole, mine


@pytest.mark.parametrize("change", ["mass", "length"])
def test_a_urdf_changed_between_runs_is_refused(tmp_path, change):
    urdf = urdf_with_mass(tmp_path, "5.0")
    out = tmp_path / "u"
    argv = [*BASE, "--controllers", "smc", "--urdf", str(urdf)]
    assert cli([*argv, "--out", str(out)])[0] == 0
    _interrupt(out)
    text = urdf.read_text()
    if change == "mass":
        urdf.write_text(text.replace('<mass value="5.0"/>', '<mass value="1.0"/>', 1))
    else:
        m = re.search(r'<joint[^>]*type="revolute"[^>]*>.*?(<origin[^>]*xyz="[^"]+")', text,
                      re.S)
        assert m is not None
        urdf.write_text(text.replace(m.group(1), '<origin xyz="0 0 0.123"', 1))
    before = _snapshot(out)
    line = one_line_error(*cli([*BASE, "--resume", str(out)])[::2])
    assert f"the robot {urdf} now has another model" in line
    assert _snapshot(out) == before
    # the API with the new robot: the same refusal, named
    robot = load_robot(urdf=urdf)
    with pytest.raises(ConfigError, match="robot's model"):
        run_sweep(robot, load_scenario("step").with_options(duration=0.3), ["smc"], 6, 4,
                  out, chunk_size=2, resume=True)


def _edits():
    """(id, edit of the stored configuration, recompute the digest?, words)."""
    def setk(key, value):
        return lambda c: c.__setitem__(key, value)

    def sub(key, sk, value):
        return lambda c: c[key].__setitem__(sk, value)

    def delete(key):
        return lambda c: c.pop(key)

    return [
        ("empty", lambda c: c.clear(), False, "has no"),
        ("list", None, False, "a JSON list"),
        ("seed-edited", setk("seed", 5), False, "was edited"),
        ("samples-edited", setk("samples", 8), False, "was edited"),
        ("gains-edited", lambda c: c["gains"]["smc"].__setitem__("eta", [9.0]), False,
         "was edited"),
        ("no-digest", delete("digest"), False, "has no digest"),
        ("samples-str", setk("samples", "6"), True, "samples has the wrong type"),
        ("seed-float", setk("seed", 4.5), True, "seed has the wrong type"),
        ("seed-bool", setk("seed", True), True, "seed has the wrong type"),
        ("gains-null", setk("gains", None), True, "gains has the wrong type"),
        ("robot-list", setk("robot", []), True, "robot has the wrong type"),
        ("robot-empty", setk("robot", {}), True, "robot must hold"),
        ("scenario-no-data", lambda c: c["scenario"].pop("data"), True, "scenario must hold"),
        ("controllers-int", setk("controllers", 3), True, "controllers has the wrong type"),
        ("sources-short", setk("sources", ["smc"]), True, "equally long"),
        ("gain-text", sub("gains", "smc", {"eta": "x"}), True, "gains of smc"),
        ("w-missing", sub("w", "smc", None), True, "options or w of smc"),
        ("mass-range", sub("distributions", "mass_scale", [0.8]), True, "distributions"),
        ("chunk-zero", setk("chunk_size", 0), True, "chunk_size must be >= 1"),
        ("plugins-list", setk("plugins", []), True, "plugins has the wrong type"),
        ("old-format", setk("format", 1), True, "a sweep in another format (1, not 2"),
        ("version", setk("arm3dof", "0.0.1"), True, "the arm3dof version"),
        ("numpy", sub("libraries", "numpy", "1.0.0"), True, "NumPy or Pinocchio version"),
        ("robot-digest", setk("robot_model", "0" * 64), True, "another model"),
    ]


@pytest.mark.parametrize(("edit", "redigest", "words"), [e[1:] for e in _edits()],
                         ids=[e[0] for e in _edits()])
def test_an_edited_sweep_json_is_one_line(builtin_sweep, edit, redigest, words):
    """{} used to be a KeyError, wrong types a TypeError or AttributeError, an edited seed a
    resume that mixed chunks of two seeds: each is now one line, nothing touched."""
    _, part = builtin_sweep
    config = json.loads((part / "sweep.json").read_text())
    if edit is None:
        (part / "sweep.json").write_text(json.dumps([config]))
    else:
        edit(config)
        _write_config(part, config, redigest=redigest)
    before = _snapshot(part)
    line = one_line_error(*cli([*BASE, "--resume", str(part)])[::2])
    assert words in line
    assert _snapshot(part) == before


def _mutations(config: dict, rng) -> list[tuple[str, object]]:
    """Every path of the configuration (dicts and lists, down to the leaves)."""
    paths: list[tuple[str, object]] = []

    def walk(node, path):
        if isinstance(node, dict):
            for k, v in node.items():
                paths.append((f"{path}.{k}", (node, k)))
                walk(v, f"{path}.{k}")
        elif isinstance(node, list):
            for i, v in enumerate(node):
                paths.append((f"{path}[{i}]", (node, i)))
                walk(v, f"{path}[{i}]")

    walk(config, "")
    return paths


def test_any_edit_of_sweep_json_is_one_line_or_a_plan(builtin_sweep):
    """Seeded random edits of every kind (a key removed, a value of another type, a number
    out of range) at random places, the digest recomputed as a forger would: planning the
    resume either works or raises ConfigError (one line) — never another exception."""
    import random

    from arm3dof.studies.sweep import plan_from_directory

    _, part = builtin_sweep
    pristine = json.loads((part / "sweep.json").read_text())
    rng = random.Random(21)
    values = [None, True, -1, 0, 1e308, -1e-300, "x", "", [], [1.0], {}, {"a": 1}, 2**70]
    outcomes = {"refused": 0, "planned": 0}
    for _ in range(60):
        config = json.loads(json.dumps(pristine))
        paths = [p for p in _mutations(config, rng) if p[0] != ".digest"]
        _, (node, key) = rng.choice(paths)
        if rng.random() < 0.3 and isinstance(node, dict):
            del node[key]
        else:
            node[key] = rng.choice(values)
        _write_config(part, config)
        try:
            plan_from_directory(part)
        except ConfigError as exc:
            assert "\n" not in str(exc)
            outcomes["refused"] += 1
        else:
            outcomes["planned"] += 1
    assert outcomes["refused"] > 30


@pytest.mark.parametrize("what", ["seed", "scenario", "gains", "controllers", "samples"])
def test_the_api_resume_names_what_differs(builtin_sweep, what):
    _, part = builtin_sweep
    arm = load_robot("arm3dof")
    sc = load_scenario("step").with_options(duration=0.3)
    args = {"controllers": ["smc", "stsmc"], "samples": 6, "seed": 4, "gains": None}
    words = {"seed": "seed: 4 in sweep.json, 5 now", "scenario": "scenario.",
             "gains": "gains.smc.eta", "controllers": "controllers", "samples": "samples: 6"}
    if what == "seed":
        args["seed"] = 5
    elif what == "scenario":
        sc = sc.with_options(duration=0.4)
    elif what == "gains":
        config = json.loads((part / "sweep.json").read_text())
        gains = {k: dict(v) for k, v in config["gains"].items()}
        gains["smc"]["eta"] = [x * 2 for x in gains["smc"]["eta"]]
        args["gains"] = gains
    elif what == "controllers":
        args["controllers"] = ["smc", "pid"]
    else:
        args["samples"] = 8
    with pytest.raises(ConfigError, match=re.escape(words[what])):
        run_sweep(arm, sc, args["controllers"], args["samples"], args["seed"], part,
                  chunk_size=2, gains=args["gains"], resume=True)


def _rename_to_checksum(path: Path, data: bytes) -> Path:
    """Write ``data`` as a chunk file with a valid checksum (the sweep's key and bytes)."""
    key = json.loads((path.parents[1] / "sweep.json").read_text())["digest"]
    digest = hashlib.sha256(f"{key}\n".encode() + data).hexdigest()[:32]
    new = path.with_name(f"{path.name[:11]}-{digest}.csv")
    path.unlink()
    new.write_bytes(data)
    return new


def _edit_rows(data: bytes, edit) -> bytes:
    rows = list(csv.reader(io.StringIO(data.decode())))
    edit(rows)
    buf = io.StringIO()
    csv.writer(buf, lineterminator="\n").writerows(rows)
    return buf.getvalue().encode()


def _setcell(r, c, v):
    def edit(rows):
        rows[r][c] = v
    return edit


CHUNK_EDITS = {
    "controller": (_setcell(1, 1, "pid"), "controller"),
    "sample": (_setcell(1, 0, "7"), "sample"),
    "payload": (_setcell(2, 2, "0.5"), "drawn parameters"),
    "noise-seed": (_setcell(1, 5, "12"), "drawn parameters"),
    "flag": (_setcell(1, 6, "2"), "a flag"),
    "number": (_setcell(1, 9, "abc"), "is not a number"),
    "header": (_setcell(0, 3, "mass"), "columns"),
    "extra-field": (lambda rows: rows[1].append("1"), "fields"),
    "swapped-rows": (lambda rows: rows.__setitem__(slice(1, 3), rows[2:0:-1]),
                     "controller"),
}


@pytest.mark.parametrize("damage", sorted(CHUNK_EDITS))
def test_a_chunk_with_a_valid_checksum_but_wrong_content_is_recomputed(builtin_sweep, damage,
                                                                      caplog):
    """It used to pass the checksum and crash the summary with a traceback (or be summed
    under another controller): now its content is checked, a one-line warning says what
    is wrong, and it is computed again."""
    whole, part = builtin_sweep
    chunk = next((part / "chunks").glob("chunk-00002-*.csv"))
    edit, words = CHUNK_EDITS[damage]
    _rename_to_checksum(chunk, _edit_rows(chunk.read_bytes(), edit))
    with caplog.at_level("WARNING"):
        code, _, err = cli([*BASE, "--resume", str(part)])
    assert code == 0, err
    warned = [r.getMessage() for r in caplog.records if "chunk-00002" in r.getMessage()]
    assert len(warned) == 1 and words in warned[0] and "computed again" in warned[0]
    for name in ("samples.csv", "summary.json"):
        assert (part / name).read_bytes() == (whole / name).read_bytes()


@pytest.mark.parametrize("other", ["seed", "distributions"])
def test_a_chunk_of_another_sweep_is_recomputed(builtin_sweep, tmp_path, other, caplog):
    """A chunk of another seed (or other distributions) with its own valid checksum, put in
    place of a missing one: its drawn parameters are not this sweep's."""
    whole, part = builtin_sweep
    foreign = tmp_path / "foreign"
    extra = ["--seed", "5"] if other == "seed" else ["--payload-max", "1"]
    code, _, err = cli([*BASE, "--controllers", "smc,stsmc", *extra, "--out", str(foreign)])
    assert code == 0, err
    src = next((foreign / "chunks").glob("chunk-00001-*.csv"))
    shutil.copy(src, part / "chunks" / src.name)  # as it was: another sweep's checksum
    for c in (0, 2):  # and with this sweep's checksum (anyone can compute it)
        theirs = next((foreign / "chunks").glob(f"chunk-{c:05d}-*.csv"))
        _rename_to_checksum(next((part / "chunks").glob(f"chunk-{c:05d}-*.csv")),
                            theirs.read_bytes())
    with caplog.at_level("WARNING"):
        assert cli([*BASE, "--resume", str(part)])[0] == 0
    assert "written by a sweep with other settings" in caplog.text
    assert caplog.text.count("another seed, distributions or controllers") == 2
    for name in ("samples.csv", "summary.json"):
        assert (part / name).read_bytes() == (whole / name).read_bytes()


@pytest.mark.parametrize("edit", ["seed", "duration", "gains", "chunk_size"])
def test_a_rewritten_sweep_json_recomputes_every_chunk(builtin_sweep, tmp_path, edit,
                                                       caplog):
    """sweep.json rewritten with other settings and a fresh digest: no chunk on disk is that
    sweep's (the checksums are keyed by the digest); all are recomputed, giving the files
    of a fresh sweep with those settings — never old chunks under new settings."""
    _, part = builtin_sweep
    config = json.loads((part / "sweep.json").read_text())
    argv = list(BASE)
    if edit == "seed":
        config["seed"] = 9
        argv[argv.index("--seed") + 1] = "9"
    elif edit == "duration":
        config["scenario"]["duration"] = 0.4
        argv[argv.index("--duration") + 1] = "0.4"
    elif edit == "gains":
        config["gains"]["smc"]["eta"] = [3.0, 15.0, 17.0]
        gains = tmp_path / "g.toml"
        gains.write_text("[smc]\neta = [3.0, 15.0, 17.0]\n" + "".join(
            f"{k} = {v}\n" for k, v in config["gains"]["smc"].items() if k != "eta"))
        argv += ["--gains", str(gains)]
    else:
        config["chunk_size"] = 3
        argv[argv.index("--chunk") + 1] = "3"
    _write_config(part, config)
    with caplog.at_level("WARNING"):
        assert cli([*BASE, "--resume", str(part)])[0] == 0
    assert caplog.text.count("is not a chunk this sweep wrote") == 2  # the two left
    fresh = tmp_path / "fresh"
    code, _, err = cli([*argv, "--controllers", "smc,stsmc", "--out", str(fresh)])
    assert code == 0, err
    for name in ("samples.csv", "summary.json"):
        assert (part / name).read_bytes() == (fresh / name).read_bytes()
