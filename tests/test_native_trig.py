"""The plant step's first RK4 stage reads the law's sines and cosines of the positions
instead of computing them again: the law stores each it takes, the plant step reads only
those it also takes (and computes them when the pointer is NULL: the period's later
substeps, a law called alone)."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from _native import arm, make
from arm3dof.native import codegen, loop
from arm3dof.native.simd import emit, trig_of_q


@pytest.mark.parametrize(("robot", "law"), [("arm3dof", "stsmc"), ("panda", "stsmc"),
                                            ("ur5", "pid")])
def test_the_step_reads_what_the_law_stores(robot, law):
    a = arm(robot)
    ctrl = make(law, a)
    ctrl.reset(a.rs.scenario.h, None)
    cm = a.dyn.model
    pc = loop._params([cm])
    code = codegen.generate(ctrl, loop._structure(cm), pc_const=pc[0],
                            pp_const=np.where(pc[0] == 0.0, 0.0, np.nan))
    stored = code.law.count(f"if (res[{codegen.TRIG_OUT}])")
    read = code.plant.count(f"if (arg[{codegen.TRIG_IN}])")
    assert stored > 0 and 0 < read <= stored


def test_pairs_are_sines_and_cosines_of_the_first_input_only():
    q, x = ca.SX.sym("q", 3), ca.SX.sym("x", 2)
    f = ca.Function("f", [q, x], [ca.sin(q[0]) + ca.cos(q[2]) + ca.sin(x[0])
                                  + ca.sin(q[1] + 1.0)])
    assert trig_of_q(f) == {(0, 0), (2, 1)}
    text = emit(f, "f", trig_in=2, shared=frozenset({(0, 0)}))
    assert text.count("if (arg[2])") == 1
    assert "arg[2][0 + l]" in text  # sin q0, at (2 * 0 + 0) * LANES
