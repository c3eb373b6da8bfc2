"""Fuzzing the command line and untrusted URDFs (issue 14): hypothesis over option values,
scenario and gains TOML files given to the CLI, and URDF mutations (attributes, elements,
mesh paths, symbolic links, FIFOs).

The contract: ``arm3dof.cli.main`` returns 0, 2 (argparse), 3 (input error) or 4
(diverged), never raises; on stderr there is no traceback and no Python warning, and an
error is exactly one ``arm3dof: error:`` line; ``load_robot`` returns a Robot or raises a
one-line ``ConfigError`` quickly, and nothing is printed by native code. Examples are
derandomised (40 per test, 80 for ``run``'s options) and the runs short (0.05 s simulated,
no figures): the file takes about 40 s.
"""

from __future__ import annotations

import os
import tempfile
import time
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import tomli_w
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from _scenes import embedded_meshes
from arm3dof.cli import main
from arm3dof.controllers import CONTROLLERS
from arm3dof.exceptions import Arm3dofError, ConfigError
from arm3dof.robots import bundled_urdf_dir, load_robot
from arm3dof.scenarios import available_scenarios
from arm3dof.scenarios.scenario import _builtin_dir
from arm3dof.util.tomlfile import read_toml

#: ``ARM3DOF_FUZZ_EXAMPLES=3000 ARM3DOF_FUZZ_RANDOM=1 pytest tests/test_fuzz_cli.py`` runs
#: a longer, not derandomised campaign (what found the bugs in docs/reliability.md)
FUZZ = settings(max_examples=int(os.environ.get("ARM3DOF_FUZZ_EXAMPLES", "40")),
                deadline=None, derandomize=not os.environ.get("ARM3DOF_FUZZ_RANDOM"),
                database=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much,
                                       HealthCheck.function_scoped_fixture])
MORE = settings(FUZZ, max_examples=2 * FUZZ.max_examples)

#: what a user might type for a number: valid cheap values and everything else
NONSENSE = st.sampled_from(["0", "-1", "nan", "inf", "-inf", "1e400", "1e-320", "abc", "",
                            "1e9", "99999999999999999999", "0x10", "1_000", "٣", " 1"])


def numbers(*cheap: str) -> st.SearchStrategy[str]:
    """Mostly a cheap valid value (so the run goes on to meet the other options), else
    nonsense or any float."""
    valid = st.sampled_from(cheap)
    return st.one_of(valid, valid, valid, NONSENSE,
                     st.floats(allow_nan=True, allow_infinity=True).map(repr))


@pytest.fixture
def fast(tmp_path, monkeypatch):
    """A fresh working directory, and runs without the figure set (the slow part)."""
    monkeypatch.setattr("arm3dof.studies.experiment._write_figures", lambda exp, out: [])
    monkeypatch.chdir(tmp_path)
    return tmp_path


def clean(work: Path) -> Path:
    """Empty the working directory (hypothesis reuses the fixture across examples)."""
    import shutil

    for p in work.iterdir():
        if p.is_dir() and not p.is_symlink():
            shutil.rmtree(p)
        else:
            p.unlink()
    return work


def run_cli(argv: list[str], capfd) -> tuple[int, str]:
    """``main(argv)``: its exit code and stderr, checked against the contract."""
    capfd.readouterr()
    try:
        code = main(argv)
    except SystemExit as exc:
        code = int(exc.code or 0)
    out, err = capfd.readouterr()
    assert "Traceback" not in err, (argv, err)
    assert "Warning" not in err, (argv, err)  # RuntimeWarning, UserWarning, ...
    assert "out of memory" not in err, (argv, err)  # every size is bounded up front
    assert code in (0, 2, 3, 4), (argv, code, err)
    event(f"exit {code}")
    lines = [ln for ln in err.splitlines() if ln.strip()]
    if code == 3:
        errors = [ln for ln in lines if ln.startswith("arm3dof: error: ")]
        assert len(errors) == 1 and lines[-1] == errors[0], (argv, err)
    if code == 2:
        assert len([ln for ln in lines if "error:" in ln]) == 1, (argv, err)
    if code == 4:
        assert "diverged" in err, (argv, err)
    return code, err


def options(draw: Any, spec: dict[str, st.SearchStrategy[str]]) -> list[str]:
    """Some of the options in ``spec`` (flag -> value strategy), in a drawn order."""
    flags = draw(st.lists(st.sampled_from(sorted(spec)), unique=True, max_size=3))
    out = []
    for flag in flags:
        out += [flag, draw(spec[flag], label=flag)]
    return out


