"""Torque limits: saturation to the last sample, anti-windup, and the time at the limit."""

from __future__ import annotations

import numpy as np
import pytest

from arm3dof import PID, STSMC, Dynamics, Friction, Step, load_gains, load_robot, simulate
from arm3dof.analysis.metrics import run_metrics, saturated_time

ARM = load_robot("arm3dof")
DYN = Dynamics(ARM)
# joint 2 needs about 30 N·m against gravity; joints 1 and 3 saturate at first. (With 8 N·m
# on joint 1, STSMC's thesis gains diverge at 0.34 s: the vertical-pose inertia dip.)
LIMIT = np.array([15.0, 70.0, 40.0])


def run(cls, gains, **kw):
    ctrl = cls(DYN, gains, torque_limit=LIMIT, **kw)
    return simulate(DYN, ctrl, Step([6.0, 2.0, 3.0]), np.array([5.0, 1.0, 1.0]),
                    friction=Friction(), joint_names=tuple(ARM.joint_names))


@pytest.mark.parametrize("cls", [PID, STSMC])
def test_saturation_is_respected_to_the_last_sample(cls):
    res = run(cls, load_gains("thesis", cls.name))
    assert np.all(np.abs(res.u) <= LIMIT + 1e-12)
    assert np.any(np.isclose(np.abs(res.u[0]), LIMIT), axis=0).any()


def test_anti_windup_reduces_the_overshoot_after_saturation():
    gains = {"kp": 40.0, "ki": 30.0, "kd": 6.0}  # a strong integral that winds up
    with_aw = run(PID, gains)
    without = run(PID, gains, anti_windup=False)
    over_with = run_metrics(with_aw).step[0].overshoot
    over_without = run_metrics(without).step[0].overshoot
    assert over_with < over_without, (over_with, over_without)
    assert np.all(np.abs(with_aw.u) <= LIMIT + 1e-12)


def test_time_at_the_limit_is_counted_per_joint():
    res = run(PID, load_gains("thesis", "pid"))
    t_at = saturated_time(res)[0]
    at = np.abs(res.u[0, :-1]) >= LIMIT * (1 - 1e-12)
    np.testing.assert_allclose(t_at, at.sum(axis=0) * res.h)
    assert t_at[0] > 0  # joint 1's step needs more than 15 N·m at first
    assert run_metrics(res).saturated == tuple(t_at)
    unlimited = simulate(DYN, PID(DYN, load_gains("thesis", "pid")), Step([6.0, 2.0, 3.0]),
                         np.array([5.0, 1.0, 1.0]))
    assert np.all(saturated_time(unlimited) == 0)
