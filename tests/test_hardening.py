"""Hardening: every bad input gets one clear line and an exit code, nothing is half-written,
the same seed gives the same bytes, and an untrusted URDF reads nothing it should not.

* Bad inputs (``test_bad_input``): ``arm3dof.cli.main`` in-process (``capfd`` also sees what
  native code writes on fd 2); each case asserts the exit code, exactly one line on stderr
  naming the problem, no traceback, and that the working directory is unchanged.
* Determinism: the same ``run disturbance --seed 3`` twice gives byte-identical
  trajectory.csv / metrics.json / manifest.json (the manifest up to the ``--out`` path).
* Kill tests: ``tune`` and ``run`` subprocesses are SIGKILLed at seeded random times; every
  file left is complete, staging and temp files are hidden, and ``tune --resume`` finishes
  with exactly the gains of an uninterrupted run.
* Untrusted URDFs: mesh paths escaping the allowed directories, entity tricks, huge and
  deeply nested files fail cleanly and fast.

Known bugs outside ``robot.py`` are ``xfail(strict=True)`` with the fix in the reason.
"""

from __future__ import annotations

import csv
import json
import os
import random
import signal
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

from arm3dof.cli import main
from arm3dof.exceptions import ConfigError, InvalidURDF
from arm3dof.robots import load_robot
from arm3dof.robots.catalog import _erd_robots_dir
from arm3dof.robots.files import MAX_MESH_BYTES
from arm3dof.robots.urdf import (
    MAX_LINKS,
    MAX_MOVABLE_JOINTS,
    MAX_URDF_BYTES,
    MAX_VISUALS,
    MAX_XML_DEPTH,
    MAX_XML_ELEMENTS,
)

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

PY = sys.executable

# -- URDF text ----------------------------------------------------------------------------
INERTIAL = ('<inertial><mass value="{m}"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" '
            'iyz="0" izz="0.01"/></inertial>')
STL = ("solid t\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 0.1 0 0\n"
       "vertex 0 0.1 0\nendloop\nendfacet\nendsolid t\n")


def link(name: str, mass: str | None = "1", visual: str = "") -> str:
    inertial = "" if mass is None else INERTIAL.format(m=mass)
    return f'<link name="{name}">{inertial}{visual}</link>'


def joint(name: str, kind: str, parent: str, child: str, *, axis: str = "0 1 0",
          limit: str = 'lower="-1" upper="1" effort="10" velocity="2"',
          xyz: str = "0 0 0.1") -> str:
    lim = f"<limit {limit}/>" if limit else ""
    return (f'<joint name="{name}" type="{kind}"><parent link="{parent}"/>'
            f'<child link="{child}"/><origin xyz="{xyz}"/><axis xyz="{axis}"/>{lim}</joint>')


def robot(*parts: str) -> str:
    return '<?xml version="1.0"?><robot name="t">' + "".join(parts) + "</robot>"


def mesh_visual(filename: str) -> str:
    return f'<visual><geometry><mesh filename="{filename}"/></geometry></visual>'


def one_link(visual: str = "", mass: str | None = "1") -> str:
    """base + one revolute joint carrying link ``a``."""
    return robot(link("base"), link("a", mass, visual), joint("j1", "revolute", "base", "a"))


def deep_xml(depth: int) -> str:
    return '<robot name="t">' + "<a>" * depth + "</a>" * depth + "</robot>"


# -- the input files of the bad-input table -----------------------------------------------
GOOD_STSMC = "[stsmc]\nk1 = [15.0, 15.0, 15.0]\nk2 = [0.1, 0.1, 0.1]\nc = [5.0, 5.0, 5.0]\n"
SCENARIO = ('duration = 0.5\n[initial]\nq = [0.0, 0.0, 0.0]\n[reference]\nkind = "step"\n'
            "target = [0.5, 0.5, 0.5]\n")

INPUTS: dict[str, str | bytes] = {
    # URDFs
    "malformed.urdf": '<robot name="t"><link name="a"></robot',
    "empty.urdf": "",
    "sdf.urdf": '<?xml version="1.0"?><sdf version="1.6"></sdf>',
    "floating.urdf": robot(link("base"), link("a"), link("b"),
                           joint("free", "floating", "base", "a", limit=""),
                           joint("j", "revolute", "a", "b")),
    "planar.urdf": robot(link("base"), link("a"), joint("p", "planar", "base", "a", limit="")),
    "fixed_only.urdf": robot(link("base"), link("a"), joint("f", "fixed", "base", "a")),
    "zero_mass.urdf": one_link(mass=None),
    "negative_mass.urdf": one_link(mass="-2"),
    "unparsable_mass.urdf": one_link(mass="heavy"),
    "missing_mesh.urdf": one_link(mesh_visual("meshes/arm.stl")),
    "missing_link.urdf": robot(link("base"), joint("j1", "revolute", "base", "ghost")),
    "no_limits.urdf": robot(link("base"), link("a"), joint("j1", "revolute", "base", "a",
                                                          limit="")),
    "zero_axis.urdf": robot(link("base"), link("a"), joint("j1", "revolute", "base", "a",
                                                          axis="0 0 0")),
    "inverted_limits.urdf": robot(link("base"), link("a"), joint(
        "j1", "revolute", "base", "a", limit='lower="1" upper="-1" effort="1" velocity="1"')),
    "entity.urdf": ('<?xml version="1.0"?><!DOCTYPE r [<!ENTITY x "y">]>'
                    '<robot name="t"></robot>'),
    "pkg_escape.urdf": one_link(mesh_visual("package://../../etc/passwd")),
    "pkg_etc.urdf": one_link(mesh_visual("package://etc/passwd")),
    "abs_passwd.urdf": one_link(mesh_visual("/etc/passwd")),
    "rel_escape.urdf": one_link(mesh_visual("../../../../../../../../etc/passwd")),
    "deep.urdf": deep_xml(10_000),
    # gains
    "short.toml": "[stsmc]\nk1 = [1.0, 2.0]\nk2 = [0.1, 0.1, 0.1]\nc = [5.0, 5.0, 5.0]\n",
    "nan.toml": GOOD_STSMC.replace("k1 = [15.0", "k1 = [nan"),
    "inf.toml": GOOD_STSMC.replace("c = [5.0", "c = [inf"),
    "negative.toml": GOOD_STSMC.replace("k1 = [15.0", "k1 = [-1.0"),
    "unknown_gain.toml": GOOD_STSMC + "kz = [1.0]\n",
    "missing_gain.toml": "[stsmc]\nk1 = [15.0, 15.0, 15.0]\nc = [5.0, 5.0, 5.0]\n",
    "text_gain.toml": GOOD_STSMC.replace("k1 = [15.0, 15.0, 15.0]", 'k1 = "strong"'),
    "pid_only.toml": "[pid]\nkp = 1.0\nki = 1.0\nkd = 1.0\n",
    "malformed.toml": "[stsmc\nk1 = ",
    "huge_gains.toml": "[stsmc]\nk1 = 1e9\nk2 = 1e9\nc = 1e3\n",
    # scenarios
    "scenario.toml": SCENARIO,
    "unknown_key.toml": SCENARIO.replace("duration = 0.5", "duration = 0.5\nbogus = 1"),
    "no_q.toml": SCENARIO.replace("q = [0.0, 0.0, 0.0]", "v = 0.0"),
    "bad_target.toml": SCENARIO.replace("[0.5, 0.5, 0.5]", "[0.5, 0.5]"),
    "bad_kind.toml": SCENARIO.replace('"step"', '"stp"'),
    "neg_duration.toml": SCENARIO.replace("duration = 0.5", "duration = -1.0"),
    "zero_substeps.toml": SCENARIO.replace("duration = 0.5", "duration = 0.5\nsubsteps = 0"),
    "pulse_scalar.toml": SCENARIO + "[disturbance]\npulse = 1.5\n",
    "latin1.toml": "description = 'caf\xe9'\n".encode("latin-1") + SCENARIO.encode(),
    "big_int.toml": SCENARIO.replace("duration = 0.5", "duration = 99999999999999999999"),
    "huge_int.toml": SCENARIO.replace("q = [0.0", "q = [1" + "0" * 400),
    "two_joints.toml": SCENARIO.replace("[0.0, 0.0, 0.0]", "[1.0, 2.0]").replace(
        "[0.5, 0.5, 0.5]", "[0.5, 0.5]"),
    # tuning bounds
    "bounds_short.toml": "lower = [0.0, 0.0, 0.0]\nupper = [1.0, 1.0, 1.0]\n",
}


