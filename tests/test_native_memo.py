"""The trace memo (:mod:`arm3dof.native.memo`): a warm process skips tracing the law, and
nothing the generated C follows from can change without a new trace.

What must re-trace: an edited plug-in file, a helper replaced at run time, another robot
model (its inertial parameters are folded into the C), another option; what must not be
trusted: a memo entry that is truncated, edited, of another user, writable by others, or
naming a library of another law (the library's law is checked on the first sample against
NumPy); what must never be recorded: a failure.
"""

from __future__ import annotations

import json
import os
import sys
import tempfile
import textwrap
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from _native import SHORT, Arm, arm, assert_agree, gains_for, make, run, same_bytes
from arm3dof.controllers import SMC, Controller, get_controller
from arm3dof.model.dynamics import Dynamics
from arm3dof.native import build, codegen, loop, memo, probe
from arm3dof.native import cache as store
from arm3dof.native.build import compiler

pytestmark = pytest.mark.skipif(compiler() is None, reason="no C compiler here")
ROOT_ONLY = pytest.mark.skipif(os.geteuid() != 0, reason="needs root to chown to another user")
NOBODY = 65534


@pytest.fixture
def traces(monkeypatch, tmp_path):
    """A fresh process on a fresh cache; returns the list of laws traced (by name)."""
    monkeypatch.setenv("ARM3DOF_CACHE", str(tmp_path / "cache"))
    monkeypatch.setattr(loop, "BUILDS", build.Builds())
    monkeypatch.setattr(store, "_warned", set())
    monkeypatch.setattr(store, "_private_dir", [])
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(tmp))
    seen: list[str] = []
    real = codegen.generate

    def counted(ctrl, *args, **kw):
        seen.append(ctrl.name)
        return real(ctrl, *args, **kw)

    monkeypatch.setattr(codegen, "generate", counted)
    return seen


def new_process(monkeypatch) -> None:
    """What a new process starts without: the loaded libraries and the in-process memo."""
    monkeypatch.setattr(loop, "BUILDS", build.Builds())


def entries(tmp_path: Path) -> list[Path]:
    return sorted((tmp_path / "cache").glob("trace-*.json"))


def test_a_warm_process_skips_the_trace_and_gives_the_same_bytes(traces, tmp_path,
                                                                   monkeypatch):
    a = arm("arm3dof")
    first = run(a, make("stsmc", a), "native")
    assert traces == ["stsmc"]
    assert len(entries(tmp_path)) == 1
    new_process(monkeypatch)
    again = run(a, make("stsmc", a), "native")
    assert traces == ["stsmc"]  # not traced again
    same_bytes(again, first)
    assert_agree(again, run(a, make("stsmc", a), "numpy"))
    assert len(list((tmp_path / "cache").glob("loop-*.so"))) == 1


PLUGIN = '''
from arm3dof import Controller

SCALE = {scale}


class FilePD(Controller):
    name = "file_pd_memo_test"
    gain_names = ("kp", "kd")

    @classmethod
    def default_gains(cls, design):
        return {{"kp": 100.0 * design.inertia, "kd": 30.0 * design.inertia}}

    def control(self, ops, g, state, q, v, q_ref, v_ref, a_ref):
        fb = g["kp"] * self.error(q, q_ref, ops) + g["kd"] * (v - v_ref)
        return self.saturate(ops.gravity(q) - {expr}, ops), None, {{}}
'''


def load_plugin(path: Path, scale: str = "1.0", expr: str = "SCALE * fb") -> type[Controller]:
    """Write the plug-in file and import it as a new process would."""
    path.write_text(PLUGIN.format(scale=scale, expr=expr))
    for name in [m for m in sys.modules if m.startswith("arm3dof_user_")]:
        if getattr(sys.modules[name], "__file__", "") == str(path.resolve()):
            del sys.modules[name]
    return get_controller(f"{path}:FilePD")


