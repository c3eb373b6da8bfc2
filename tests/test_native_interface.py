"""The declared interface of the native loop: one description, C and ctypes from it.

The problem struct's C declaration and its :class:`ctypes.Structure` come from the same
fields; a compiled library reports the size of the struct it reads; ``a3_loop`` has its
argument types; the work buffer's size and carving agree (compiled and run as C); the law's
C is a translation unit of its own (what an export without the plant needs).
"""

from __future__ import annotations

import ctypes
import re
import subprocess

import pytest

from arm3dof import load_robot, load_scenario
from arm3dof.controllers import get_controller
from arm3dof.controllers.gains import resolve_gains
from arm3dof.model.dynamics import Dynamics
from arm3dof.native import build, loop
from arm3dof.native.build import compiler
from arm3dof.native.codegen import generate
from arm3dof.native.interface import PROBLEM, WORK, StructSpec, declarations
from arm3dof.scenarios import resolve_scenario
from arm3dof.simulate import simulate

pytestmark = pytest.mark.skipif(compiler() is None, reason="no C compiler here")


def test_c_declaration_and_ctypes_come_from_the_same_fields():
    decl = PROBLEM.c_declaration()
    c_names = re.findall(r"^\s+[\w ]+\*?\s(\w+);", decl, flags=re.M)
    assert tuple(c_names) == PROBLEM.names()
    ct = PROBLEM.ctypes_type()
    assert tuple(name for name, _ in ct._fields_) == PROBLEM.names()
    for (name, kind, _), (_, ctype) in zip(PROBLEM.fields, ct._fields_, strict=True):
        assert (kind == "double") == (ctype is ctypes.c_double), name
        assert (kind == "int") == (ctype is ctypes.c_int), name
    with pytest.raises(ValueError, match="kind"):
        StructSpec("Bad", (("x", "float", ""),))


def test_a_built_library_reads_this_struct_with_declared_argtypes(tmp_path, monkeypatch):
    monkeypatch.setenv("ARM3DOF_CACHE", str(tmp_path))
    monkeypatch.setattr(loop, "BUILDS", build.Builds())
    robot = load_robot("arm3dof")
    rs = resolve_scenario(robot, load_scenario("step"))
    dyn = Dynamics(robot)
    cls = get_controller("pid")
    ctrl = cls(dyn, resolve_gains(cls, robot, rs.q0, None, h=0.01))
    simulate(dyn, ctrl, rs.scenario.reference, rs.q0, duration=0.05, backend="native")
    (lib,) = loop.BUILDS._libs.values()
    assert lib.a3_problem_size() == ctypes.sizeof(PROBLEM.ctypes_type())
    assert lib.a3_loop.argtypes == [ctypes.POINTER(PROBLEM.ctypes_type())]
    assert lib.a3_loop.restype is ctypes.c_int
    with pytest.raises(ctypes.ArgumentError):  # no positional arguments slip through
        lib.a3_loop(3, 4)


@pytest.mark.parametrize("cost", [0, 1])
def test_work_buffer_size_and_carving_agree(tmp_path, cost):
    """Carved arrays are consecutive, each ``count × A3_LANES`` doubles, and the last ends
    exactly at ``a3_work_size``."""
    names = [name for name, _ in WORK.arrays]
    checks = "\n".join(
        f'  if (w.{b} != w.{a} + 4 * (size_t)({dict(WORK.arrays)[a]})) return 1;'
        for a, b in zip(names, names[1:], strict=False))
    last, count = WORK.arrays[-1]
    src = f"""#include <stdlib.h>
#include <stdio.h>
#define A3_LANES 4
{declarations()}
int main(void) {{
  double c;
  A3Problem pr = {{0}};
  A3Problem* p = &pr;
  pr.n = 3; pr.m = 2; pr.G = 6; pr.P = 30; pr.T = 11; pr.cost = {'&c' if cost else 'NULL'};
  double* buf = malloc(sizeof(double) * a3_work_size(p));
  A3Work w;
  a3_work_carve(&w, buf, p);
  if (w.{names[0]} != buf) return 1;
{checks}
  if (w.{last} + 4 * (size_t)({count}) != buf + a3_work_size(p)) return 2;
  printf("%zu", a3_work_size(p));
  return 0;
}}
"""
    (tmp_path / "w.c").write_text(src)
    cc = compiler()
    assert cc is not None
    subprocess.run([cc, "-o", str(tmp_path / "w"), str(tmp_path / "w.c")], check=True)
    out = subprocess.run([str(tmp_path / "w")], capture_output=True, text=True)
    assert out.returncode == 0
    n, m, g, p, t = 3, 2, 6, 30, 11
    assert int(out.stdout) == 4 * (14 * n + 2 * m + g + p + 3 + cost * t * (n + 1))


def test_the_law_compiles_alone_without_the_plant(tmp_path):
    robot = load_robot("arm3dof")
    rs = resolve_scenario(robot, load_scenario("step"))
    dyn = Dynamics(robot)
    cls = get_controller("stsmc")
    ctrl = cls(dyn, resolve_gains(cls, robot, rs.q0, None, h=0.01))
    ctrl.reset(0.01, None)
    code = generate(ctrl, loop._structure(dyn.model), pc_const=loop._params([dyn.model])[0])
    assert code.law in code.source and code.plant in code.source
    assert "a3_rk4" not in code.law and "a3_ctrl" not in code.plant
    assert PROBLEM.c_declaration() in code.source
    unit = tmp_path / "law.c"
    unit.write_text(code.header + code.law + "void (*a3_export)(const double**, double**) = "
                    "a3_ctrl;\n")
    cc = compiler()
    assert cc is not None
    subprocess.run([cc, "-c", "-O0", "-w", "-o", str(tmp_path / "law.o"), str(unit)],
                   check=True)
    assert (tmp_path / "law.o").stat().st_size > 0
