"""The native cache is executable code: what it refuses, what it rebuilds, what it leaves.

Each class of attack on :mod:`arm3dof.native.build`: a umask of 0, a cache directory (or
one above it, or a symlink on the way) another user can write, a planted, swapped or
truncated library, a library for another joint count, a compiler that fails or writes an
empty or garbage file, empty or relative ``ARM3DOF_CACHE``/``HOME``, a build interrupted or
over its budget (temporary files and compiler processes gone), and a law helper changed
between processes (the key is the generated source's hash, not a list of files).
"""

from __future__ import annotations

import functools
import json
import os
import stat
import tempfile
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from arm3dof import load_robot, load_scenario
from arm3dof.controllers import Controller, get_controller
from arm3dof.controllers.gains import resolve_gains
from arm3dof.exceptions import ConfigError
from arm3dof.model.dynamics import Dynamics
from arm3dof.native import build, loop
from arm3dof.native import cache as store
from arm3dof.native.build import compiler
from arm3dof.scenarios import resolve_scenario
from arm3dof.simulate import simulate
from arm3dof.simulate.result import SimResult

pytestmark = pytest.mark.skipif(compiler() is None, reason="no C compiler here")
ROOT_ONLY = pytest.mark.skipif(os.geteuid() != 0, reason="needs root to chown to another user")
NOBODY = 65534
DURATION = 0.2


@functools.cache
def _arm(name: str = "arm3dof") -> tuple[Any, Dynamics, Any]:
    robot = load_robot(name)
    return robot, Dynamics(robot), resolve_scenario(robot, load_scenario("step"))


def make(law: str | type[Controller] = "pid", robot: str = "arm3dof") -> Controller:
    r, dyn, rs = _arm(robot)
    cls = get_controller(law) if isinstance(law, str) else law
    return cls(dyn, resolve_gains(cls, r, rs.q0, None, h=rs.scenario.h))


def run(backend: str, law: str | type[Controller] = "pid", robot: str = "arm3dof") -> SimResult:
    _, dyn, rs = _arm(robot)
    sc = rs.scenario
    return simulate(dyn, make(law, robot), sc.reference, rs.q0, rs.v0, duration=DURATION,
                    h=sc.h, friction=rs.friction, backend=backend)  # type: ignore[arg-type]


def same(x: SimResult, y: SimResult) -> bool:
    return x.q.tobytes() == y.q.tobytes() and x.u.tobytes() == y.u.tobytes()


@pytest.fixture
def fresh(monkeypatch, tmp_path):
    """A fresh process as far as the build goes: no library loaded, no warning said yet, no
    private cache made, temporary files under ``tmp_path / 'tmp'``."""
    monkeypatch.setattr(loop, "BUILDS", build.Builds())
    monkeypatch.setattr(store, "_warned", set())
    monkeypatch.setattr(store, "_private_dir", [])
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(tmp))
    return tmp


@pytest.fixture(scope="module")
def reference():
    """pid and smc on the thesis arm: NumPy and native (a good private cache)."""
    mp = pytest.MonkeyPatch()
    with tempfile.TemporaryDirectory() as d:
        mp.setenv("ARM3DOF_CACHE", d)
        mp.setattr(loop, "BUILDS", build.Builds())
        out = {(law, b): run(b, law) for law in ("pid", "smc") for b in ("numpy", "native")}
    mp.undo()
    return out


def libs(folder: Path) -> list[Path]:
    return sorted(folder.glob("loop-*.so"))


def hidden(folder: Path) -> list[Path]:
    return sorted(p for p in folder.iterdir() if p.name.startswith("."))


def replace_bytes(path: Path, data: bytes) -> None:
    """Put ``data`` at ``path`` as a new file (this process still maps the old one: writing
    it in place would change code it runs; a new process would see only the new file)."""
    new = path.with_name(path.name + ".new")
    new.write_bytes(data)
    os.chmod(new, 0o700)
    os.replace(new, path)


def warned(err: str) -> list[str]:
    return [line for line in err.splitlines() if "not using the native cache" in line]


# -- creation and ownership -----------------------------------------------------------------
def test_umask_0_still_creates_private_directories_and_files(fresh, tmp_path, monkeypatch,
                                                             reference):
    cache = tmp_path / "a" / "b" / "cache"
    monkeypatch.setenv("ARM3DOF_CACHE", str(cache))
    old = os.umask(0)
    try:
        res = run("native")
    finally:
        os.umask(old)
    assert same(res, reference["pid", "native"])
    for d in (tmp_path / "a", tmp_path / "a" / "b", cache):
        assert stat.S_IMODE(os.stat(d).st_mode) == 0o700, d
    (lib,) = libs(cache)
    side = lib.with_suffix(".json")
    for f in (lib, side):
        assert not os.stat(f).st_mode & 0o077, f
    meta = json.loads(side.read_text())
    import hashlib

    assert meta["sha256"] == hashlib.sha256(lib.read_bytes()).hexdigest()
    assert lib.name == f"loop-{meta['key'][:32]}.so"
    assert hidden(cache) == []


