"""The model cross-check behind ``arm3dof check`` (arm3dof.model.checks)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from arm3dof.model import checks
from arm3dof.model.checks import CheckItem, CheckReport, cross_check
from arm3dof.model.dynamics import Dynamics
from arm3dof.robots import load_robot

ANALYTIC_ITEMS = [
    "M == analytic",
    "C == analytic",
    "C v == analytic",
    "G == analytic",
    "ABA == analytic",
    "tool position == DH",
    "tool rotation == DH",
]
STRUCTURAL_ITEMS = [
    "M symmetric",
    "M: CRBA == RNEA",
    "M positive definite",
    "Mdot - 2C skew",
    "C(q,v)w polarisation",
]


@pytest.fixture(scope="module")
def arm_report() -> CheckReport:
    return cross_check(load_robot("arm3dof"), n_states=1000, seed=0)


def test_thesis_arms_pass(thesis_arm):
    """Both bundled URDFs pass every check on 1000 states, with errors near rounding."""
    report = cross_check(thesis_arm.robot, n_states=1000, seed=0)
    assert report.passed, report.format_table()
    assert [it.name for it in report.items] == ANALYTIC_ITEMS + STRUCTURAL_ITEMS
    assert report.analytic_model == ("point_mass" if thesis_arm.robot.name == "arm3dof" else "rods")
    assert report.n_states == 1000 and report.n_singular == 0
    for it in report.items:
        if it.relation == "<=":
            assert 0.0 <= it.value <= it.tolerance, it
    assert report.item("M == analytic").value < 1e-13
    assert report.closed_form in report.format_table() and report.closed_form
    assert report.item("Mdot - 2C skew").value < 1e-9
    assert 1.0 <= report.cond_min <= report.cond_median <= report.cond_max < 1e6


@pytest.mark.parametrize("name", ["ur5", "kinova"])
def test_robot_without_closed_form(name):
    """Other robots get the structural checks only; Kinova has continuous joints (nq != nv)."""
    robot = load_robot(name)
    report = cross_check(robot, n_states=200, seed=1)
    assert report.passed, report.format_table()
    assert report.analytic_model is None
    assert [it.name for it in report.items] == STRUCTURAL_ITEMS


def test_reduced_thesis_arm_gets_the_structural_checks():
    """A thesis arm with a joint locked is another model: no closed form (its preset does not
    match a reduced model; the closed forms were once applied to it and crashed)."""
    report = cross_check(load_robot("arm3dof", lock_joints=["joint3"]), n_states=50)
    assert report.passed, report.format_table()
    assert report.analytic_model is None and report.closed_form == ""
    assert [it.name for it in report.items] == STRUCTURAL_ITEMS
    assert "analytic model: none (structural checks only)" in report.format_table()


def test_mismatched_model_fails():
    """The rod URDF checked against the point-mass closed forms fails the analytic checks."""
    rods_as_point_mass = dataclasses.replace(load_robot("arm3dof-rods"), name="arm3dof")
    report = cross_check(rods_as_point_mass, n_states=100)
    assert not report.passed
    failed = {it.name for it in report.failed}
    assert {"M == analytic", "C == analytic", "C v == analytic", "G == analytic"} <= failed
    assert not failed & set(STRUCTURAL_ITEMS)  # the rod model itself is consistent
    assert report.item("M == analytic").value > 0.1
    table = report.format_table()
    assert "FAIL" in table and "result: FAIL" in table


def test_wrong_coriolis_matrix_fails_the_identities(monkeypatch):
    """A Coriolis matrix off by a symmetric term breaks the skew and polarisation checks
    (Ṁ comes from finite differences, so the skew check is not a tautology)."""
    original = Dynamics.coriolis_matrix

    def perturbed(self, q, v):
        c = original(self, q, v)
        return c + 1e-4 * np.eye(self.nv)

    monkeypatch.setattr(Dynamics, "coriolis_matrix", perturbed)
    report = cross_check(load_robot("ur5"), n_states=50)
    failed = {it.name for it in report.failed}
    assert failed == {"Mdot - 2C skew", "C(q,v)w polarisation"}


def test_singular_pose_is_noted_not_failed():
    """The point-mass arm standing vertical has a singular M: counted, left out, not failed."""
    vertical = np.array([[0.4, np.pi / 2, 0.0], [-1.0, -np.pi / 2, 0.0]])
    report = cross_check(load_robot("arm3dof"), n_states=100, extra_q=vertical)
    assert report.passed, report.format_table()
    assert report.n_states == 102 and report.n_singular == 2
    assert report.cond_max > 1e20
    assert "2 numerically singular" in report.item("ABA == analytic").note
    assert "2 numerically singular" in report.item("M positive definite").note
    assert "2 of 102 states" in report.format_table()


def test_only_singular_states_fail(monkeypatch):
    """When every state is singular nothing was verified: positive definiteness and ABA fail."""
    original = checks._sample_states

    def vertical_only(robot, n, seed, v_max):
        q, v, w, tau = original(robot, n, seed, v_max)
        q[:, 1:] = [np.pi / 2, 0.0]
        return q, v, w, tau

    monkeypatch.setattr(checks, "_sample_states", vertical_only)
    report = cross_check(load_robot("arm3dof"), n_states=20)
    assert report.n_singular == 20
    assert {it.name for it in report.failed} == {"ABA == analytic", "M positive definite"}


def test_random_states_respect_joint_limits():
    """q inside finite limits (Panda), inside ±π where limits are degenerate (double pendulum,
    lower = upper = 0)."""
    panda = load_robot("panda")
    q, v, w, tau = checks._sample_states(panda, 2000, 0, 5.0)
    assert np.all(q >= panda.lower) and np.all(q <= panda.upper)
    assert np.abs(v).max() <= 5.0 and np.abs(w).max() <= 5.0 and np.abs(tau).max() <= 20.0
    pendulum = load_robot("double_pendulum")
    q, *_ = checks._sample_states(pendulum, 2000, 0, 5.0)
    assert np.abs(q).max() <= np.pi and np.abs(q).max() > 3.0


def test_seeded_and_deterministic(arm_report):
    """The same seed gives the same report; another seed gives other states."""
    assert cross_check(load_robot("arm3dof"), n_states=1000, seed=0) == arm_report
    other = cross_check(load_robot("arm3dof"), n_states=1000, seed=1)
    assert other.cond_max != arm_report.cond_max


def test_format_table(arm_report):
    table = arm_report.format_table()
    assert table.isascii()
    assert table.startswith("arm3dof: cross-check")
    for it in arm_report.items:
        assert it.name in table
    assert table.count("PASS") == len(arm_report.items) + 1
    assert "cond(M): min" in table and "0 of 1000 states" in table
    assert table.splitlines()[-1] == f"result: PASS ({len(arm_report.items)}/12 checks)"


def test_report_is_frozen_and_typed(arm_report):
    with pytest.raises(dataclasses.FrozenInstanceError):
        arm_report.passed = False  # type: ignore[misc]
    with pytest.raises(dataclasses.FrozenInstanceError):
        arm_report.items[0].value = 1.0  # type: ignore[misc]
    assert isinstance(arm_report.items, tuple)
    assert all(isinstance(it, CheckItem) for it in arm_report.items)
    with pytest.raises(KeyError, match="no check"):
        arm_report.item("nonsense")


def test_nan_never_passes():
    """A NaN measurement is a failure, whichever the relation."""
    assert not checks.error_item("x", float("nan"), 1.0, "").passed
    item = CheckItem("y", float("nan"), 0.0, ">=", False)
    report = CheckReport("r", 1, 0, None, (item,), 1.0, 1.0, 1.0, 0)
    assert not report.passed
    assert not CheckReport("r", 1, 0, None, (), 1.0, 1.0, 1.0, 0).passed


def test_arguments_are_validated():
    robot = load_robot("arm3dof")
    with pytest.raises(ValueError, match="n_states"):
        cross_check(robot, n_states=0)
    with pytest.raises(ValueError, match="v_max"):
        cross_check(robot, v_max=0.0)
    with pytest.raises(ValueError, match="extra_q"):
        cross_check(robot, n_states=2, extra_q=np.zeros((1, 4)))