def test_a_plugin_is_traced_in_every_process(traces, tmp_path, monkeypatch):
    """A plug-in's module can read anything (modules it imports and what they import,
    objects among its globals): no key, so no memo entry, and a new process traces it."""
    a = arm("arm3dof")
    cls = load_plugin(tmp_path / "plug.py")
    assert memo.trace_key(make(cls, a), "rest") is None
    run(a, make(cls, a), "native")
    new_process(monkeypatch)
    run(a, make(load_plugin(tmp_path / "plug.py"), a), "native")
    assert traces == ["file_pd_memo_test"] * 2
    assert entries(tmp_path) == []


def test_a_module_two_imports_away_changes_a_plugins_native_run(traces, tmp_path,
                                                                 monkeypatch):
    """The stale-library case a review found: law.py imports helper, helper imports
    helper2, and helper2's constant scales a velocity term (the first-sample check at rest
    does not see it). Edited between two processes, the native run follows NumPy."""
    folder = tmp_path / "plug"
    folder.mkdir()
    (folder / "helper2_memo_test.py").write_text("KD2 = 1.0\n")
    (folder / "helper_memo_test.py").write_text(
        "import helper2_memo_test\n\n\ndef damp(x):\n"
        "    return helper2_memo_test.KD2 * x\n")
    (folder / "law.py").write_text(PLUGIN.format(scale="1.0", expr="damp(fb)").replace(
        "from arm3dof import Controller", "from arm3dof import Controller\n"
        "from helper_memo_test import damp"))
    monkeypatch.syspath_prepend(str(folder))
    a = arm("arm3dof")
    first = run(a, make(load_plugin_file(folder / "law.py"), a), "native")
    new_process(monkeypatch)
    (folder / "helper2_memo_test.py").write_text("KD2 = 0.2\n")
    for name in ("helper_memo_test", "helper2_memo_test"):
        sys.modules.pop(name, None)
    cls = load_plugin_file(folder / "law.py")
    second = run(a, make(cls, a), "native")
    assert second.u.tobytes() != first.u.tobytes()
    assert_agree(second, run(a, make(cls, a), "numpy"))


def load_plugin_file(path: Path) -> type[Controller]:
    """Import the plug-in file as a new process would (its module forgotten first)."""
    for name in [m for m in sys.modules if m.startswith("arm3dof_user_")]:
        if getattr(sys.modules[name], "__file__", "") == str(path.resolve()):
            del sys.modules[name]
    return get_controller(f"{path}:FilePD")


def heavier(a: Arm, joint: int = 2, factor: float = 1.25) -> Arm:
    """``a`` with one body's mass scaled in the controller's (and plant's) model."""
    model = pin.Model(a.dyn.model)
    inert = model.inertias[joint]
    model.inertias[joint] = pin.Inertia(inert.mass * factor, inert.lever, inert.inertia)
    return Arm(a.robot, Dynamics(model), a.rs, a.wrap)


def test_another_robot_model_retraces(traces, monkeypatch):
    a = arm("arm3dof")
    first = run(a, make("smc", a), "native")
    new_process(monkeypatch)
    b = heavier(a)
    assert not np.array_equal(b.dyn.model.inertias[2].mass, a.dyn.model.inertias[2].mass)
    second = run(b, make("smc", b), "native")
    assert traces == ["smc", "smc"]
    assert second.u.tobytes() != first.u.tobytes()
    assert_agree(second, run(b, make("smc", b), "numpy"))


@pytest.mark.parametrize("option", [{"switching": "sat"}, {"torque_limit": 5.0},
                                    {"law": "full"}])