@pytest.fixture
def workdir(tmp_path, monkeypatch):
    """A working directory holding the input files (under ``in/``) and an existing
    non-empty output directory ``full/`` and a plain file ``afile``."""
    d = tmp_path / "in"
    d.mkdir()
    for name, text in INPUTS.items():
        (d / name).write_bytes(text if isinstance(text, bytes) else text.encode())
    (tmp_path / "full").mkdir()
    (tmp_path / "full" / "keep.txt").write_text("previous output\n")
    (tmp_path / "afile").write_text("not a directory\n")
    monkeypatch.chdir(tmp_path)
    return tmp_path


def snapshot(root: Path) -> dict[str, bytes | None]:
    """Every path under ``root`` with its bytes (None for directories)."""
    out: dict[str, bytes | None] = {}
    for p in sorted(root.rglob("*")):
        out[str(p.relative_to(root))] = None if p.is_dir() else p.read_bytes()
    return out


@dataclass(frozen=True)
class Case:
    id: str
    argv: tuple[str, ...]
    code: int
    expect: str  # a substring of the error line (case-insensitive)
    xfail: str = ""  # the bug, if this case is known to fail


def case(id: str, argv: str, code: int, expect: str, xfail: str = "") -> Case:
    return Case(id, tuple(argv.split()), code, expect, xfail)