@pytest.mark.parametrize("where", ["cache", "parent"])
def test_a_directory_others_can_write_is_refused(fresh, tmp_path, monkeypatch, capfd,
                                                 reference, where):
    parent = tmp_path / "p"
    cache = parent / "cache"
    cache.mkdir(parents=True)
    os.chmod(cache if where == "cache" else parent, 0o777)
    monkeypatch.setenv("ARM3DOF_CACHE", str(cache))
    res = run("native")
    err = capfd.readouterr().err
    assert len(warned(err)) == 1 and "writable by group or others" in warned(err)[0]
    assert same(res, reference["pid", "native"])  # natively, from the private cache
    assert libs(cache) == []
    private = store.cache_dir()
    assert private != cache and stat.S_IMODE(os.stat(private).st_mode) == 0o700
    assert len(libs(private)) == 1


def test_a_sticky_world_writable_parent_is_fine(fresh, tmp_path, monkeypatch, capfd):
    parent = tmp_path / "shared"
    parent.mkdir()
    os.chmod(parent, 0o1777)  # like /tmp
    monkeypatch.setenv("ARM3DOF_CACHE", str(parent / "cache"))
    run("native")
    assert warned(capfd.readouterr().err) == []
    assert len(libs(parent / "cache")) == 1


@ROOT_ONLY
def test_a_directory_or_symlink_of_another_user_is_refused(fresh, tmp_path, monkeypatch,
                                                           capfd):
    foreign = tmp_path / "foreign"
    foreign.mkdir(mode=0o755)
    os.chown(foreign, NOBODY, NOBODY)
    monkeypatch.setenv("ARM3DOF_CACHE", str(foreign))
    run("native")
    assert "owned by another user" in warned(capfd.readouterr().err)[0]
    assert libs(foreign) == []
    mine = tmp_path / "mine"
    mine.mkdir(mode=0o700)
    link = tmp_path / "link"
    link.symlink_to(mine)
    os.lchown(link, NOBODY, NOBODY)
    monkeypatch.setenv("ARM3DOF_CACHE", str(link))
    store._warned.clear()
    run("native", "smc")
    assert "symlink owned by another user" in warned(capfd.readouterr().err)[0]
    assert libs(mine) == []
    hop = tmp_path / "hop"  # our own link to that foreign one: followed, refused too
    hop.symlink_to(link)
    monkeypatch.setenv("ARM3DOF_CACHE", str(hop / "sub"))
    store._warned.clear()
    monkeypatch.setattr(loop, "BUILDS", build.Builds())
    run("native", "smc")
    assert "symlink owned by another user" in warned(capfd.readouterr().err)[0]
    assert not (mine / "sub").exists()


@ROOT_ONLY
def test_a_library_file_of_another_user_is_not_loaded(fresh, tmp_path, monkeypatch, capfd,
                                                      reference):
    cache = tmp_path / "cache"
    monkeypatch.setenv("ARM3DOF_CACHE", str(cache))
    run("native")
    (lib,) = libs(cache)
    os.chown(lib, NOBODY, NOBODY)
    monkeypatch.setattr(loop, "BUILDS", build.Builds())
    res = run("native")
    assert "owned by another user" in warned(capfd.readouterr().err)[0]
    assert same(res, reference["pid", "native"])
    assert len(libs(store.private())) == 1


# -- planted, swapped, truncated, wrong joints ----------------------------------------------
def _built(cache: Path, monkeypatch, law: str = "pid", robot: str = "arm3dof") -> Path:
    monkeypatch.setenv("ARM3DOF_CACHE", str(cache))
    monkeypatch.setattr(loop, "BUILDS", build.Builds())
    run("native", law, robot)
    (lib,) = libs(cache)
    return lib