def test_another_option_retraces(traces, monkeypatch, option):
    a = arm("arm3dof")
    base = make("smc", a)
    try:
        other = make("smc", a, **option)
    except Exception as exc:  # noqa: BLE001 - an option value this law does not take
        pytest.skip(f"smc does not take {option}: {exc}")
    if memo.trace_key(other, 0) == memo.trace_key(base, 0):
        pytest.skip(f"{option} is smc's default")
    run(a, base, "native")
    new_process(monkeypatch)
    res = run(a, make("smc", a, **option), "native")
    assert traces == ["smc", "smc"]
    assert_agree(res, run(a, make("smc", a, **option), "numpy"))


def test_a_law_without_a_source_file_has_no_key():
    a = arm("arm3dof")
    namespace: dict = {}
    exec(textwrap.dedent('''
        from arm3dof import Controller
        class NoFile(Controller):
            name = "nofile_memo_test"
            gain_names = ("kp",)
            @classmethod
            def default_gains(cls, design):
                return {"kp": 10.0 * design.inertia}
            def control(self, ops, g, state, q, v, q_ref, v_ref, a_ref):
                return -g["kp"] * self.error(q, q_ref, ops), None, {}
    '''), namespace)
    cls = namespace["NoFile"]
    cls.__module__ = "arm3dof_memo_test_nofile"
    assert memo.trace_key(make(cls, a), 0) is None


def _first(tmp_path: Path, monkeypatch) -> tuple[Arm, Path]:
    a = arm("arm3dof")
    run(a, make("pid", a), "native")
    (entry,) = entries(tmp_path)
    new_process(monkeypatch)
    return a, entry


@pytest.mark.parametrize("damage", ["truncate", "edit", "garbage", "others-write"])
def test_a_damaged_memo_entry_is_ignored_and_rewritten(traces, tmp_path, monkeypatch, damage):
    a, entry = _first(tmp_path, monkeypatch)
    good = entry.read_text()
    meta = json.loads(good)
    if damage == "truncate":
        entry.write_text(good[:40])
    elif damage == "edit":
        meta["bytes"] += 1  # its seal no longer matches
        entry.write_text(json.dumps(meta))
    elif damage == "garbage":
        entry.write_bytes(b"\x00\xff" * 50)
    else:
        os.chmod(entry, 0o666)
    run(a, make("pid", a), "native")
    assert traces == ["pid", "pid"]
    (again,) = entries(tmp_path)
    assert again.read_text() == good
    assert (again.stat().st_mode & 0o777) == 0o600


@ROOT_ONLY
def test_a_memo_entry_of_another_user_is_not_used(traces, tmp_path, monkeypatch):
    a, entry = _first(tmp_path, monkeypatch)
    os.chown(entry, NOBODY, NOBODY)
    run(a, make("pid", a), "native")
    assert traces == ["pid", "pid"]
    assert entries(tmp_path)[0].stat().st_uid == os.geteuid()


def _trace_key(a: Arm, ctrl: Controller) -> str:
    """The trace key :func:`arm3dof.native.loop.attempt` forms for ``ctrl`` on ``a``."""
    sig = loop._signature(a.dyn.model)
    pc = loop._params([a.dyn.model])
    fixed = np.where(np.all(pc == 0.0, axis=0), 0.0, np.nan)
    _, _, smooth, eps, _ = loop._friction(a.dyn, a.rs.friction, ctrl.n)
    eps = eps if smooth else 1.0
    key = memo.trace_key(ctrl, sig, smooth, eps, pc.tobytes(), fixed.tobytes(), ctrl.n)
    assert key is not None
    return key


