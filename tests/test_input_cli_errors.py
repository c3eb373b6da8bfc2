"""Bad command lines and input files: one clear line and an exit code, nothing written.

``test_bad_input`` runs ``arm3dof.cli.main`` in-process (``capfd`` also sees what native
code writes on fd 2) over a table of cases (URDFs, names, gains, scenarios, times, other
options, the output directory, ``tune``, ``check`` and ``report``); each case asserts the
exit code, exactly one line on stderr naming the problem, no traceback, and that the
working directory is unchanged. This module's own ``workdir`` (it overrides the one in
``tests/conftest.py``) holds the table's input files.

Known bugs outside ``robot.py`` are ``xfail(strict=True)`` with the fix in the reason.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest

from _cases import snapshot
from _urdfs import deep_xml, joint, link, mesh_visual, one_link, robot
from arm3dof.cli import main

PY = sys.executable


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
         "tuned for the thesis's arm"),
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


def test_usage_error_through_the_real_entry_point(tmp_path):
    """The installed entry point (``python -m arm3dof``) behaves like ``main``."""
    proc = subprocess.run([PY, "-m", "arm3dof", "run", "stepp"], cwd=tmp_path,
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 3
    assert proc.stderr.strip().splitlines() == [
        "arm3dof: error: unknown scenario 'stepp'. Did you mean 'step'? Valid scenarios: "
        "disturbance, excite, lag, openloop, ramp, setpoint, sine, step"]
    assert list(tmp_path.iterdir()) == []


def test_a_backend_setting_matplotlib_refuses_does_not_stop_a_command(tmp_path):
    """``MPLBACKEND`` names a matplotlib backend; arm3dof draws on Agg canvases directly, so a
    value matplotlib refuses at import (a traceback before) changes nothing."""
    env = {**os.environ, "MPLBACKEND": "nonsense"}
    proc = subprocess.run([PY, "-m", "arm3dof", "tune", "pid", "--swarm", "4", "--iters", "2",
                           "--plots", "--out", str(tmp_path / "t")], cwd=tmp_path, env=env,
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert (tmp_path / "t" / "convergence.png").stat().st_size > 0