RUN_OPTIONS = {
    "--h": numbers("0.01", "0.005", "0.025"),
    "--substeps": numbers("1", "2", "3"),
    "--seed": numbers("0", "7", "4294967295", "4294967296"),
    "--eps": numbers("0.1", "1e-3"),
    "--torque-limit": st.one_of(numbers("5", "50"), st.just("urdf")),
    "--threads": numbers("1", "2", "64", "65"),
    "--payload": numbers("0", "1.5"),
    "--payload-inertia": st.sampled_from(["0.01", "0.01,0.02,0.03", "1,2", "a,b", "-1"]),
    "--mass-scale": numbers("1", "0.5"),
    "--friction-scale": numbers("1", "2"),
    "--switching": st.sampled_from(["tanh", "sign", "sat", "SIGN", "tan", ""]),
    "--law": st.sampled_from(["thesis", "full", "fool"]),
    "--controller": st.sampled_from(["pid", "smc", "stsmc", "all", "pid,smc", "pidd",
                                     "pid,pid", ",", "nofile.py:X"]),
    "--robot": st.sampled_from(["arm3dof", "ARM3DOF", "double_pendulum", "ur6"]),
}


@MORE
@given(data=st.data(), scenario=st.sampled_from(["step", "setpoint", "disturbance", "ramp",
                                                 "sine", "openloop"]))
def test_run_options(data, scenario, fast, capfd):
    clean(fast)
    argv = ["run", scenario, "--out", "out", "--duration", "0.05", *options(data.draw,
                                                                              RUN_OPTIONS)]
    if "--h" in argv:  # a whole number of periods, or the error saying so
        argv[argv.index("--duration") + 1] = "0.1"
    code, _ = run_cli(argv, capfd)
    if code == 0:
        assert (fast / "out" / "manifest.json").is_file()
    elif code in (2, 3):  # (4: a diverged single run raises, several are written)
        assert not (fast / "out").exists()
    assert [p.name for p in fast.iterdir() if p.name != "out"] == []  # no staging left


TUNE_OPTIONS = {
    "--swarm": numbers("2", "3", "1000", "1001"),
    "--iters": numbers("1", "2"),
    "--seed": numbers("0", "3", "4294967296"),
    "--w": numbers("0.05", "0"),
    "--statistic": st.one_of(numbers("mean", "0.5", "1"), st.just("banana")),
    "--samples": numbers("2", "1"),
    "--threads": numbers("1", "2"),
}


@FUZZ
@given(data=st.data(), name=st.sampled_from(sorted(CONTROLLERS)), robust=st.booleans())
def test_tune_options(data, name, robust, fast, capfd):
    clean(fast)
    opts = options(data.draw, TUNE_OPTIONS)
    if "--swarm" not in opts:
        opts += ["--swarm", "2"]
    if "--iters" not in opts:
        opts += ["--iters", "1"]
    argv = ["tune", name, "--backend", "numpy", "--duration", "0.05", "--out", "t", *opts,
            *(["--robust"] if robust else [])]
    code, _ = run_cli(argv, capfd)
    if code in (2, 3):
        assert not (fast / "t").exists()


SWEEP_OPTIONS = {
    "--samples": numbers("2", "3", "1000001"),
    "--chunk": numbers("1", "2", "100001"),
    "--payload-max": numbers("0", "2"),
    "--mass-range": st.sampled_from(["0.8,1.2", "1,1", "1.2,0.8", "0,1", "a", "1e-300,1e300"]),
    "--friction-range": st.sampled_from(["0.5,2", "1", "2,0.5", "nan,1"]),
    "--seed": numbers("0", "5"),
    "--controllers": st.sampled_from(["smc", "pid,stsmc", "all", "x"]),
}


@FUZZ
@given(data=st.data())
def test_sweep_options(data, fast, capfd):
    clean(fast)
    opts = options(data.draw, SWEEP_OPTIONS)
    if "--samples" not in opts:
        opts += ["--samples", "2"]
    code, _ = run_cli(["sweep", "step", "--duration", "0.05", "--out", "sw", *opts], capfd)
    if code in (2, 3):
        assert not (fast / "sw").exists()


CHECK_OPTIONS = {"--states": numbers("1", "5", "1000001"), "--seed": numbers("0", "1"),
                 "--robot": st.sampled_from(["arm3dof", "arm3dof-rods", "double_pendulum"])}


@FUZZ
@given(data=st.data())
def test_check_options(data, fast, capfd):
    clean(fast)
    opts = options(data.draw, CHECK_OPTIONS)
    if "--states" not in opts:
        opts += ["--states", "5"]
    run_cli(["check", *opts], capfd)