@pytest.mark.parametrize("stale", [
    ("pid", {}, "smc", {}),  # another law: other gains and state (sizes differ)
    ("smc", {}, "smc", {"switching": "sign"}),  # the same sizes, other values
])
def test_a_memo_naming_another_laws_library_fails_the_first_sample_check(
        traces, tmp_path, monkeypatch, stale):
    """An entry that passes every file check but names another law's library (a stale
    memo): the library's law is run at the first sample (only once its declared sizes are
    this law's), differs from NumPy's, and the law is traced; the run is its own."""
    was, was_opts, law, opts = stale
    a = arm("arm3dof")
    run(a, make(was, a, **was_opts), "native")
    (entry,) = entries(tmp_path)
    ctrl = make(law, a, **opts)
    tkey = _trace_key(a, ctrl)
    old = json.loads(entry.read_text())
    memo.record(tkey, old["source"], old["bytes"], old["nv"])
    assert memo.lookup(tkey, ctrl.n) == (old["source"], old["bytes"])
    new_process(monkeypatch)
    res = run(a, make(law, a, **opts), "native")
    assert traces == [was, law]
    assert_agree(res, run(a, make(law, a, **opts), "numpy"))
    assert memo.lookup(tkey, ctrl.n) != (old["source"], old["bytes"])


def test_the_first_sample_check_refuses_a_library_of_other_sizes_before_calling_it():
    class Fn:
        def __init__(self, f):
            self.f = f

        def __call__(self, *args):
            return self.f(*args)

    class Lib:
        a3_law = Fn(lambda *args: pytest.fail("a law of other sizes was called"))
        a3_law_io = Fn(lambda i: 3 if i < 12 else -1)

    with pytest.raises(ValueError, match="values"):
        probe.law_at(Lib(), [None] * 9, (3, 3, 6, 3, 3, 3, 9, 30, 2, 3, 3, 6))  # type: ignore


class Branching(SMC):
    """A Python ``if`` on a value: it does not trace."""

    name = "branching_memo_test"

    def control(self, ops, g, state, q, v, q_ref, v_ref, a_ref):
        u, s, new = super().control(ops, g, state, q, v, q_ref, v_ref, a_ref)
        if s[0, 0] > 100.0:
            u = u * 0.5
        return u, s, new


class Floats(SMC):
    """``float()`` of a value: it traces to NaN, and the trace check refuses it."""

    name = "float_memo_test"

    def control(self, ops, g, state, q, v, q_ref, v_ref, a_ref):
        u, s, new = super().control(ops, g, state, q, v, q_ref, v_ref, a_ref)
        return u * np.clip(100.0 / (abs(float(s[0, 0])) + 1e-9), 0.0, 1.0), s, new


@pytest.mark.parametrize("failure", ["no trace", "trace check", "compiler"])
def test_a_failure_is_never_recorded(traces, tmp_path, monkeypatch, failure):
    a = arm("arm3dof")
    cls = {"no trace": Branching, "trace check": Floats, "compiler": SMC}[failure]
    if failure == "compiler":
        def broken(*args, **kw):
            raise RuntimeError("compiling the native loop failed (1): test")

        monkeypatch.setattr(build, "_compile", broken)
    gains = gains_for("smc", a)
    ref = run(a, make(cls, a, gains), "numpy", duration=SHORT / 4)
    same_bytes(run(a, make(cls, a, gains), "auto", duration=SHORT / 4), ref)
    assert traces == [cls.name]
    assert entries(tmp_path) == []
    assert list((tmp_path / "cache").glob("loop-*")) == []


def test_the_key_covers_the_package_and_versions(monkeypatch):
    a = arm("arm3dof")
    ctrl = make("pid", a)
    base = memo.trace_key(ctrl, 0)
    assert memo.trace_key(ctrl, 1) != base  # the arm's part
    monkeypatch.setattr(memo, "package_digest", lambda: "another arm3dof")
    assert memo.trace_key(ctrl, 0) != base


@pytest.mark.parametrize("robot", ["arm3dof", "ur5", "panda", "double_pendulum", "kinova"])
def test_the_loops_inertial_parameters_are_the_symbolic_dynamics_bits(robot):
    """The loop reads the parameters without importing CasADi; they are the same bits as
    the symbolic dynamics' own (what is folded into the C and what the NumPy path uses)."""
    from arm3dof.model.symbolic import inertial_params

    model = arm(robot).dyn.model
    assert loop._inertial_params(model).tobytes() == inertial_params(model).tobytes()
