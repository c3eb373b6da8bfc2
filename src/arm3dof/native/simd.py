"""C for a CasADi ``SX`` function on several runs at once: one lane per run.

CasADi's own C evaluates a function on one point. The closed loop runs batches of runs that
share the function, so here every work value is ``LANES`` doubles (one per run) and every
instruction a loop over the lanes, which the compiler turns into vector instructions (8
doubles: one AVX-512 instruction, or two AVX2 ones). The instructions are CasADi's own
(``Function.instruction_*``), in CasADi's order, each lane computing exactly what CasADi's
scalar C computes for that run (the same IEEE operations, no contraction), so a run gives the
same bits in any lane of any group.

Layout: input ``i`` is ``arg[i]``, its nonzero ``k`` of lane ``l`` at ``arg[i][k * LANES +
l]``; outputs likewise in ``res``. A NULL input reads as zeros, a NULL output is skipped.
"""

from __future__ import annotations

import math
import re

import casadi as ca

from .interface import LANES  # the runs evaluated together (declared with the struct)

__all__ = ["LANES", "emit", "trig_of_q"]

#: vector arithmetic (GCC/Clang vector extensions: one instruction per lane group)
_ARITH = {ca.OP_ADD: "{a}+{b}", ca.OP_SUB: "{a}-{b}", ca.OP_MUL: "{a}*{b}",
          ca.OP_DIV: "{a}/{b}", ca.OP_NEG: "-{a}", ca.OP_ASSIGN: "{a}", ca.OP_SQ: "{a}*{a}",
          ca.OP_TWICE: "2.*{a}", ca.OP_INV: "1./{a}"}
#: lane by lane: ``C expression of x (and y)`` (scalar libm and comparisons)
_LANEWISE = {ca.OP_POW: "pow(x,y)", ca.OP_CONSTPOW: "pow(x,y)", ca.OP_FMIN: "fmin(x,y)",
             ca.OP_FMAX: "fmax(x,y)", ca.OP_ATAN2: "atan2(x,y)", ca.OP_FMOD: "fmod(x,y)",
             ca.OP_COPYSIGN: "copysign(x,y)", ca.OP_HYPOT: "hypot(x,y)",
             ca.OP_LT: "(double)(x<y)", ca.OP_LE: "(double)(x<=y)", ca.OP_EQ: "(double)(x==y)",
             ca.OP_NE: "(double)(x!=y)", ca.OP_AND: "(double)(x&&y)",
             ca.OP_OR: "(double)(x||y)", ca.OP_IF_ELSE_ZERO: "(x?y:0.)",
             ca.OP_FABS: "fabs(x)", ca.OP_SQRT: "sqrt(x)", ca.OP_SIN: "sin(x)",
             ca.OP_COS: "cos(x)", ca.OP_TAN: "tan(x)", ca.OP_EXP: "exp(x)",
             ca.OP_LOG: "log(x)", ca.OP_TANH: "tanh(x)", ca.OP_SINH: "sinh(x)",
             ca.OP_COSH: "cosh(x)", ca.OP_ASIN: "asin(x)", ca.OP_ACOS: "acos(x)",
             ca.OP_ATAN: "atan(x)", ca.OP_FLOOR: "floor(x)", ca.OP_CEIL: "ceil(x)",
             ca.OP_NOT: "(double)(!x)", ca.OP_ERF: "erf(x)", ca.OP_LOG1P: "log1p(x)",
             ca.OP_EXPM1: "expm1(x)", ca.OP_SIGN: "(x<0.?-1.:(x>0.?1.:x))"}