RUN = "run in/scenario.toml --out out"
TUNE = "tune stsmc --backend numpy --swarm 2 --iters 1 --duration 0.1 --out tout"
CASES = [
    # URDFs
    case("urdf-missing", f"{RUN} --urdf in/nope.urdf", 3, "URDF file not found"),
    case("urdf-directory", f"{RUN} --urdf in", 3, "not a file"),
    case("urdf-malformed", f"{RUN} --urdf in/malformed.urdf", 3, "malformed XML"),
    case("urdf-empty", f"{RUN} --urdf in/empty.urdf", 3, "malformed XML"),
    case("urdf-not-robot", f"{RUN} --urdf in/sdf.urdf", 3, "expected <robot>"),
    case("urdf-floating-base", f"{RUN} --urdf in/floating.urdf", 3, "floating base"),
    case("urdf-planar", f"{RUN} --urdf in/planar.urdf", 3, "fixed-base"),
    case("urdf-no-movable-joint", f"{RUN} --urdf in/fixed_only.urdf", 3, "no movable joints"),
    case("urdf-zero-mass", f"{RUN} --urdf in/zero_mass.urdf", 3, "move no mass"),
    case("urdf-negative-mass", f"{RUN} --urdf in/negative_mass.urdf", 3, "mass -2 kg"),
    case("urdf-unparsable-mass", f"{RUN} --urdf in/unparsable_mass.urdf", 3, "not a float"),
    case("urdf-missing-mesh", f"{RUN} --urdf in/missing_mesh.urdf", 3, "not found"),
    case("urdf-missing-link", f"{RUN} --urdf in/missing_link.urdf", 3, "not found"),
    case("urdf-no-limits", f"{RUN} --urdf in/no_limits.urdf", 3, "does not specify limits"),
    case("urdf-zero-axis", f"{RUN} --urdf in/zero_axis.urdf", 3, "non-zero vector"),
    case("urdf-inverted-limits", f"{RUN} --urdf in/inverted_limits.urdf", 3, "lower limit"),
    case("urdf-entity", f"{RUN} --urdf in/entity.urdf", 3, "ENTITY"),
    case("urdf-package-dotdot", f"{RUN} --urdf in/pkg_escape.urdf", 3, "not a package name"),
    case("urdf-package-etc", f"{RUN} --urdf in/pkg_etc.urdf", 3, "no package 'etc'"),
    case("urdf-absolute-mesh", f"{RUN} --urdf in/abs_passwd.urdf", 3, "outside the allowed"),
    case("urdf-relative-escape", f"{RUN} --urdf in/rel_escape.urdf", 3, "outside the allowed"),
    case("urdf-deep", f"{RUN} --urdf in/deep.urdf", 3, "nested more than"),
    case("urdf-unknown-joint", "run step --robot ur5 --joints elbow --out out", 3,
         "no joint(s) ['elbow']"),
    case("urdf-lock-unknown", "run step --robot ur5 --lock-joints elbow --out out", 3,
         "cannot lock"),
    case("package-dir-missing", f"{RUN} --package-dir in/nowhere", 3,
         "package directory not found"),
    # names
    case("robot-unknown", "run step --robot ur6 --out out", 3, "did you mean 'ur5'"),
    case("scenario-unknown", "run stepp --out out", 3, "did you mean 'step'"),
    case("controller-unknown", "run step --controller pidd --out out", 2, "invalid choice"),
    case("controller-unknown-did-you-mean", "run step --controller pidd --out out", 2,
         "did you mean 'pid'"),
    case("reference-kind-unknown", "run in/bad_kind.toml --out out", 3, "did you mean 'step'"),
    # gains
    case("gains-wrong-length", f"{RUN} --gains in/short.toml", 3, "has 2 values"),
    case("gains-nan", f"{RUN} --gains in/nan.toml", 3, "is nan"),
    case("gains-inf", f"{RUN} --gains in/inf.toml", 3, "is inf"),
    case("gains-negative", f"{RUN} --gains in/negative.toml", 3, "must be >= 0"),
    case("gains-unknown-key", f"{RUN} --gains in/unknown_gain.toml", 3, "unknown: ['kz']"),
    case("gains-missing-key", f"{RUN} --gains in/missing_gain.toml", 3, "missing: ['k2']"),
    case("gains-not-numeric", f"{RUN} --gains in/text_gain.toml", 3, "not numeric"),
    case("gains-no-table", f"{RUN} --gains in/pid_only.toml", 3, "no [stsmc] table"),
    case("gains-malformed-toml", f"{RUN} --gains in/malformed.toml", 3, "malformed TOML"),
    case("gains-missing-file", f"{RUN} --gains in/nope.toml", 3, "neither a preset"),
    case("gains-thesis-on-ur5", "run step --robot ur5 --gains thesis --out out", 3,
         "tuned for the 3-DOF thesis arm"),
    # scenarios
    case("scenario-unknown-key", "run in/unknown_key.toml --out out", 3, "unknown key(s)"),
    case("scenario-malformed", "run in/malformed.toml --out out", 3, "malformed TOML"),
    case("scenario-missing-file", "run in/nope.toml --out out", 3, "file not found"),
    case("scenario-no-q", "run in/no_q.toml --out out", 3, "needs q"),
    case("scenario-wrong-length", "run in/bad_target.toml --out out", 3, "has 2 values"),
    case("scenario-negative-duration", "run in/neg_duration.toml --out out", 3, "must be > 0"),
    case("scenario-zero-substeps", "run in/zero_substeps.toml --out out", 3, "substeps"),
    case("scenario-pulse-not-table", "run in/pulse_scalar.toml --out out", 3, "pulse"),
    case("scenario-not-utf8", "run in/latin1.toml --out out", 3, "UTF-8"),
    case("scenario-integer-beyond-int64", "run in/big_int.toml --out out", 3, "duration"),
    case("scenario-integer-beyond-float", "run in/huge_int.toml --out out", 3, "initial.q"),
    case("scenario-wrong-joint-count", "run in/two_joints.toml --out out", 3, "2 joints"),
    # times
    case("h-zero", f"{RUN} --h 0", 3, "h must be > 0"),
    case("h-negative", f"{RUN} --h -0.01", 3, "h must be > 0"),
    case("h-nan", f"{RUN} --h nan", 3, "finite number"),
    case("duration-negative", f"{RUN} --duration -1", 3, "duration must be > 0"),
    case("duration-zero", f"{RUN} --duration 0", 3, "duration must be > 0"),
    case("duration-not-multiple-of-h", f"{RUN} --h 0.03 --duration 0.1", 3,
         "whole number of control periods"),
    case("h-longer-than-duration", f"{RUN} --h 2", 3, "whole number of control periods"),
    case("substeps-zero", f"{RUN} --substeps 0", 3, "substeps must be an integer >= 1"),
    case("h-tiny", f"{RUN} --h 1e-15", 3, "control periods"),
    # other options
    case("seed-negative", f"{RUN} --seed -1", 2, "the seed must be >= 0"),
    case("torque-limit-negative", f"{RUN} --torque-limit -1", 2, "must be > 0"),
    case("torque-limit-text", f"{RUN} --torque-limit lots", 2, "expected a number"),
    case("eps-negative", f"{RUN} --eps -1", 3, "eps must be > 0"),
    case("threads-zero", f"{RUN} --threads 0", 3, "threads"),
    # output directory
    case("out-not-empty", "run in/scenario.toml --out full", 3, "exists and is not empty"),
    case("out-is-file", "run in/scenario.toml --out afile", 3, "is a file"),
    case("out-under-file", "run in/scenario.toml --out afile/sub", 3, "afile"),
    case("out-unwritable", "run in/scenario.toml --out /proc/arm3dof-test/out", 3,
         "/proc/arm3dof-test"),
    # tune
    case("tune-swarm-one", f"{TUNE} --swarm 1", 3, "at least 2 particles"),
    case("tune-iters-negative", f"{TUNE} --iters -3", 3, "iterations must be >= 1"),
    case("tune-iters-zero", f"{TUNE} --iters 0", 3, "iterations must be >= 1"),
    case("tune-resume-nowhere", "tune stsmc --backend numpy --resume nowhere", 3,
         "no checkpoint.npz"),
    case("tune-bounds-malformed", f"{TUNE} --bounds in/malformed.toml", 3, "malformed TOML"),
    case("tune-bounds-keys", f"{TUNE} --bounds in/scenario.toml", 3, "needs lower"),
    case("tune-bounds-size", f"{TUNE} --bounds in/bounds_short.toml", 3, "bounds have 3"),
    case("tune-controller-unknown", "tune stsmcc --backend numpy", 2, "invalid choice"),
    # check, report
    case("check-states-zero", "check --states 0", 3, "states"),
    case("report-missing-dir", "report nowhere", 3, "does not exist"),
]


@pytest.mark.parametrize(
    "c",
    [pytest.param(c, id=c.id, marks=[pytest.mark.xfail(strict=True, reason=f"BUG: {c.xfail}")]
                  if c.xfail else []) for c in CASES],
)
def test_bad_input(c: Case, workdir: Path, capfd):
    """One clear line on stderr, the documented exit code, nothing written."""
    before = snapshot(workdir)
    try:
        code = main(list(c.argv))
    except SystemExit as exc:  # argparse usage errors
        code = exc.code
    out, err = capfd.readouterr()
    lines = err.strip().splitlines()
    assert "Traceback" not in err
    assert code == c.code, err
    if c.code == 2:  # argparse: the usage, then one error line
        errors = [ln for ln in lines if "error:" in ln]
        assert len(errors) == 1, err
        assert c.expect.lower() in errors[0].lower(), err
    else:
        assert len(lines) == 1, err
        assert lines[0].startswith("arm3dof: error: "), err
        assert c.expect.lower() in lines[0].lower(), err
    assert out == ""
    assert snapshot(workdir) == before


def test_a_diverged_run_is_one_line_and_leaves_what_was_simulated(workdir: Path, capfd):
    """Exit 4 with one line naming the time; the run directory holds the run until then."""
    code = main(["run", "step", "--gains", "in/huge_gains.toml", "--out", "out"])
    err = capfd.readouterr().err.strip().splitlines()
    assert code == 4 and len(err) == 1
    assert err[0].startswith("arm3dof: error: ") and "diverged at t" in err[0]
    manifest = json.loads((workdir / "out" / "manifest.json").read_text())
    assert manifest["controllers"]["stsmc"]["diverged_at"] > 0


