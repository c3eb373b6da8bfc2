"""Plain C99 for a CasADi ``SX`` function on one point: the scalar twin of the lane emitter.

:mod:`arm3dof.native.simd` writes the closed loop's law on lanes of runs with GCC vector
extensions; an exported controller runs one arm, so here every work value is one
``double`` and every instruction one C statement, CasADi's instructions in CasADi's order
with the same operations (``x*x`` for a square, ``2.*x`` for a double, ``1./x`` for an
inverse, no contraction when compiled with ``-ffp-contract=off``), so an exported law
computes, operation by operation, what a lane of the native loop computes. Standard C99 and
libm only: the output compiles with ``-std=c99 -pedantic``.

Layout: input ``i`` is ``arg[i]``, its nonzero ``k`` at ``arg[i][k]``; outputs likewise in
``res``. A NULL input reads as zeros, a NULL output is skipped.
"""

from __future__ import annotations

import math

import casadi as ca

__all__ = ["emit_scalar", "number"]

_ARITH = {ca.OP_ADD: "{a}+{b}", ca.OP_SUB: "{a}-{b}", ca.OP_MUL: "{a}*{b}",
          ca.OP_DIV: "{a}/{b}", ca.OP_NEG: "-{a}", ca.OP_ASSIGN: "{a}", ca.OP_SQ: "{a}*{a}",
          ca.OP_TWICE: "2.*{a}", ca.OP_INV: "1./{a}",
          ca.OP_POW: "pow({a},{b})", ca.OP_CONSTPOW: "pow({a},{b})",
          ca.OP_FMIN: "fmin({a},{b})", ca.OP_FMAX: "fmax({a},{b})",
          ca.OP_ATAN2: "atan2({a},{b})", ca.OP_FMOD: "fmod({a},{b})",
          ca.OP_COPYSIGN: "copysign({a},{b})", ca.OP_HYPOT: "hypot({a},{b})",
          ca.OP_LT: "(double)({a}<{b})", ca.OP_LE: "(double)({a}<={b})",
          ca.OP_EQ: "(double)({a}=={b})", ca.OP_NE: "(double)({a}!={b})",
          ca.OP_AND: "(double)({a}&&{b})", ca.OP_OR: "(double)({a}||{b})",
          ca.OP_IF_ELSE_ZERO: "({a}?{b}:0.)",
          ca.OP_FABS: "fabs({a})", ca.OP_SQRT: "sqrt({a})", ca.OP_SIN: "sin({a})",
          ca.OP_COS: "cos({a})", ca.OP_TAN: "tan({a})", ca.OP_EXP: "exp({a})",
          ca.OP_LOG: "log({a})", ca.OP_TANH: "tanh({a})", ca.OP_SINH: "sinh({a})",
          ca.OP_COSH: "cosh({a})", ca.OP_ASIN: "asin({a})", ca.OP_ACOS: "acos({a})",
          ca.OP_ATAN: "atan({a})", ca.OP_FLOOR: "floor({a})", ca.OP_CEIL: "ceil({a})",
          ca.OP_NOT: "(double)(!{a})", ca.OP_ERF: "erf({a})", ca.OP_LOG1P: "log1p({a})",
          ca.OP_EXPM1: "expm1({a})", ca.OP_SIGN: "({a}<0.?-1.:({a}>0.?1.:{a}))"}


def number(x: float) -> str:
    """``x`` as a C99 double literal that reads back to the same bits."""
    if math.isnan(x):
        return "NAN"
    if math.isinf(x):
        return "INFINITY" if x > 0 else "-INFINITY"
    text = repr(float(x))
    return text if any(c in text for c in ".en") else text + ".0"


def emit_scalar(f: ca.Function, name: str) -> str:
    """The C99 of ``static void name(const double *const *arg, double *const *res)``: ``f``
    on one point (module docstring); needs ``<math.h>``.

    Raises:
        NotImplementedError: ``f`` has an operation this emitter does not know (it names it).
    """
    if not f.is_a("SXFunction"):
        raise NotImplementedError(f"{f.name()} is not an SX function")
    size = max(1, f.sz_w())
    lines = [f"static void {name}(const double *const *arg, double *const *res) {{"]
    decl = [f"w{j}" for j in range(size)]
    for k in range(0, size, 16):
        lines.append("  double " + ", ".join(decl[k:k + 16]) + ";")
    for k in range(f.n_instructions()):
        op = f.instruction_id(k)
        i, o = f.instruction_input(k), f.instruction_output(k)
        if op == ca.OP_INPUT:
            lines.append(f"  w{o[0]} = arg[{i[0]}] ? arg[{i[0]}][{i[1]}] : 0.;")
        elif op == ca.OP_OUTPUT:
            lines.append(f"  if (res[{o[0]}]) res[{o[0]}][{o[1]}] = w{i[0]};")
        elif op == ca.OP_CONST:
            lines.append(f"  w{o[0]} = {number(f.instruction_constant(k))};")
        elif op in _ARITH:
            a = f"w{i[0]}"
            b = f"w{i[1]}" if len(i) > 1 else ""
            lines.append(f"  w{o[0]} = {_ARITH[op].format(a=a, b=b)};")
        else:
            names = [n for n in dir(ca) if n.startswith("OP_") and getattr(ca, n) == op]
            raise NotImplementedError(f"{f.name()}: operation {names[0] if names else op} "
                                      "is not emitted")
    lines.append("}")
    return "\n".join(lines) + "\n"