# -- files given to the CLI ---------------------------------------------------------------
BASE = {n: read_toml(_builtin_dir() / f"{n}.toml") for n in available_scenarios()}
LEAF = st.one_of(st.none(), st.booleans(), st.floats(allow_nan=True, allow_infinity=True),
                 st.integers(-2**63, 2**63 - 1), st.text(max_size=6),
                 st.sampled_from(["step", "sine", "ramp", "setpoints", "rect", "uniform",
                                  "smooth", "urdf", "middle", "neutral", "auto"]))
VALUE = st.recursive(LEAF, lambda c: st.one_of(st.lists(c, max_size=4),
                                               st.dictionaries(st.text(max_size=6), c,
                                                               max_size=3)),
                     max_leaves=8)


def _slots(d: Any, path: tuple = ()) -> list[tuple]:
    out = [path]
    if isinstance(d, dict):
        for k, v in d.items():
            out += _slots(v, (*path, k))
    elif isinstance(d, list):
        for i, v in enumerate(d):
            out += _slots(v, (*path, i))
    return out


def _set(d: Any, path: tuple, value: Any) -> Any:
    if not path:
        return value
    d[path[0]] = _set(d[path[0]], path[1:], value)
    return d


def _toml(table: dict[str, Any]) -> bytes | None:
    try:
        return tomli_w.dumps(table).encode()
    except (TypeError, ValueError):  # None, NaN keys, ...: not TOML
        return None


@FUZZ
@given(data=st.data(), name=st.sampled_from(sorted(BASE)), value=VALUE,
       robot=st.sampled_from(["arm3dof", "double_pendulum"]))
def test_scenario_files(data, name, value, robot, fast, capfd):
    """A shipped scenario with one entry replaced, as a file given to ``run``."""
    clean(fast)
    import copy

    table = copy.deepcopy(BASE[name])
    slot = data.draw(st.sampled_from(_slots(table)[1:]), label="slot")
    table = _set(table, slot, value)
    text = _toml(table)
    if text is None:
        return
    (fast / "sc.toml").write_bytes(text)
    # short runs whatever the file's times say (the file's substeps still count)
    run_cli(["run", "sc.toml", "--robot", robot, "--out", "out", "--h", "0.01",
             "--duration", "0.05"], capfd)


@FUZZ
@given(data=st.data(), name=st.sampled_from(sorted(CONTROLLERS)))
def test_gains_files(data, name, fast, capfd):
    """A gains file with any values, extra or missing names and tables, given to ``run``."""
    clean(fast)
    cls = CONTROLLERS[name]
    sane = st.floats(0.01, 50.0)
    value = st.one_of(sane, st.lists(sane, min_size=1, max_size=4), LEAF,
                      st.lists(LEAF, max_size=4))
    keep = st.sampled_from([True, True, True, False])
    table: dict[str, Any] = {g: data.draw(value, label=g) for g in cls.gain_names
                             if data.draw(keep, label=f"keep {g}")}
    if data.draw(st.booleans(), label="extra gain"):
        table["zz"] = 1.0
    doc: dict[str, Any] = {name: table}
    if data.draw(st.booleans(), label="extra table"):
        doc[data.draw(st.sampled_from([*CONTROLLERS, "stsmcc", "x"]), label="table")] = {}
    text = _toml(doc)
    if text is None:
        return
    if data.draw(st.booleans(), label="BOM"):
        text = "\ufeff".encode() + text
    (fast / "g.toml").write_bytes(text)
    run_cli(["run", "step", "--controller", name, "--gains", "g.toml", "--out", "out",
             "--duration", "0.05"], capfd)


# -- URDF mutations -------------------------------------------------------------------------
URDF_TEXT = (bundled_urdf_dir() / "arm3dof_rods.urdf").read_text()
STL = ("solid t\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 0.1 0 0\n"
       "vertex 0 0.1 0\nendloop\nendfacet\nendsolid t\n")


def loads_or_one_line(path: Path, capfd, **kwargs: Any) -> Any:
    """load_robot: a Robot with a finite mass matrix, or a one-line ConfigError, within
    seconds and without native output; its scene, if drawn, reads nothing forbidden."""
    from arm3dof.model.dynamics import Dynamics

    t0 = time.perf_counter()
    try:
        robot = load_robot(urdf=path, **kwargs)
    except Arm3dofError as exc:
        assert isinstance(exc, ConfigError)
        assert "\n" not in str(exc)
        robot = None
    else:
        assert robot.nv >= 1 and robot.nq == robot.nv
        m = Dynamics(robot).mass_matrix(np.zeros(robot.nq) + 0.3)[0]
        assert np.all(np.isfinite(m))
    assert time.perf_counter() - t0 < 10
    assert capfd.readouterr().err == ""
    return robot


