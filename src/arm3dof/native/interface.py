"""The declared interface between Python and the generated closed loop.

The C loop (``loop.c``) takes one pointer to a problem struct. Its fields are described
once, here (:data:`PROBLEM`); from that one description come both the C declaration that
is emitted into the generated source (:meth:`StructSpec.c_declaration`) and the
:class:`ctypes.Structure` Python fills (:meth:`StructSpec.ctypes_type`), so the two sides
cannot drift apart: a change of a field changes the generated source and with it the cache
key (:mod:`arm3dof.native.build`), and a loaded library reports ``sizeof`` of its struct
(``a3_problem_size()``), which is checked before any call.

The work arrays of one group of runs are described the same way (:data:`WORK`): one list
of (name, values per lane) gives both the size a thread allocates (``a3_work_size``) and the
carving of that buffer into arrays (``a3_work_carve``).

:class:`StructSpec` is not tied to the closed loop: a law exported alone (without the
plant) declares its own struct of inputs and outputs with it and gets the same C and
ctypes pair.
"""

from __future__ import annotations

import ctypes
from dataclasses import dataclass, field
from typing import Any

__all__ = ["LANES", "PROBLEM", "WORK", "StructSpec", "WorkSpec", "declarations"]

#: Runs evaluated together, one lane each: the generated C's ``A3_LANES`` (:mod:`.simd`)
#: and the lane layout Python fills and reads. The plant step is a long chain of dependent
#: operations (ABA's passes over the joints), bound by latency more than by arithmetic: 8
#: lanes (one AVX-512 register, or two AVX2 ones) give the processor two independent
#: chains where 4 gave one, 8-15 % less time per run on Panda's step than 4 lanes (16 were
#: slower again: registers spill). A run computes the same bits in any lane of any width.
LANES = 8

#: field kinds: (ctypes type, C type)
_KINDS: dict[str, tuple[Any, str]] = {
    "int": (ctypes.c_int, "int"),
    "double": (ctypes.c_double, "double"),
    "in": (ctypes.POINTER(ctypes.c_double), "const double*"),
    "out": (ctypes.POINTER(ctypes.c_double), "double*"),
    "in_int": (ctypes.POINTER(ctypes.c_int), "const int*"),
    "out_int": (ctypes.POINTER(ctypes.c_int), "int*"),
}


@dataclass(frozen=True)
class StructSpec:
    """A C struct described once: ``fields`` are ``(name, kind, doc)``, ``kind`` one of
    ``int``, ``double``, ``in``/``out`` (arrays of doubles read/written), ``in_int``/
    ``out_int`` (arrays of ints)."""

    name: str
    fields: tuple[tuple[str, str, str], ...]
    _type: list[Any] = field(default_factory=list, compare=False, repr=False)

    def __post_init__(self) -> None:
        for name, kind, _ in self.fields:
            if kind not in _KINDS or not name.isidentifier():
                raise ValueError(f"{self.name}.{name}: kind {kind!r} is not one of "
                                 f"{', '.join(_KINDS)}")

    def c_declaration(self) -> str:
        """``typedef struct { ... } name;``, one field a line with its doc as a comment."""
        lines = ["typedef struct {"]
        lines += [f"  {_KINDS[kind][1]} {name}; /* {doc} */" for name, kind, doc in self.fields]
        lines.append(f"}} {self.name};")
        return "\n".join(lines) + "\n"

    def ctypes_type(self) -> type[ctypes.Structure]:
        """The matching :class:`ctypes.Structure` (made once)."""
        if not self._type:
            self._type.append(type(self.name, (ctypes.Structure,), {
                "_fields_": [(name, _KINDS[kind][0]) for name, kind, _ in self.fields]}))
        return self._type[0]  # type: ignore[no-any-return]

    def names(self) -> tuple[str, ...]:
        return tuple(name for name, _, _ in self.fields)