@pytest.mark.parametrize("forge", ["bytes only", "bytes and sidecar"])
def test_another_laws_library_under_this_name_is_rebuilt_not_run(fresh, tmp_path, monkeypatch,
                                                                  capfd, reference, forge):
    """smc's library (3 joints, like pid) swapped in for pid's: with pid's sidecar the hash
    differs; with a sidecar forged to match (pid's key, smc's hash) the library's own key
    differs. Either way pid's law runs, rebuilt, and smc's J is never reported."""
    pid_lib = _built(tmp_path / "a", monkeypatch, "pid")
    original = pid_lib.read_bytes()
    smc_lib = _built(tmp_path / "b", monkeypatch, "smc")
    replace_bytes(pid_lib, smc_lib.read_bytes())
    if forge == "bytes and sidecar":
        side = pid_lib.with_suffix(".json")
        meta = json.loads(side.read_text())
        meta["sha256"] = json.loads(smc_lib.with_suffix(".json").read_text())["sha256"]
        side.write_text(json.dumps(meta))
    monkeypatch.setenv("ARM3DOF_CACHE", str(tmp_path / "a"))
    monkeypatch.setattr(loop, "BUILDS", build.Builds())
    capfd.readouterr()
    res = run("native", "pid")
    assert "compiling" in capfd.readouterr().err
    assert same(res, reference["pid", "native"])
    assert not same(res, reference["smc", "native"])
    assert pid_lib.read_bytes() == original  # rebuilt in place