def test_resume_with_another_configuration(tmp_path, monkeypatch, capfd):
    """A checkpoint of another configuration is refused, and the checkpoint is untouched."""
    monkeypatch.chdir(tmp_path)
    assert main(["tune", "stsmc", "--backend", "numpy", "--swarm", "2", "--iters", "1",
                 "--duration", "0.1", "--out", "t"]) == 0
    capfd.readouterr()
    before = snapshot(tmp_path)
    code = main(["tune", "stsmc", "--backend", "numpy", "--swarm", "3", "--iters", "1",
                 "--duration", "0.1", "--resume", "t"])
    err = capfd.readouterr().err
    assert code == 3
    assert "Traceback" not in err
    assert err.strip().splitlines()[-1].endswith("belongs to a different tuning configuration")
    assert snapshot(tmp_path) == before


def test_resume_with_another_configuration_is_one_line(tmp_path, monkeypatch, capfd):
    monkeypatch.chdir(tmp_path)
    assert main(["tune", "stsmc", "--backend", "numpy", "--swarm", "2", "--iters", "1",
                 "--duration", "0.1", "--out", "t"]) == 0
    capfd.readouterr()
    main(["tune", "stsmc", "--backend", "numpy", "--swarm", "3", "--iters", "1",
          "--duration", "0.1", "--resume", "t"])
    assert len(capfd.readouterr().err.strip().splitlines()) == 1


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into a read-only directory")
def test_out_in_read_only_directory(tmp_path, monkeypatch, capfd):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "ro").mkdir(mode=0o555)
    assert main(["run", "step", "--duration", "0.1", "--out", "ro/out"]) == 3