#: The closed loop's problem (``a3_loop(const A3Problem*)``); arrays C-ordered float64.
PROBLEM = StructSpec("A3Problem", (
    ("B", "int", "runs"),
    ("n", "int", "joints"),
    ("T", "int", "samples (control periods + 1)"),
    ("substeps", "int", "RK4 steps per control period"),
    ("m", "int", "law state values per run"),
    ("G", "int", "gain values per run"),
    ("P", "int", "plant inertial parameters per run"),
    ("h", "double", "control period [s]"),
    ("eps", "double", "the law's boundary layer"),
    ("max_speed", "double", "divergence bound [rad/s]"),
    ("w", "double", "J's torque weight"),
    ("t", "in", "sample times (T)"),
    ("q_ref", "in", "reference (T, n)"),
    ("v_ref", "in", "reference speed (T, n)"),
    ("a_ref", "in", "reference acceleration (T, n)"),
    ("tau_d", "in", "held disturbance (T, n) or (T, B, n), or NULL"),
    ("taud_rows", "int", "1 when tau_d is (T, B, n)"),
    ("q0", "in", "initial positions (B, n)"),
    ("v0", "in", "initial speeds (B, n)"),
    ("st0", "in", "the law's initial state (B, m)"),
    ("gains", "in", "gains (B, G)"),
    ("pp", "in", "plant parameters (1 or B, P)"),
    ("pp_stride", "int", "0: one row for all runs, else P"),
    ("fv", "in", "viscous friction (1 or B, n)"),
    ("fs", "in", "Coulomb friction (1 or B, n)"),
    ("f_stride", "int", "0: one row for all runs, else n"),
    ("wrap", "in_int", "wrapped joints (n)"),
    ("q_out", "out", "positions (B, T, n), or NULL for cost only"),
    ("v_out", "out", "speeds (B, T, n), or NULL"),
    ("u_out", "out", "torques (B, T, n), or NULL"),
    ("s_out", "out", "sliding variable (B, T, n), or NULL"),
    ("cost", "out", "J of each run (B), or NULL for the full record"),
    ("diverged_k", "out_int", "sample of divergence, T if none (B)"),
    ("threads", "int", "threads to use"),
))


@dataclass(frozen=True)
class WorkSpec:
    """A thread's work buffer: ``arrays`` are ``(name, values per lane)``, the count a C
    expression of the problem ``p``; every array holds ``count × A3_LANES`` doubles."""

    name: str
    problem: str
    arrays: tuple[tuple[str, str], ...]

    def c_declaration(self) -> str:
        """The struct of pointers, ``a3_work_size(p)`` (doubles) and ``a3_work_carve``."""
        ptrs = ", ".join(f"*{name}" for name, _ in self.arrays)
        sizes = " + ".join(f"(size_t)({count})" for _, count in self.arrays)
        carve = "\n".join(f"  w->{name} = buf; buf += (size_t)A3_LANES * (size_t)({count});"
                          for name, count in self.arrays)
        return (f"typedef struct {{ double {ptrs}; }} {self.name};\n"
                f"static size_t a3_work_size(const {self.problem}* p) {{\n"
                f"  return (size_t)A3_LANES * ({sizes});\n}}\n"
                f"static void a3_work_carve({self.name}* w, double* buf, "
                f"const {self.problem}* p) {{\n  (void)p;\n{carve}\n}}\n")


#: The work arrays of one group of ``A3_LANES`` runs (lane-interleaved).
WORK = WorkSpec("A3Work", PROBLEM.name, (
    ("q", "p->n"), ("v", "p->n"), ("st", "p->m"), ("st2", "p->m"), ("u", "p->n"),
    ("s", "p->n"), ("uh", "p->n"), ("qn", "p->n"), ("vn", "p->n"), ("qr", "p->n"),
    ("vr", "p->n"), ("ar", "p->n"), ("gains", "p->G"), ("pp", "p->P"), ("fv", "p->n"),
    ("fs", "p->n"), ("cfg", "2"), ("dt", "1"), ("trig", "2 * p->n"),
    ("useq", "p->cost ? (size_t)p->T * (size_t)p->n : 0"),
    ("eabs", "p->cost ? (size_t)p->T : 0"),
))


def declarations() -> str:
    """The C the driver needs from the description: the problem struct and the work
    buffer (``A3_LANES`` must be defined first)."""
    return PROBLEM.c_declaration() + WORK.c_declaration()