#: the operations a position's sine and cosine are (shared between functions: :func:`emit`)
_TRIG = {ca.OP_SIN: 0, ca.OP_COS: 1}
_BINARY_OPS = {ca.OP_ADD, ca.OP_SUB, ca.OP_MUL, ca.OP_DIV, ca.OP_POW, ca.OP_CONSTPOW,
               ca.OP_FMIN, ca.OP_FMAX, ca.OP_ATAN2, ca.OP_FMOD, ca.OP_COPYSIGN, ca.OP_HYPOT,
               ca.OP_LT, ca.OP_LE, ca.OP_EQ, ca.OP_NE, ca.OP_AND, ca.OP_OR,
               ca.OP_IF_ELSE_ZERO}


#: operations glibc's vector math library (libmvec, AVX2) computes 4 lanes at once; with
#: ``A3_MVEC`` defined the helpers call it on each quarter of lanes in turn (at most 4 ulp
#: from libm's scalar result; the same 4-lane function whatever ``LANES``, so the same bits)
_MVEC = {ca.OP_SIN: "_ZGVdN4v_sin", ca.OP_COS: "_ZGVdN4v_cos", ca.OP_TANH: "_ZGVdN4v_tanh",
         ca.OP_EXP: "_ZGVdN4v_exp"}


def prelude() -> str:
    """The vector type and one lane-by-lane helper per operation (once per file)."""
    lines = [f"typedef double a3v __attribute__((vector_size({8 * LANES})));",
             "typedef double a3q __attribute__((vector_size(32)));",
             f"#if defined(A3_MVEC) && (!defined(__AVX2__) || {LANES} % 4 != 0)",
             "#undef A3_MVEC", "#endif", "#ifdef A3_MVEC",
             *(f"extern a3q {fn}(a3q);" for fn in _MVEC.values()), "#endif"]
    for op, expr in _LANEWISE.items():
        args = "a3v a, a3v b" if op in _BINARY_OPS else "a3v a"
        lanes = (f"a3v r; int l; for (l = 0; l < {LANES}; ++l) r[l] = {_lanewise_body(expr)}; "
                 "return r;")
        head = f"static inline a3v a3_op{op}({args}) {{"
        if op in _MVEC:
            quads = ("a3v r; int h; for (h = 0; h < " + str(LANES) + "; h += 4) { a3q x; "
                     "__builtin_memcpy(&x, (double*)&a + h, sizeof x); x = " + _MVEC[op]
                     + "(x); __builtin_memcpy((double*)&r + h, &x, sizeof x); } return r;")
            lines += [head, "#ifdef A3_MVEC", f"  {quads}", "#else",
                      f"  {lanes}", "#endif", "}"]
        else:
            lines.append(f"{head} {lanes} }}")
    return "\n".join(lines) + "\n"


def _lanewise_body(expr: str) -> str:
    """``expr`` with x, y as the lanes of a, b (whole-word replacement)."""
    return re.sub(r"\by\b", "b[l]", re.sub(r"\bx\b", "a[l]", expr))


def _number(x: float) -> str:
    if math.isnan(x):
        return "NAN"
    if math.isinf(x):
        return "INFINITY" if x > 0 else "-INFINITY"
    return repr(float(x))


def trig_of_q(f: ca.Function) -> frozenset[tuple[int, int]]:
    """The ``(joint, 0 for sin | 1 for cos)`` that ``f`` takes of its first input's entries
    directly (its positions ``q``; what :func:`emit` can share between two functions)."""
    found: set[tuple[int, int]] = set()
    qslot: dict[int, int] = {}
    for k in range(f.n_instructions()):
        op = f.instruction_id(k)
        i, o = f.instruction_input(k), f.instruction_output(k)
        if op in _TRIG and i[0] in qslot:
            found.add((qslot[i[0]], _TRIG[op]))
        if op != ca.OP_OUTPUT:
            qslot.pop(o[0], None)
            if op == ca.OP_INPUT and i[0] == 0:
                qslot[o[0]] = i[1]
    return frozenset(found)