def test_usage_error_through_the_real_entry_point(tmp_path):
    """The installed entry point (``python -m arm3dof``) behaves like ``main``."""
    proc = subprocess.run([PY, "-m", "arm3dof", "run", "stepp"], cwd=tmp_path,
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 3
    assert proc.stderr.strip().splitlines() == [
        "arm3dof: error: unknown scenario 'stepp'. Did you mean 'step'? Valid scenarios: "
        "disturbance, lag, openloop, ramp, setpoint, sine, step"]
    assert list(tmp_path.iterdir()) == []


_INTERRUPT_AT_IMPORT = """
import os, signal, sys
class Interrupt:
    def find_spec(self, name, path=None, target=None):
        if name == "pinocchio":
            os.kill(os.getpid(), signal.SIGINT)
        return None
sys.meta_path.insert(0, Interrupt())
sys.argv = ["arm3dof", "run", "step"]
from arm3dof.cli import main  # what the console script does
sys.exit(main())
"""


def test_ctrl_c_while_importing(tmp_path):
    """Ctrl-C while the command's libraries load (``arm3dof`` imports them inside ``main``,
    not at ``from arm3dof.cli import main``): the one ``interrupted`` line, exit 130."""
    proc = subprocess.run([PY, "-c", _INTERRUPT_AT_IMPORT], cwd=tmp_path,
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 130
    assert "Traceback" not in proc.stderr
    assert proc.stderr.strip().splitlines() == ["arm3dof: interrupted"]


# -- determinism --------------------------------------------------------------------------
def test_same_seed_same_bytes(tmp_path):
    """Two runs of the same command and seed write byte-identical outputs."""
    outs = {}
    for name in ("first-run", "second-run"):
        proc = subprocess.run([PY, "-m", "arm3dof", "run", "disturbance", "--seed", "3",
                               "--out", name], cwd=tmp_path, capture_output=True, text=True,
                              timeout=120)
        assert proc.returncode == 0, proc.stderr
        outs[name] = tmp_path / name
    a, b = outs["first-run"], outs["second-run"]
    for f in ("trajectory.csv", "metrics.json"):
        assert (a / f).read_bytes() == (b / f).read_bytes(), f
    ma, mb = (a / "manifest.json").read_bytes(), (b / "manifest.json").read_bytes()
    assert ma.replace(b'"first-run"', b'"OUT"') == mb.replace(b'"second-run"', b'"OUT"')
    manifest = json.loads(ma)
    assert str(tmp_path) not in ma.decode()  # no temp (staging) path
    assert manifest["command"] == ["arm3dof", "run", "disturbance", "--seed", "3", "--out",
                                   "first-run"]
    assert manifest["scenario"]["seed"] == 3
    assert manifest["scenario"]["table"]["disturbance"]["noise"]["amplitude"] == 0.1
    assert manifest["robot"]["urdf_sha256"]
    assert set(manifest["versions"]) >= {"python", "numpy", "pinocchio"}
    assert not any(k in ma.decode().lower() for k in ("timestamp", "date", "hostname"))


def test_the_seed_matters():
    """…and another seed gives another noise sequence (the seed reaches the disturbance)."""
    from arm3dof import load_robot as lr
    from arm3dof import load_scenario, run_experiment

    arm = lr("arm3dof")
    u = [run_experiment(arm, load_scenario("disturbance", seed=s).with_options(duration=0.5),
                        ["stsmc"]).results["stsmc"].u for s in (3, 3, 4)]
    np.testing.assert_array_equal(u[0], u[1])
    assert not np.array_equal(u[0], u[2])


# -- kill tests ---------------------------------------------------------------------------
TUNE_FILES = {"checkpoint.npz", "gains.toml", "history.csv", "convergence.png",
              "metrics.json", "manifest.json",
              # the tuned gains' response over the thesis gains'
              "positions.png", "velocities.png", "torques.png", "errors.png", "sliding.png",
              "overview.png"}


def _png_complete(data: bytes) -> bool:
    return data.startswith(b"\x89PNG\r\n\x1a\n") and data[-8:-4] == b"IEND"


def assert_complete_tune_dir(d: Path) -> None:
    """Every visible file is a known output and complete; hidden ones are temp files."""
    for p in d.iterdir():
        if p.name.startswith("."):
            assert p.name.endswith(".tmp"), p  # an interrupted atomic write, never an output
            continue
        assert p.name in TUNE_FILES, p
        data = p.read_bytes()
        if p.suffix == ".json":
            json.loads(data)
        elif p.suffix == ".npz":
            with np.load(p) as ck:
                assert int(ck["iteration"]) >= 1
                assert ck["position"].shape == ck["velocity"].shape
                assert len(ck["history"]) == int(ck["iteration"])
        elif p.suffix == ".toml":
            gains = tomllib.loads(data.decode())["stsmc"]
            assert set(gains) == {"k1", "k2", "c"}
        elif p.suffix == ".csv":
            rows = list(csv.reader(data.decode().splitlines()))
            assert rows[0] == ["iteration", "best_cost", "mean_cost"]
            assert all(len(r) == 3 for r in rows[1:])
            assert [int(r[0]) for r in rows[1:]] == list(range(1, len(rows)))
        elif p.suffix == ".png":
            assert _png_complete(data), p


def _kill_when(cmd: list[str], cwd: Path, ready, jitter: float, timeout: float = 120) -> \
        int | None:
    """Start ``cmd``; once ``ready()`` is true wait ``jitter`` s and SIGKILL it.

    Returns its return code, or None if it was killed.
    """
    proc = subprocess.Popen(cmd, cwd=cwd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + timeout
    try:
        while not ready():
            if proc.poll() is not None:
                return proc.returncode
            if time.monotonic() > deadline:
                raise AssertionError(f"{cmd} did not get ready in {timeout} s")
            time.sleep(0.005)
        try:
            return proc.wait(timeout=jitter)
        except subprocess.TimeoutExpired:
            proc.send_signal(signal.SIGKILL)
            proc.wait()
            return None
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()


def _kill_after(cmd: list[str], cwd: Path, delay: float) -> int | None:
    """Start ``cmd``, SIGKILL it after ``delay`` s; its return code (None if killed)."""
    return _kill_when(cmd, cwd, lambda: True, delay)


def _iteration(ckpt: Path) -> int:
    """The iteration recorded in a checkpoint (0 if there is none yet)."""
    try:
        with np.load(ckpt) as ck:
            return int(ck["iteration"])
    except (FileNotFoundError, OSError, ValueError, KeyError):
        return 0


def test_killed_tune_leaves_complete_files_and_resumes(tmp_path):
    """SIGKILL at seeded random points (during start-up, in the middle of the iterations,
    while the final outputs are written): every file left is complete, and ``--resume``
    ends with the gains, history and metrics of an uninterrupted run, byte for byte."""
    iters = 30
    args = ["tune", "stsmc", "--swarm", "10", "--iters", str(iters), "--backend", "numpy",
            "--plots"]
    base = [PY, "-m", "arm3dof", *args]
    ref = subprocess.run([*base, "--out", "ref"], cwd=tmp_path, capture_output=True,
                         timeout=300)
    assert ref.returncode == 0, ref.stderr
    rng = random.Random(20240611)
    out = tmp_path / "killed"
    ckpt = out / "checkpoint.npz"
    # kill points: a time after start; after iteration k (+ up to one iteration's time);
    # after the last iteration (+ up to the time the outputs take)
    points = [(lambda: True, rng.uniform(0.2, 1.5)),
              *[((lambda k=k: _iteration(ckpt) >= k), rng.uniform(0.0, 0.15))
                for k in sorted(rng.sample(range(2, iters), 3))],
              (lambda: _iteration(ckpt) >= iters, rng.uniform(0.0, 1.0))]
    kills = 0
    for ready, jitter in points:
        if ckpt.exists():
            cmd = [*base, "--resume", str(out)]
        else:  # killed before the first checkpoint: nothing there to resume, or lose
            assert not [p for p in out.glob("*") if not p.name.startswith(".")]
            cmd = [*base, "--out", str(out)]
        code = _kill_when(cmd, tmp_path, ready, jitter)
        kills += code is None
        assert code in (None, 0)
        if out.exists():
            assert_complete_tune_dir(out)
    assert kills >= 3
    cmd = [*base, "--resume", str(out)] if ckpt.exists() else \
        [*base, "--out", str(out), "--force"]
    done = subprocess.run(cmd, cwd=tmp_path, capture_output=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert_complete_tune_dir(out)
    assert {p.name for p in out.iterdir() if not p.name.startswith(".")} == TUNE_FILES
    for f in ("gains.toml", "history.csv", "metrics.json"):
        assert (out / f).read_bytes() == (tmp_path / "ref" / f).read_bytes(), f


def terminal_sigint() -> None:
    """A child's SIGINT as a terminal's Ctrl-C finds it: default and unblocked, whatever
    this test process inherited or left (a full run once started the child with SIGINT
    ignored, and the signal never arrived)."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})


def test_ctrl_c_during_tune_keeps_best_gains(tmp_path):
    """SIGINT: exit 130, best-so-far gains.toml, a resumable checkpoint."""
    cmd = [PY, "-m", "arm3dof", "tune", "stsmc", "--swarm", "10", "--iters", "300",
           "--backend", "numpy", "--out", "t"]  # minutes unless interrupted
    proc = subprocess.Popen(cmd, cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, preexec_fn=terminal_sigint)
    deadline = time.monotonic() + 60
    while not (tmp_path / "t" / "checkpoint.npz").exists() and time.monotonic() < deadline:
        time.sleep(0.02)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    if proc.returncode == 0:  # finished before the signal arrived
        pytest.skip("the tuning run finished before SIGINT")
    assert proc.returncode == 130, err
    assert "Traceback" not in err
    assert err.strip().splitlines()[-1].startswith("arm3dof: interrupted; best gains so far")
    assert_complete_tune_dir(tmp_path / "t")
    assert "interrupted after" in (tmp_path / "t" / "gains.toml").read_text()


SWEEP_FILES = {"sweep.json", "chunks", "samples.csv", "summary.json", "boxplots.png"}


def assert_complete_sweep_dir(d: Path, chunk: int, controllers: int = 3) -> None:
    """Visible files are complete: JSON parses, each chunk file has all its rows."""
    for p in d.iterdir():
        if p.name.startswith("."):
            assert p.name.endswith(".tmp"), p
            continue
        assert p.name in SWEEP_FILES, p
        if p.suffix == ".json":
            json.loads(p.read_bytes())
        elif p.suffix == ".png":
            assert _png_complete(p.read_bytes()), p
    for c in sorted((d / "chunks").glob("*")) if (d / "chunks").exists() else []:
        if c.name.startswith("."):
            assert c.name.endswith(".tmp"), c
            continue
        rows = list(csv.reader(c.read_text().splitlines()))
        assert len(rows) == 1 + chunk * controllers, c
        assert all(len(r) == len(rows[0]) for r in rows), c


def test_killed_sweep_leaves_complete_chunks_and_resumes(tmp_path):
    """SIGKILL a sweep at seeded random points (between and inside chunks, while the
    results are assembled); ``--resume`` then gives the bytes of an uninterrupted sweep."""
    chunk, samples = 16, 256
    base = [PY, "-m", "arm3dof", "sweep", "step", "--samples", str(samples), "--chunk",
            str(chunk), "--duration", "2"]
    ref = subprocess.run([*base, "--out", "ref"], cwd=tmp_path, capture_output=True,
                         timeout=300)
    assert ref.returncode == 0, ref.stderr
    out = tmp_path / "killed"
    n_chunks = samples // chunk

    def done() -> int:
        d = out / "chunks"
        return len([c for c in d.glob("chunk-*.csv")]) if d.exists() else 0

    rng = random.Random(99)
    points = [(lambda: True, rng.uniform(0.2, 1.2)),
              *[((lambda k=k: done() >= k), rng.uniform(0.0, 0.1))
                for k in sorted(rng.sample(range(1, n_chunks), 3))],
              (lambda: done() >= n_chunks, rng.uniform(0.0, 0.4))]
    kills = 0
    for ready, jitter in points:
        cmd = [*base, "--resume", str(out)] if (out / "sweep.json").exists() else \
            [*base, "--out", str(out), "--force"]
        code = _kill_when(cmd, tmp_path, ready, jitter)
        kills += code is None
        assert code in (None, 0)
        if out.exists():
            assert_complete_sweep_dir(out, chunk)
    assert kills >= 3
    cmd = [*base, "--resume", str(out)] if (out / "sweep.json").exists() else \
        [*base, "--out", str(out), "--force"]
    fin = subprocess.run(cmd, cwd=tmp_path, capture_output=True, timeout=300)
    assert fin.returncode == 0, fin.stderr
    assert_complete_sweep_dir(out, chunk)
    for f in ("samples.csv", "summary.json"):
        assert (out / f).read_bytes() == (tmp_path / "ref" / f).read_bytes(), f


RUN_FILES = {"trajectory.csv", "metrics.json", "manifest.json", "positions.png",
             "torques.png", "velocities.png", "errors.png", "sliding.png", "overview.png"}


def assert_complete_run_dir(d: Path, rows: int) -> None:
    assert {p.name for p in d.iterdir()} == RUN_FILES, d
    for name in ("metrics.json", "manifest.json"):
        json.loads((d / name).read_bytes())
    lines = (d / "trajectory.csv").read_text().splitlines()
    assert len(lines) == rows + 1 and lines[-1].count(",") == lines[0].count(",")
    for p in d.glob("*.png"):
        assert _png_complete(p.read_bytes()), p


def test_killed_run_leaves_nothing_or_a_complete_run(tmp_path):
    """SIGKILL ``run`` at seeded random times: ``runs/`` holds only complete run
    directories (staging directories are hidden, '.'-prefixed)."""
    rng = random.Random(7)
    completed = 0
    for _ in range(4):
        code = _kill_after([PY, "-m", "arm3dof", "run", "step", "--duration", "2"], tmp_path,
                           rng.uniform(0.3, 2.5))
        completed += code == 0
        runs = tmp_path / "runs"
        if runs.exists():
            for p in runs.iterdir():
                if p.name.startswith("."):
                    continue  # an interrupted staging directory
                assert_complete_run_dir(p, rows=201)
    done = subprocess.run([PY, "-m", "arm3dof", "run", "step", "--duration", "2"],
                          cwd=tmp_path, capture_output=True, timeout=120)
    assert done.returncode == 0, done.stderr
    visible = [p for p in (tmp_path / "runs").iterdir() if not p.name.startswith(".")]
    assert len(visible) == completed + 1
    for p in visible:
        assert_complete_run_dir(p, rows=201)


_KILL_IN_COMMIT = """
import os, pathlib, sys
calls = [0]
original = pathlib.Path.replace
def replace(self, target):
    result = original(self, target)
    calls[0] += 1
    if calls[0] == 2:  # _Staging.commit moves file by file: die after the second one
        os._exit(9)
    return result
pathlib.Path.replace = replace
from arm3dof.cli import main
sys.exit(main(sys.argv[1:]))
"""


def test_killed_forced_rerun_is_old_or_new(tmp_path):
    run = [PY, "-c", _KILL_IN_COMMIT, "run", "disturbance", "--duration", "1", "--out", "o"]
    first = subprocess.run([*run, "--seed", "1"], cwd=tmp_path, capture_output=True)
    assert first.returncode == 0, first.stderr  # a fresh --out: one rename, no kill
    old = snapshot(tmp_path / "o")
    second = subprocess.run([*run, "--seed", "2", "--force"], cwd=tmp_path,
                            capture_output=True)
    assert second.returncode == 9
    now = snapshot(tmp_path / "o")
    assert now == old or now["metrics.json"] != old["metrics.json"] and all(
        now[k] != old[k] for k in ("trajectory.csv", "manifest.json"))


# -- untrusted URDFs ----------------------------------------------------------------------
def write(d: Path, text: str | bytes, name: str = "robot.urdf") -> Path:
    p = d / name
    p.parent.mkdir(parents=True, exist_ok=True)
    p.write_bytes(text if isinstance(text, bytes) else text.encode())
    return p


def refused(path: Path, match: str, seconds: float = 3.0, **kwargs) -> str:
    """load_robot fails with InvalidURDF matching ``match``, within ``seconds``."""
    t0 = time.perf_counter()
    with pytest.raises(InvalidURDF, match=match) as info:
        load_robot(urdf=path, **kwargs)
    assert time.perf_counter() - t0 < seconds
    assert "\n" not in str(info.value)
    return str(info.value)


@pytest.mark.parametrize(("mesh", "match"), [
    ("package://../../etc/passwd", "not a package name"),
    ("package://etc/passwd", "no package 'etc'"),
    ("package://./etc/passwd", "not a package name"),
    ("/etc/passwd", "outside the allowed"),
    ("file:///etc/passwd", "outside the allowed"),
    ("../../../../../../../../etc/passwd", "outside the allowed"),
    ("meshes/../../../../../../../etc/passwd", "outside the allowed"),
    ("http://example.com/arm.stl", "scheme 'http' is not supported"),
])
def test_mesh_paths_cannot_escape(tmp_path, mesh, match):
    """No mesh outside the URDF's directory, its package and the given directories."""
    msg = refused(write(tmp_path / "arm", one_link(mesh_visual(mesh))), match)
    assert repr(mesh) in msg  # names the offending file


def test_package_uri_cannot_leave_its_package(tmp_path):
    pkg = tmp_path / "share" / "mypkg"
    write(pkg, STL, "meshes/x.stl")
    path = write(tmp_path / "arm", one_link(mesh_visual("package://mypkg/../../../etc/passwd")))
    msg = refused(path, "outside the allowed", package_dirs=[tmp_path / "share"])
    assert str(pkg) in msg  # names the allowed root


def test_symlink_out_of_the_urdf_directory_is_refused(tmp_path):
    d = tmp_path / "arm"
    (d / "meshes").mkdir(parents=True)
    (d / "meshes" / "arm.stl").symlink_to("/etc/passwd")
    refused(write(d, one_link(mesh_visual("meshes/arm.stl"))), "resolves to /etc/passwd")


def test_texture_outside_is_refused(tmp_path):
    visual = ('<visual><geometry><box size="0.1 0.1 0.1"/></geometry><material name="m">'
              '<texture filename="/etc/passwd"/></material></visual>')
    refused(write(tmp_path, one_link(visual)), "texture '/etc/passwd'")


def test_ros_package_path_is_not_used(tmp_path, monkeypatch):
    """Pinocchio would also search ROS_PACKAGE_PATH; the checked paths are all it sees."""
    monkeypatch.setenv("ROS_PACKAGE_PATH", "/")
    refused(write(tmp_path, one_link(mesh_visual("package://etc/passwd"))), "no package")


def test_old_parent_package_dirs_are_gone(tmp_path):
    """The URDF's parents used to be package directories: package://<sibling>/... read any
    file beside them. Now a package must be given or contain the URDF (package.xml)."""
    write(tmp_path / "secrets", "top secret", "key.stl")
    path = write(tmp_path / "a" / "b", one_link(mesh_visual("package://secrets/key.stl")))
    refused(path, "no package 'secrets'")


@pytest.mark.parametrize("text", [
    '<?xml version="1.0"?><!DOCTYPE lolz [<!ENTITY lol "lol"><!ENTITY lol2 '
    '"&lol;&lol;&lol;&lol;&lol;&lol;&lol;&lol;&lol;&lol;">]><robot name="&lol2;"/>',
    '<?xml version="1.0"?><!DOCTYPE r [<!ENTITY xxe SYSTEM "file:///etc/passwd">]>'
    '<robot name="t">&xxe;</robot>',
    '<?xml version="1.0"?><!DOCTYPE r SYSTEM "http://example.com/r.dtd"><robot name="t"/>',
], ids=["billion-laughs", "external-entity", "external-dtd"])
def test_entity_tricks_are_refused(tmp_path, text):
    refused(write(tmp_path, text), "DOCTYPE/ENTITY")


def test_entity_tricks_in_utf16_are_refused(tmp_path):
    """The parser itself refuses the declaration, whatever the encoding."""
    text = ('<?xml version="1.0" encoding="UTF-16"?><!DOCTYPE r [<!ENTITY x "y">]>'
            '<robot name="t"></robot>')
    refused(write(tmp_path, text.encode("utf-16")), "DOCTYPE/ENTITY")


def test_huge_file_is_refused_unread(tmp_path):
    path = tmp_path / "huge.urdf"
    with open(path, "wb") as f:
        f.write(b'<robot name="t">')
        f.truncate(25_000_000)
    assert path.stat().st_size > MAX_URDF_BYTES
    refused(path, "larger than", seconds=1.0)


def test_deep_nesting_is_refused(tmp_path):
    refused(write(tmp_path, deep_xml(10_000)), f"nested more than {MAX_XML_DEPTH} deep")


def test_many_elements_are_refused_early(tmp_path):
    """19 MB of empty elements: stopped at the element limit, not built into a tree."""
    n = 4_500_000
    path = write(tmp_path, b'<robot name="t">' + b"<a/>" * n + b"</robot>")
    assert path.stat().st_size < MAX_URDF_BYTES
    refused(path, f"more than {MAX_XML_ELEMENTS} XML elements")


def test_many_joints_are_refused(tmp_path):
    """Pinocchio's Data grows as the cube of the joints (400: 4 GB): bounded up front."""
    n = MAX_MOVABLE_JOINTS + 1
    parts = [link(f"l{i}") for i in range(n + 1)]
    parts += [joint(f"j{i}", "revolute", f"l{i}", f"l{i + 1}") for i in range(n)]
    refused(write(tmp_path, robot(*parts)), "movable joints; at most")


def test_long_chains_are_refused(tmp_path):
    """10,000 links in a chain crash Pinocchio's parser (stack): refused before."""
    n = 10_000
    parts = [link(f"l{i}", None) for i in range(n + 1)]
    parts += [joint(f"f{i}", "fixed", f"l{i}", f"l{i + 1}", limit="") for i in range(n)]
    refused(write(tmp_path, robot(*parts)), f"at most {MAX_LINKS} are allowed")


def test_many_visuals_are_refused(tmp_path):
    """Each mesh is read when a scene is drawn: bounded up front."""
    write(tmp_path, STL, "m.stl")
    visuals = mesh_visual("m.stl") * (MAX_VISUALS + 1)
    refused(write(tmp_path, one_link(visuals)), f"at most {MAX_VISUALS} are allowed")


def test_huge_mesh_is_refused_unread(tmp_path):
    with open(tmp_path / "big.stl", "wb") as f:
        f.truncate(MAX_MESH_BYTES + 1)  # sparse: nothing is written
    refused(write(tmp_path, one_link(mesh_visual("big.stl"))), "bytes, more than the",
            seconds=1.0)


def test_urdfdom_messages_never_reach_stderr(tmp_path, capfd):
    """urdfdom prints its errors on the C stderr; they become the one-line message."""
    refused(write(tmp_path, robot(link("base"), link("base"))), "link 'base' is not unique")
    assert capfd.readouterr().err == ""


# -- what still loads ---------------------------------------------------------------------
def test_mesh_in_the_urdf_directory_loads(tmp_path):
    d = tmp_path / "arm"
    write(d, STL, "meshes/a.stl")
    r = load_robot(urdf=write(d, one_link(mesh_visual("meshes/a.stl"))))
    assert [str(v.mesh) for v in r.visuals] == [str(d / "meshes/a.stl")]


def test_ros_package_layout_loads(tmp_path):
    """pkg/package.xml, pkg/urdf/arm.urdf, pkg/meshes/a.stl: package:// and ../ both work."""
    pkg = tmp_path / "ws" / "my_arm"
    write(pkg, "<package><name>my_arm</name></package>", "package.xml")
    write(pkg, STL, "meshes/a.stl")
    for uri in ("package://my_arm/meshes/a.stl", "../meshes/a.stl"):
        r = load_robot(urdf=write(pkg, one_link(mesh_visual(uri)), "urdf/arm.urdf"))
        assert str(r.visuals[0].mesh) == str(pkg / "meshes/a.stl")
        assert r.package_dirs == (pkg,)


def test_package_dir_given(tmp_path):
    share = tmp_path / "share"
    write(share / "my_arm", STL, "meshes/a.stl")
    path = write(tmp_path / "elsewhere", one_link(mesh_visual("package://my_arm/meshes/a.stl")))
    refused(path, "no package 'my_arm'")
    for d in (share, share / "my_arm"):  # the directory holding it, or the package itself
        r = load_robot(urdf=path, package_dirs=[d])
        assert str(r.visuals[0].mesh) == str(share / "my_arm/meshes/a.stl")


def test_package_dir_must_exist(tmp_path):
    with pytest.raises(ConfigError, match="package directory not found"):
        load_robot("arm3dof", package_dirs=[tmp_path / "nope"])


def test_example_robot_data_by_path():
    """An example-robot-data URDF loaded by path finds its own package (package.xml)."""
    path = _erd_robots_dir() / "ur_description/urdf/ur5_robot.urdf"
    by_path, by_name = load_robot(urdf=path), load_robot("ur5")
    assert by_path.package_dirs == by_name.package_dirs
    assert [v.mesh for v in by_path.visuals] == [v.mesh for v in by_name.visuals]


# -- the mass matrix ----------------------------------------------------------------------
def test_massless_last_link_names_the_joint(tmp_path):
    text = robot(link("base"), link("a"), link("b", None), joint("j1", "revolute", "base", "a"),
                 joint("j2", "revolute", "a", "b"))
    refused(write(tmp_path, text), r"joint\(s\) j2 move no mass")


def test_point_mass_without_inertia_on_its_own_axis(tmp_path):
    """A point mass on the axis of the only joint that carries it: nothing to move."""
    text = robot(link("base"), '<link name="a"><inertial><mass value="1"/><inertia ixx="0" '
                 'ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial></link>',
                 joint("j1", "revolute", "base", "a"))
    refused(write(tmp_path, text), "move no mass")


def test_degenerate_joints_are_refused(tmp_path):
    """Two prismatic joints along x moving one mass: M = [[1, 1], [1, 1]] everywhere."""
    text = robot(link("base"), link("a", None), link("b"),
                 joint("p1", "prismatic", "base", "a", axis="1 0 0"),
                 joint("p2", "prismatic", "a", "b", axis="1 0 0"))
    refused(write(tmp_path, text), "singular in every configuration tried")


def test_singular_only_at_neutral_still_loads(tmp_path):
    """Point masses on joint 1's axis at the neutral pose (like the thesis arm upright):
    M is singular there, but not elsewhere, so the arm is fine."""
    point = ('<link name="{0}"><inertial><origin xyz="0 0 {1}"/><mass value="1"/><inertia '
             'ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial></link>')
    text = robot(link("base"), point.format("a", 0.5), point.format("b", 0.3),
                 joint("j1", "revolute", "base", "a", axis="0 0 1", xyz="0 0 0"),
                 joint("j2", "revolute", "a", "b", xyz="0 0 0.5"))
    r = load_robot(urdf=write(tmp_path, text))
    import pinocchio as pin

    m = pin.crba(r.model, r.model.createData(), r.neutral())
    assert abs(np.linalg.det(np.triu(m) + np.triu(m, 1).T)) < 1e-12


@pytest.mark.parametrize("axis", ["0 -1 0", "0.6 -0.8 0"])
def test_continuous_joint_about_an_unaligned_axis(tmp_path, axis):
    """A continuous joint about an axis that is not +x/+y/+z (Pinocchio: unbounded
    unaligned) loads like the revolute one (its Python binding has no ``axis``; found by
    the URDF fuzz test)."""
    import pinocchio as pin

    def arm(kind: str) -> Path:
        limit = "" if kind == "continuous" else 'lower="-9" upper="9" effort="1" velocity="1"'
        text = robot(link("base"), link("a"), link("b"),
                     joint("j1", "revolute", "base", "a", axis="0 0 1"),
                     joint("j2", kind, "a", "b", axis=axis, limit=limit, xyz="0.2 0 0.1"))
        return write(tmp_path, text, f"{kind}.urdf")

    cont, rev = load_robot(urdf=arm("continuous")), load_robot(urdf=arm("revolute"))
    assert cont.continuous_joints == ("j2",) and cont.nq == cont.nv == 2
    q = np.array([0.4, -1.1])
    m = [pin.crba(r.model, r.model.createData(), q) for r in (cont, rev)]
    np.testing.assert_allclose(m[0], m[1], atol=1e-12)


def test_loading_in_threads_keeps_stderr(tmp_path, capfd):
    """The fd-2 capture is process-wide: loads in threads are serialised, and fd 2 is
    restored (what is written to it afterwards still arrives)."""
    from concurrent.futures import ThreadPoolExecutor

    bad = write(tmp_path, robot(link("base"), link("base")), "bad.urdf")

    def load(i: int) -> str:
        try:
            load_robot(urdf=bad) if i % 2 else load_robot("arm3dof")
        except InvalidURDF as exc:
            return str(exc)
        return "ok"

    with ThreadPoolExecutor(8) as pool:
        got = list(pool.map(load, range(32)))
    assert got.count("ok") == 16
    assert all("is not unique" in g for g in got if g != "ok")
    os.write(2, b"still here\n")
    assert capfd.readouterr().err == "still here\n"


#: example-robot-data files refused on purpose, and why
_ERD_REFUSED = {
    "romeo.urdf": "move no mass",  # massless finger links: M singular (lock the fingers)
    "romeo_laas_small.urdf": "outside the allowed",  # file:///usr/Romeo/... meshes
    "ur3.urdf": "No name given for the robot",  # a broken file (urdfdom)
    # its fingers mimic 'index_q1' etc., which it does not have (they are 'Left_index_q1')
    "alex_psyonic_hands.urdf": "which is not a joint of the URDF",
}


@pytest.mark.slow
def test_every_example_robot_data_urdf_loads_or_is_refused_for_a_reason():
    """The bounds and checks do not refuse real robots: every URDF example-robot-data
    ships (69: arms, hands, humanoids, quadrupeds, TIAGo dual with 101 joints) loads by
    path (its mimic joints locked), except the few refused on purpose (and trees with only
    fixed joints)."""
    files = sorted(_erd_robots_dir().rglob("*.urdf"))
    assert len(files) > 50
    loaded = 0
    for p in files:
        try:
            load_robot(urdf=p)  # locks only the joints that mimic another
            loaded += 1
        except InvalidURDF as exc:
            assert _ERD_REFUSED.get(p.name, "no movable joints") in str(exc), p
    assert loaded > 50


def test_package_uri_with_a_leading_slash(tmp_path):
    """package:///NAME/... (TALOS's files have it; Pinocchio accepts it) is NAME/..."""
    share = tmp_path / "share"
    write(share / "my_arm", STL, "meshes/a.stl")
    path = write(tmp_path, one_link(mesh_visual("package:///my_arm/meshes/a.stl")))
    r = load_robot(urdf=path, package_dirs=[share])
    assert str(r.visuals[0].mesh) == str(share / "my_arm/meshes/a.stl")


def test_inertia_not_positive_semidefinite_is_a_warning(tmp_path, caplog):
    """Published models have slightly unphysical link inertias (TIAGo's antennas): they
    load with a warning naming the link; only a singular M(q) is refused."""
    text = robot(link("base"), '<link name="a"><inertial><mass value="1"/><inertia ixx="-0.001"'
                 ' ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial></link>',
                 joint("j1", "revolute", "base", "a"))
    with caplog.at_level("WARNING", logger="arm3dof.robots.urdf"):
        load_robot(urdf=write(tmp_path, text))
    assert "link 'a' has an inertia tensor that is not positive semi-definite" in caplog.text


def test_urdfdom_message_spanning_lines(tmp_path, capfd):
    """urdfdom quotes the bad value, newline and all: still one line, nothing on stderr
    (found by the URDF fuzz test)."""
    visual = ('<visual><geometry><box size="0.1 0.1 0.1"/></geometry><material name="m">'
              '<color rgba="&#10;"/></material></visual>')
    msg = refused(write(tmp_path, one_link(visual)), "while parsing a color value")
    assert "at line" not in msg
    assert capfd.readouterr().err == ""