#: element mutations: (what, how) applied to one element of the tree
ELEMENTS = st.sampled_from(["delete", "duplicate", "empty", "wrap", "text", "attrs"])


@FUZZ
@given(data=st.data(), how=ELEMENTS)
def test_urdf_element_mutations(data, how, capfd):
    """The rods arm with one element deleted, duplicated, emptied, wrapped in another,
    given text, or given many attributes."""
    root = ET.fromstring(URDF_TEXT)
    parents = {c: p for p in root.iter() for c in p}
    el = data.draw(st.sampled_from(list(root.iter())[1:]), label="element")
    parent = parents[el]
    if how == "delete":
        parent.remove(el)
    elif how == "duplicate":
        parent.append(ET.fromstring(ET.tostring(el)))
    elif how == "empty":
        el.clear()
    elif how == "wrap":
        wrapper = ET.Element(data.draw(st.sampled_from(["robot", "link", "x", "visual"])))
        parent.remove(el)
        wrapper.append(el)
        parent.append(wrapper)
    elif how == "text":
        el.text = data.draw(st.text(max_size=20), label="text")
    else:
        for i in range(data.draw(st.sampled_from([10, 64, 65, 500]), label="count")):
            el.set(f"x{i}", "1")
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "arm.urdf"
        path.write_text(ET.tostring(root, encoding="unicode"))
        loads_or_one_line(path, capfd)


MESH_PATHS = st.one_of(
    st.sampled_from(["m.stl", "./m.stl", "sub/../m.stl", "../m.stl", "../../etc/passwd",
                     "/etc/passwd", "file:///etc/passwd", "file://m.stl", "package://pkg/m.stl",
                     "package://pkg/../m.stl", "package://../m.stl", "package://evil/passwd",
                     "package:///pkg/m.stl", "http://x/m.stl", "model://pkg/m.stl", "",
                     " ", "m.STL", "m.dae", "m.obj", "link/m.stl", "loop/m.stl", "fifo.stl",
                     "dir.stl", "y" * 300 + ".stl", "m.stl\x00", "%2e%2e/m.stl", "~/m.stl"]),
    st.text(max_size=12))


def _mesh_tree(root: Path) -> Path:
    """A URDF directory with a package, a mesh, and traps: a link out of it, a loop, a FIFO,
    a directory named like a mesh, and a package that is a link to elsewhere."""
    outside = root / "outside"
    outside.mkdir()
    (outside / "passwd").write_text("secret\n")
    d = root / "arm"
    (d / "pkg").mkdir(parents=True)
    (d / "sub").mkdir()
    (d / "m.stl").write_text(STL)
    (d / "pkg" / "m.stl").write_text(STL)
    (d / "m.dae").write_text("<COLLADA/>")
    (d / "m.obj").write_text("mtllib ../outside/passwd\nv 0 0 0\n")
    (d / "link").symlink_to(outside)
    (d / "loop").symlink_to(d / "loop")
    os.mkfifo(d / "fifo.stl")
    (d / "dir.stl").mkdir()
    share = root / "share"
    share.mkdir()
    (share / "pkg").symlink_to(d / "pkg")
    (share / "evil").symlink_to(outside)
    return d


@FUZZ
@given(mesh=MESH_PATHS, package_dir=st.booleans(), scene=st.booleans())
def test_urdf_mesh_paths_and_links(mesh, package_dir, scene, capfd):
    """A visual mesh named any way (escapes, URIs, links out, loops, FIFOs, directories,
    long names): loads with the mesh inside the allowed directories, or a one-line
    error; nothing outside is read, by the loader or by the scene."""
    from xml.sax.saxutils import quoteattr

    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        d = _mesh_tree(root)
        visual = f"<visual><geometry><mesh filename={quoteattr(mesh)}/></geometry></visual>"
        text = URDF_TEXT.replace("</link>", visual + "</link>", 1)
        path = d / "arm.urdf"
        try:
            path.write_text(text)
        except (UnicodeEncodeError, ValueError):
            return
        dirs = [root / "share"] if package_dir else []
        robot = loads_or_one_line(path, capfd, package_dirs=dirs)
        if robot is None:
            return
        allowed = [d.resolve(), *(p.resolve() for p in dirs)]
        for v in robot.visuals:
            if v.mesh is not None:
                real = v.mesh.resolve()
                assert any(real.is_relative_to(a) for a in allowed), real
                assert real.is_file() and not real.is_relative_to((root / "outside").resolve())
        if scene:
            from arm3dof.viz.scene import SceneTrack, build_scene_html

            t = np.arange(3) * 0.1
            html = build_scene_html(robot, t, [SceneTrack("x", np.zeros((3, robot.nq)))])
            assert not any(b"secret" in m for m in embedded_meshes(html))
