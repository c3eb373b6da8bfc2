"""Long joint names (issue 21): the tables the commands print widen for them, and the
messages name joints rather than index them from 1."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from _cli import cli
from _urdfs import joint, link, robot

A, B = "shoulder_pitch_joint_of_arm_01", "elbow_pitch_joint_of_the_arm_2"  # 30 characters


@pytest.fixture(scope="module")
def long_urdf(tmp_path_factory) -> Path:
    assert len(A) == len(B) == 30
    text = robot(link("base"), link("l1"), link("l2"),
                 joint(A, "revolute", "base", "l1", limit='lower="-3" upper="3" '
                       'effort="50" velocity="5"'),
                 joint(B, "revolute", "l1", "l2", limit='lower="-3" upper="3" '
                       'effort="50" velocity="5"'))
    path = tmp_path_factory.mktemp("long") / "long.urdf"
    path.write_text(text)
    return path


def test_the_metrics_and_oscillation_tables_widen_for_long_joint_names(long_urdf, tmp_path):
    code, out, err = cli(["run", "lag", "--urdf", str(long_urdf), "--controller", "smc",
                          "--switching", "sign", "--duration", "4", "--out",
                          str(tmp_path / "r")])
    assert code in (0, 4), err
    assert "steady-state oscillation" in out, out
    osc = out.split("steady-state oscillation", 1)[1].split("\n\n", 1)[0]
    lines = osc.splitlines()[1:]
    head, rule, rows = lines[0], lines[1], [ln for ln in lines[2:] if ln.strip()]
    assert len(rows) == 2
    # every row's joint name sits under the 'joint' heading, the numbers under theirs
    col = head.index("joint")
    for row, name in zip(rows, (A, B), strict=True):
        assert row[col:col + len(name)] == name, (head, row)
        assert _ends(row, col + len(name), 3) == _heading_ends(
            head, ("f [Hz]", "|s| [rad/s]", "|u| [N·m]")), (head, row)
    assert len(rule) == len(head)
    metrics = out.split("steady-state oscillation", 1)[0]
    mlines = [ln for ln in metrics.splitlines() if A in ln or B in ln]
    mhead = next(ln for ln in metrics.splitlines() if ln.startswith("controller"))
    assert len(mlines) == 2
    for ln in mlines:
        name = A if A in ln else B
        assert ln.index(name) == mhead.index("joint")
        assert _ends(ln, ln.index(name) + len(name), 2) == _heading_ends(
            mhead, ("rise [s]", "settle [s]"))


def _ends(row: str, start: int, k: int) -> list[int]:
    """Where the first ``k`` right-aligned cells after ``start`` end."""
    return [start + m.end() for m in re.finditer(r"\S+", row[start:])][:k]


def _heading_ends(head: str, names: tuple[str, ...]) -> list[int]:
    return [head.index(n) + len(n) for n in names]


def test_a_pulse_on_named_joints_is_described_by_name(long_urdf, tmp_path):
    scenario = tmp_path / "pulse.toml"
    scenario.write_text(
        'duration = 0.5\n[initial]\nq = [0.0, 0.0]\n[reference]\nkind = "step"\n'
        'target = [0.1, 0.1]\n[[disturbance.pulse]]\namplitude = 1.0\nstart = 0.1\n'
        'end = 0.2\njoints = [1]\n')
    code, out, err = cli(["run", str(scenario), "--urdf", str(long_urdf), "--controller",
                          "pid", "--out", str(tmp_path / "p")])
    assert code == 0, err
    assert f"pulse at 0.1–0.2 s on joint {B}" in out, out
    assert "on joints [2]" not in out
