"""C for one closed loop: the controller's law and the RK4 plant step, traced through CasADi.

Two functions are generated, for one arm (its kinematic structure; masses and inertias are
inputs) and one controller configuration (class, law, switching, torque limits, anti-windup, wrapped
joints; the gains, the control period and eps are inputs):

* ``a3_ctrl(q, v, st, q_ref, v_ref, a_ref, gains, pc, [h, eps]) -> (u, s, st⁺, [trig])``:
  the law's :meth:`~arm3dof.controllers.base.Controller.control` traced on
  :class:`~arm3dof.native.symbolic_ops.SymbolicOps` (``st`` its internal state, the
  :attr:`~arm3dof.controllers.base.Controller.state_names` one after the other; ``pc`` the
  controller model's inertial parameters); ``trig`` (``res[3]``, NULL: not asked for)
  receives the sines and cosines of ``q`` the law takes (:data:`TRIG_OUT`);
* ``a3_rk4(q, v, u, dt, pp, fv, fs, [trig]) -> (q⁺, v⁺)``: one classic RK4 step of the plant
  (torque held, friction ``(u − fs∘sgn(v)) − fv∘v`` inside every stage, ``sgn`` the sign or
  ``tanh(v/eps)``), in the order of operations of :func:`arm3dof.simulate.simulate`'s NumPy
  path; ``pp`` the plant's inertial parameters; ``trig`` (``arg[7]``, or NULL) the law's
  sines and cosines of the same ``q``, which its first stage reads instead of computing
  them again (:data:`TRIG_IN`: the same values, so the same bits).

Both are written as C by :mod:`arm3dof.native.simd` on several runs at once (one lane per
run); ``loop.c`` (:mod:`arm3dof.native.loop`) drives them over the horizon and the batch.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from ..controllers.base import Controller
from ..model.symbolic import PARAMS_PER_BODY, Structure
from .interface import declarations
from .probe import Probe, check_law, gain_rows, state_rows
from .simd import LANES, emit, prelude, trig_of_q
from .symbolic_ops import SymbolicOps

__all__ = ["MAX_INSTRUCTIONS", "LoopCode", "Probe", "check_law", "control_function", "gain_rows",
           "generate", "plant_function", "state_rows"]

#: Most instructions of a traced function (law or plant step) that are turned into C: about
#: 60 bytes of C each, so the generated file stays under ~100 MB (the compiler's budget and
#: the source bound of :mod:`arm3dof.native.build` come next). The thesis arm's plant step
#: is ~2,100 instructions, Panda's ~8,400.
MAX_INSTRUCTIONS = 1_500_000


@dataclass(frozen=True)
class LoopCode:
    """Generated C and the sizes the driver needs.

    Attributes:
        source: the C text of the closed loop: ``header``, the problem's declarations
            (:mod:`arm3dof.native.interface`), ``law``, the sizes of its inputs and outputs
            (``a3_ctrl_io``, which ``loop.c`` reports) and ``plant``.
        header: the includes, ``A3_LANES`` and the lane helpers (:func:`~.simd.prelude`),
            what ``law`` and ``plant`` each need.
        law: ``a3_ctrl`` alone (C on lanes of runs; its arguments: module docstring, its
            ``res`` four pointers, the fourth NULL or ``(2n) × LANES`` doubles) — with
            ``header``, a translation unit of its own (an exported law without the plant).
        plant: ``a3_rk4`` alone.
        n: joints. states: the law's internal state values per run (``m n``).
        gains: gain values per run (``len(gain_names) n``). params: inertial parameters
        per model (``10 n``). has_surface: whether ``s`` is meaningful.
    """

    source: str
    header: str
    law: str
    plant: str
    n: int
    states: int
    gains: int
    params: int
    has_surface: bool


def _column(x: Any, n: int, what: str) -> Any:
    if x is None:
        return ca.DM.zeros(n, 1)
    x = ca.SX(x) if not isinstance(x, ca.SX) else x
    if x.shape != (n, 1):
        raise ValueError(f"the law's {what} has shape {x.shape}, expected ({n}, 1)")
    return x


def _params_expr(sym: Any, const: np.ndarray | None) -> Any:
    """The parameters the expressions use: the input symbol where ``const`` is NaN (or
    None), elsewhere the constant baked in, which CasADi folds (the thesis arm's point
    masses make its ABA a third as long)."""
    if const is None:
        return sym
    const = np.asarray(const, dtype=float)
    return ca.vertcat(*(sym[i] if np.isnan(c) else ca.SX(float(c)) for i, c in enumerate(const)))


def _control_function(ctrl: Controller, structure: Structure,
                      pc_const: np.ndarray | None) -> ca.Function:
    n = structure.n
    sym = ca.SX.sym
    q, v, qr, vr, ar = (sym(name, n) for name in ("q", "v", "q_ref", "v_ref", "a_ref"))
    names = ctrl.state_names
    st = sym("st", len(names) * n)
    gains = sym("gains", len(ctrl.gain_names) * n)
    pc = sym("pc", PARAMS_PER_BODY * n)
    cfg = sym("cfg", 2)  # the control period h [s] and the boundary layer eps [rad/s]
    g = {name: gains[i * n:(i + 1) * n] for i, name in enumerate(ctrl.gain_names)}
    state = {name: st[i * n:(i + 1) * n] for i, name in enumerate(names)}
    ops = SymbolicOps(structure, _params_expr(pc, pc_const))
    saved = ctrl.h, ctrl.eps
    ctrl.h, ctrl.eps = cfg[0], cfg[1]  # type: ignore[assignment]  # inputs: no rebuild per h
    try:
        u, s, new = ctrl.control(ops, g, state, q, v, qr, vr, ar)
    finally:
        ctrl.h, ctrl.eps = saved
    missing = [k for k in names if k not in new]
    if missing:
        raise ValueError(f"{ctrl.name}.control() did not return the state {missing}")
    st_new = ca.vertcat(*(_column(new[k], n, f"state {k!r}") for k in names)) if names \
        else ca.SX.zeros(0, 1)
    # a law that asks the model for several quantities (the mass matrix, the bias torques)
    # traces their kinematics once each: merging identical nodes (the same operation on the
    # same operands, so the same bits) computes each joint's sin and cos once (Panda's
    # super-twisting law: 12 of each -> 6)
    outs = ca.cse([_column(u, n, "torque"), _column(s, n, "sliding variable"), st_new])
    return ca.Function("a3_ctrl", [q, v, st, qr, vr, ar, gains, pc, cfg], outs)


def _rk4_function(structure: Structure, smooth: bool, eps: float,
                  pp_const: np.ndarray | None) -> ca.Function:
    n = structure.n
    sym = ca.SX.sym
    q, v, u, fv, fs = (sym(name, n) for name in ("q", "v", "u", "fv", "fs"))
    dt = sym("dt")
    pp = sym("pp", PARAMS_PER_BODY * n)
    params = _params_expr(pp, pp_const)

    def acc(qs: Any, vs: Any) -> Any:
        sg = ca.tanh(vs / eps) if smooth else ca.sign(vs)
        return structure.aba(qs, vs, (u - sg * fs) - vs * fv, params)

    c = (0.5 * dt, 0.5 * dt, dt)
    w = (dt / 6, dt / 3, dt / 3, dt / 6)
    kq, kv = v, acc(q, v)
    aq, av = kq * w[0], kv * w[0]
    for ci, wi in zip(c, w[1:], strict=True):
        sq, sv = q + kq * ci, v + kv * ci
        kq, kv = sv, acc(sq, sv)
        aq, av = aq + kq * wi, av + kv * wi
    # the four stages rebuild the same parameter-only subexpressions (a body's mass times
    # its lever, ...): merging identical nodes (same operation on the same operands, so the
    # same bits) drops about a tenth of the step's instructions (Panda: 8,426 -> 7,688)
    q_next, v_next = ca.cse([q + aq, v + av])
    return ca.Function("a3_rk4", [q, v, u, dt, pp, fv, fs], [q_next, v_next])


#: the plant step per (arm structure, friction law, eps, baked-in parameters), traced once
#: per process: it does not depend on the law (0.15 s of tracing for the thesis arm, 0.4 s
#: for Panda, shared by every law of a sweep or a comparison); its C per set of sines and
#: cosines it reads from the law (:data:`TRIG_IN`)
_PLANTS: dict[tuple[int, bool, float, bytes | None], tuple[Structure, ca.Function,
                                                            dict[frozenset, str]]] = {}
#: ``a3_ctrl``'s extra output and ``a3_rk4``'s extra input: the sines and cosines of the
#: positions the law computes, which the first RK4 stage of the period (at the same
#: positions) reads instead of computing them again (``(2n) × LANES``, :func:`~.simd.emit`)
TRIG_OUT, TRIG_IN = 3, 7


def _plant(structure: Structure, smooth: bool, eps: float,
           pp_const: np.ndarray | None) -> tuple[ca.Function, dict[frozenset, str]]:
    """``a3_rk4`` (:func:`_rk4_function`) and its C texts so far, memoised in this process."""
    fixed = None if pp_const is None else np.asarray(pp_const, dtype=float).tobytes()
    key = (id(structure), bool(smooth), float(eps), fixed)
    hit = _PLANTS.get(key)
    if hit is not None and hit[0] is structure:
        return hit[1], hit[2]
    fr = _rk4_function(structure, smooth, eps, pp_const)
    if fr.n_instructions() > MAX_INSTRUCTIONS:
        raise ValueError(f"the plant step would be {fr.n_instructions():,} instructions; at "
                         f"most {MAX_INSTRUCTIONS:,} are compiled")
    _PLANTS[key] = (structure, fr, {})
    return fr, _PLANTS[key][2]


def _plant_c(structure: Structure, smooth: bool, eps: float, pp_const: np.ndarray | None,
             law_trig: frozenset[tuple[int, int]] = frozenset()) -> str:
    """``a3_rk4``'s C, reading from ``arg[TRIG_IN]`` the sines and cosines of ``law_trig``
    it also takes of the positions (memoised in this process)."""
    fr, texts = _plant(structure, smooth, eps, pp_const)
    shared = law_trig & trig_of_q(fr)
    if shared not in texts:
        texts[shared] = emit(fr, "a3_rk4", trig_in=TRIG_IN, shared=shared)
    return texts[shared]


def generate(ctrl: Controller, structure: Structure, smooth: bool = False,
             eps: float = 1.0, pc_const: np.ndarray | None = None,
             pp_const: np.ndarray | None = None, probe: Probe | None = None) -> LoopCode:
    """The C of ``ctrl``'s law (configured and :meth:`~Controller.reset` for the run) and
    of the plant step of ``structure`` with ``smooth`` (tanh, boundary ``eps`` [rad/s]) or
    sign friction. ``pc_const``/``pp_const``: the controller's/plant's inertial parameters
    (10 n,) baked in as constants, NaN for those read per run (None: all read per run).

    ``probe``: one sample of the run; the traced law is evaluated there and compared with the
    NumPy path, which catches a law that leaves ``ops`` (``float()`` or ``math`` of a value,
    which give NaN on a symbol).

    Raises:
        ValueError: the law does not trace (it branches on a value, or returns the wrong
            shapes) or its trace differs from its NumPy evaluation; the message says which.
    """
    try:
        fc = _control_function(ctrl, structure, pc_const)
    except Exception as exc:  # noqa: BLE001 - whatever a law does wrong on symbols
        why = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise ValueError(f"{ctrl.name}'s law does not trace on symbols ({why})") from None
    if probe is not None:
        _check_trace(ctrl, fc, probe)
    n = structure.n
    if fc.n_instructions() > MAX_INSTRUCTIONS:
        raise ValueError(f"{ctrl.name}'s native law would be {fc.n_instructions():,} "
                         f"instructions; at most {MAX_INSTRUCTIONS:,} are compiled")
    header = "\n".join(["#include <math.h>", f"#define A3_LANES {LANES}", prelude()])
    try:
        law = emit(fc, "a3_ctrl", trig_out=TRIG_OUT)
    except NotImplementedError as exc:
        raise ValueError(f"{ctrl.name}'s law: {exc}") from None
    plant = _plant_c(structure, smooth, float(eps), pp_const, trig_of_q(fc))
    io = [fc.nnz_in(i) for i in range(fc.n_in())] + [fc.nnz_out(i) for i in range(fc.n_out())]
    sizes = f"static const int a3_ctrl_io[{len(io)}] = {{{', '.join(map(str, io))}}};\n"
    source = "\n".join([header, declarations(), law, sizes, plant])
    return LoopCode(source=source, header=header, law=law, plant=plant, n=n,
                    states=len(ctrl.state_names) * n,
                    gains=len(ctrl.gain_names) * n, params=PARAMS_PER_BODY * n,
                    has_surface=bool(ctrl.has_surface))


def _check_trace(ctrl: Controller, fc: ca.Function, probe: Probe) -> None:
    why = check_law(ctrl, probe, lambda *args: fc(*args))
    if why:
        raise ValueError(why)


def control_function(ctrl: Controller, structure: Structure, pc_const: np.ndarray | None = None,
                     probe: Probe | None = None) -> ca.Function:
    """``a3_ctrl`` as a CasADi function (its arguments: module docstring), traced and checked
    as :func:`generate` does, for a caller that writes its own C (an exported law).

    Raises:
        ValueError: the law does not trace, its trace differs from NumPy at ``probe``, or it
            is over :data:`MAX_INSTRUCTIONS`; the message says which.
    """
    try:
        fc = _control_function(ctrl, structure, pc_const)
    except Exception as exc:  # noqa: BLE001 - whatever a law does wrong on symbols
        why = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise ValueError(f"{ctrl.name}'s law does not trace on symbols ({why})") from None
    if probe is not None:
        _check_trace(ctrl, fc, probe)
    if fc.n_instructions() > MAX_INSTRUCTIONS:
        raise ValueError(f"{ctrl.name}'s native law would be {fc.n_instructions():,} "
                         f"instructions; at most {MAX_INSTRUCTIONS:,} are compiled")
    return fc


def plant_function(structure: Structure, smooth: bool, eps: float,
                   pp_const: np.ndarray | None = None) -> ca.Function:
    """``a3_rk4(q, v, u, dt, pp, fv, fs) -> (q⁺, v⁺)`` as a CasADi function (module
    docstring): one RK4 step of the plant, for a caller that writes its own C."""
    return _rk4_function(structure, smooth, eps, pp_const)