def emit(f: ca.Function, name: str, trig_out: int | None = None,
         trig_in: int | None = None,
         shared: frozenset[tuple[int, int]] = frozenset()) -> str:
    """The C of ``static void name(const double** arg, double** res)``: ``f`` on
    :data:`LANES` runs at once (module docstring); :func:`prelude` must come first.

    The sine and cosine of a position (:func:`trig_of_q`) can be shared between two
    functions of the same ``q``: with ``trig_out``, each one ``f`` computes is also stored in
    ``res[trig_out]`` (when not NULL) at ``(2 joint + 0|1) * LANES``; with ``trig_in``, those
    of ``shared`` are read from ``arg[trig_in]`` when it is not NULL (else computed). The
    value read is the value stored (the same operation on the same lanes), so the bits
    are those of computing it again.

    Raises:
        NotImplementedError: ``f`` has an operation this emitter does not know (it names it).
    """
    if not f.is_a("SXFunction"):
        raise NotImplementedError(f"{f.name()} is not an SX function")
    size = max(1, f.sz_w())
    lines = [f"static void {name}(const double** arg, double** res) {{",
             "  " + " ".join(f"a3v w{j};" for j in range(size)), "  int l;"]
    qslot: dict[int, int] = {}  # work slots holding a position q[j] as it was read
    for k in range(f.n_instructions()):
        op = f.instruction_id(k)
        i, o = f.instruction_input(k), f.instruction_output(k)
        pair = (qslot[i[0]], _TRIG[op]) if op in _TRIG and i[0] in qslot else None
        if op != ca.OP_OUTPUT:
            qslot.pop(o[0], None)
            if op == ca.OP_INPUT and i[0] == 0:
                qslot[o[0]] = i[1]
        if pair is not None and trig_in is not None and pair in shared:
            src, at = f"arg[{trig_in}]", (2 * pair[0] + pair[1]) * LANES
            lines.append(f"  if ({src}) {{ for (l = 0; l < {LANES}; ++l) w{o[0]}[l] = "
                         f"{src}[{at} + l]; }} else {{ w{o[0]} = a3_op{op}(w{i[0]}); }}")
            continue
        if pair is not None and trig_out is not None:
            dst, at = f"res[{trig_out}]", (2 * pair[0] + pair[1]) * LANES
            lines.append(f"  w{o[0]} = a3_op{op}(w{i[0]});")
            lines.append(f"  if ({dst}) {{ for (l = 0; l < {LANES}; ++l) {dst}[{at} + l] = "
                         f"w{o[0]}[l]; }}")
            continue
        if op == ca.OP_INPUT:
            src, at = f"arg[{i[0]}]", i[1] * LANES
            lines.append(f"  if ({src}) {{ for (l = 0; l < {LANES}; ++l) w{o[0]}[l] = "
                         f"{src}[{at} + l]; }} else {{ w{o[0]} = (a3v){{0}}; }}")
        elif op == ca.OP_OUTPUT:
            dst, at = f"res[{o[0]}]", o[1] * LANES
            lines.append(f"  if ({dst}) {{ for (l = 0; l < {LANES}; ++l) {dst}[{at} + l] = "
                         f"w{i[0]}[l]; }}")
        elif op == ca.OP_CONST:
            c = _number(f.instruction_constant(k))
            lines.append(f"  w{o[0]} = (a3v){{{', '.join([c] * LANES)}}};")
        elif op in _ARITH:
            a = f"w{i[0]}"
            b = f"w{i[1]}" if op in _BINARY_OPS else ""
            lines.append(f"  w{o[0]} = {_ARITH[op].format(a=a, b=b)};")
        elif op in _LANEWISE:
            args = f"w{i[0]}, w{i[1]}" if op in _BINARY_OPS else f"w{i[0]}"
            lines.append(f"  w{o[0]} = a3_op{op}({args});")
        else:
            names = [n for n in dir(ca) if n.startswith("OP_") and getattr(ca, n) == op]
            raise NotImplementedError(f"{f.name()}: operation {names[0] if names else op} "
                                      "is not emitted")
    lines.append("}")
    return "\n".join(lines) + "\n"