def test_a_truncated_library_is_rebuilt_not_mapped(fresh, tmp_path, monkeypatch, capfd,
                                                    reference):
    lib = _built(tmp_path / "c", monkeypatch)
    data = lib.read_bytes()
    replace_bytes(lib, data[: len(data) // 3])
    monkeypatch.setattr(loop, "BUILDS", build.Builds())
    capfd.readouterr()
    res = run("native")
    assert "compiling" in capfd.readouterr().err
    assert same(res, reference["pid", "native"])
    assert lib.read_bytes() == data


def test_a_library_for_another_joint_count_is_refused(fresh, tmp_path, monkeypatch, reference):
    """A library that claims the right key (sidecar and ``a3_key`` both forged) but was
    compiled for 6 joints: ``a3_nv()`` is checked after loading, before any call."""
    lib = _built(tmp_path / "d", monkeypatch)
    meta = json.loads(lib.with_suffix(".json").read_text())
    source = (tmp_path / "src.c")
    r, dyn, rs = _arm()
    from arm3dof.native.codegen import generate

    ctrl = make("pid")
    ctrl.reset(rs.scenario.h, None)
    code = generate(ctrl, loop._structure(dyn.model), pc_const=loop._params([dyn.model])[0])
    work = tmp_path / "work"
    work.mkdir()
    six = build._compile(code.source, 6, meta["key"], work)
    replace_bytes(lib, six.read_bytes())
    import hashlib

    meta["sha256"] = hashlib.sha256(lib.read_bytes()).hexdigest()
    lib.with_suffix(".json").write_text(json.dumps(meta))
    import ctypes

    assert "for 6 joints, not 3" in build._describe(ctypes.CDLL(str(six)), meta["key"], 3)
    monkeypatch.setattr(loop, "BUILDS", build.Builds())
    assert same(run("native"), reference["pid", "native"])
    assert not source.exists()


# -- compilers that fail --------------------------------------------------------------------
_FAKE_CC = """#!/bin/sh
if [ "$1" = "--version" ]; then echo "fake cc 1.0"; exit 0; fi
out=""
while [ $# -gt 0 ]; do
  if [ "$1" = "-o" ]; then out="$2"; fi
  shift
done
{body}
"""


def _fake_cc(tmp_path: Path, body: str) -> Path:
    cc = tmp_path / "fakecc"
    cc.write_text(_FAKE_CC.format(body=body))
    cc.chmod(0o755)
    return cc


@pytest.mark.parametrize("body", [
    ': > "$out"; exit 0',                      # reports success, writes an empty file
    'echo garbage > "$out"; exit 0',           # reports success, writes garbage
    'echo "error: no" >&2; exit 1',            # fails
])
def test_a_failed_build_is_never_cached(fresh, tmp_path, monkeypatch, capfd, reference, body):
    cache = tmp_path / "cache"
    monkeypatch.setenv("ARM3DOF_CACHE", str(cache))
    monkeypatch.setenv("CC", str(_fake_cc(tmp_path, body)))
    auto = run("auto")
    assert same(auto, reference["pid", "numpy"])
    assert libs(cache) == [] and hidden(cache) == []
    assert list(fresh.iterdir()) == []  # the work directory is gone
    with pytest.raises(ConfigError) as info:
        run("native")
    assert "\n" not in str(info.value)
    monkeypatch.delenv("CC")
    monkeypatch.setattr(loop, "BUILDS", build.Builds())
    assert same(run("native"), reference["pid", "native"])  # the real compiler: built now
    assert len(libs(cache)) == 1


def test_a_compiler_over_its_budget_is_killed_and_cleaned_up(fresh, tmp_path, monkeypatch,
                                                             capfd, reference):
    pidfile = tmp_path / "child.pid"
    body = f'sleep 60 & echo $! > {pidfile}; wait'
    monkeypatch.setenv("ARM3DOF_CACHE", str(tmp_path / "cache"))
    monkeypatch.setenv("CC", str(_fake_cc(tmp_path, body)))
    monkeypatch.setattr(build, "COMPILE_SECONDS", 1.0)
    auto = run("auto")
    assert same(auto, reference["pid", "numpy"])
    assert "budget" in capfd.readouterr().err
    child = int(pidfile.read_text())
    state = Path(f"/proc/{child}/stat")
    assert not state.exists() or state.read_text().split(")")[1].split()[0] == "Z"
    assert list(fresh.iterdir()) == [] and hidden(tmp_path / "cache") == []


def test_an_interrupted_build_leaves_no_temporary_file(fresh, tmp_path, monkeypatch):
    cache = tmp_path / "cache"
    monkeypatch.setenv("ARM3DOF_CACHE", str(cache))

    def interrupted(*args: Any) -> str:
        raise KeyboardInterrupt

    monkeypatch.setattr(build, "_describe", interrupted)  # after the copy into the cache
    with pytest.raises(KeyboardInterrupt):
        run("native")
    assert libs(cache) == [] and hidden(cache) == []
    assert list(fresh.iterdir()) == []


def test_generated_source_over_its_budget_falls_back(fresh, tmp_path, monkeypatch, capfd,
                                                     reference):
    monkeypatch.setenv("ARM3DOF_CACHE", str(tmp_path / "cache"))
    monkeypatch.setattr(build, "MAX_SOURCE_BYTES", 1000)
    assert same(run("auto"), reference["pid", "numpy"])
    err = capfd.readouterr().err
    assert "over the 0.001 MB budget" in err and len(err.strip().splitlines()) == 1
    with pytest.raises(ConfigError, match="budget"):
        run("native")


# -- where the cache is ---------------------------------------------------------------------
@pytest.mark.parametrize("env", [
    {"ARM3DOF_CACHE": ""}, {"ARM3DOF_CACHE": "relative/cache"},
    {"ARM3DOF_CACHE": None, "HOME": ""}, {"ARM3DOF_CACHE": None, "HOME": "relative-home"},
])
def test_empty_or_relative_locations_use_the_private_cache(fresh, tmp_path, monkeypatch,
                                                           capfd, reference, env):
    wd = tmp_path / "wd"
    wd.mkdir()
    monkeypatch.chdir(wd)
    root_cache = os.path.lexists("/.cache")
    for k, v in env.items():
        if v is None:
            monkeypatch.delenv(k, raising=False)
        else:
            monkeypatch.setenv(k, v)
    assert same(run("native"), reference["pid", "native"])
    assert list(wd.iterdir()) == []
    assert os.path.lexists("/.cache") == root_cache
    private = store.cache_dir()
    assert private.is_absolute() and private.parent == fresh
    assert stat.S_IMODE(os.stat(private).st_mode) == 0o700
    assert len(libs(private)) == 1
    assert len(warned(capfd.readouterr().err)) == 1


# -- the key follows the generated source ---------------------------------------------------
def _scale() -> float:
    return 1.0


class HelperPD(Controller):
    """A law whose arithmetic lives in a helper outside its class (a module function)."""

    name = "helper_pd_test"
    gain_names = ("kp", "kd")

    @classmethod
    def default_gains(cls, design):
        return {"kp": 100.0 * design.inertia, "kd": 30.0 * design.inertia}

    def control(self, ops, g, state, q, v, q_ref, v_ref, a_ref):
        fb = g["kp"] * self.error(q, q_ref, ops) + g["kd"] * (v - v_ref)
        return self.saturate(ops.gravity(q) - _scale() * fb, ops), None, {}


def test_a_law_helper_changed_between_processes_is_a_new_build(fresh, tmp_path, monkeypatch):
    monkeypatch.setenv("ARM3DOF_CACHE", str(tmp_path / "cache"))
    first = run("native", HelperPD)
    monkeypatch.setitem(globals(), "_scale", lambda: 0.5)
    monkeypatch.setattr(loop, "BUILDS", build.Builds())  # a new process, same cache
    second = run("native", HelperPD)
    ref = run("numpy", HelperPD)
    assert not same(first, second)
    np.testing.assert_allclose(second.q, ref.q, rtol=1e-12, atol=1e-9)
    assert len(libs(tmp_path / "cache")) == 2


@pytest.mark.parametrize("law", ["pid", "smc", "stsmc", "ctc", "asta", "istsmc"])
def test_every_builtin_law_is_traced_once_per_process(law):
    """The in-process memo hits for another instance with other gains (tuning's particles
    are not traced again), and differs for another law or an option."""
    a, b = make(law), make(law)
    b.gains = {k: v * 2.0 for k, v in b.gains.items()}
    assert loop._memo(a) == loop._memo(b)
    assert loop._memo(a) != loop._memo(make("pid" if law != "pid" else "smc"))
