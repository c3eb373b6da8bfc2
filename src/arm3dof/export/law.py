"""A configured law as a self-contained C99 controller: ``arm3dof_controller.h`` and ``.c``.

The law's :meth:`~arm3dof.controllers.base.Controller.control` is traced on CasADi symbols
exactly as for the native closed loop (:func:`arm3dof.native.codegen.control_function`, the
controller model's inertial parameters baked in), and written as plain C for one arm
(:mod:`.scalar`). The gains, the control period and the boundary layer are baked in as
``static const`` tables read by the law (read-only data, no state): the function is
reentrant, allocates nothing and depends on libm only. The API (docs/export.md)::

    #define ARM3DOF_NV / ARM3DOF_NX / ARM3DOF_H
    typedef struct { double x[ARM3DOF_NX]; } arm3dof_state;
    void arm3dof_init(arm3dof_state *s);
    void arm3dof_step(arm3dof_state *s, const double *q, const double *v,
                      const double *q_ref, const double *v_ref, const double *a_ref, double *u);

plus ``arm3dof_step_s`` (the same, and the sliding variable) and ``arm3dof_version()``.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..controllers.base import Controller
from ..exceptions import ConfigError
from ..robots.robot import Robot
from ..version import __version__
from .scalar import emit_scalar, number

__all__ = ["ExportError", "ExportedLaw", "export_law", "law_options"]


class ExportError(ConfigError):
    """A controller that cannot be exported, or an export directory that does not fit."""


@dataclass(frozen=True)
class ExportedLaw:
    """The C of one configured law and what describes it.

    Attributes:
        header, source: ``arm3dof_controller.h`` and ``arm3dof_controller.c``.
        name: the law's registered name. nv: joints. states: the law's own state values
        (``ARM3DOF_NX`` is ``max(1, states)``). h: control period [s]. eps: boundary layer.
        gains: name -> per-joint values baked in. options: :func:`law_options`.
        instructions: CasADi instructions of the traced law.
    """

    header: str
    source: str
    name: str
    nv: int
    states: int
    h: float
    eps: float
    gains: dict[str, list[float]]
    options: dict[str, Any]
    instructions: int
    joint_names: tuple[str, ...] = ()
    state_names: tuple[str, ...] = ()
    has_surface: bool = False
    meta: dict[str, Any] = field(default_factory=dict)

    @property
    def nx(self) -> int:
        return max(1, self.states)

    @property
    def sha256(self) -> str:
        """SHA-256 of the header and the source."""
        return hashlib.sha256((self.header + "\0" + self.source).encode()).hexdigest()


def law_options(ctrl: Controller) -> dict[str, Any]:
    """What shapes the law besides its gains: the options it takes, its boundary layer,
    torque limits [N·m] and wrapped joints (JSON values)."""
    lim = ctrl.torque_limit
    wrap = getattr(ctrl, "wrap", None)
    out: dict[str, Any] = {k: getattr(ctrl, k) for k in sorted(ctrl.options)
                           if k in ("law", "switching", "anti_windup")}
    out["eps"] = float(ctrl.eps)
    out["torque_limit"] = None if lim is None else [float(x) for x in lim]
    out["wrap"] = [] if wrap is None else [int(i) for i in np.flatnonzero(wrap)]
    return out


def _array(name: str, values: np.ndarray) -> str:
    vals = [number(float(x)) for x in np.asarray(values, dtype=float).reshape(-1)] or ["0.0"]
    rows = [", ".join(vals[k:k + 4]) for k in range(0, len(vals), 4)]
    return f"static const double {name}[{len(vals)}] = {{\n  " + ",\n  ".join(rows) + "\n};\n"


def export_law(ctrl: Controller, robot: Robot, h: float,
               q0: np.ndarray | None = None) -> ExportedLaw:
    """The C of ``ctrl`` (batch 1) on ``robot`` at control period ``h`` [s]; the law is reset
    for ``h`` and the robot's wrapped joints, traced and checked against its NumPy
    evaluation at ``q0`` (default the robot's neutral configuration) before it is written.

    Raises:
        ExportError: the law is written as compute() only, has several gain rows, or does
            not trace on symbols (the message says why).
    """
    from ..native.codegen import Probe, control_function, gain_rows, state_rows
    from ..native.loop import _params, _structure

    if ctrl.batch != 1:
        raise ExportError(f"{ctrl.name}: an exported controller has one set of gains, got "
                          f"{ctrl.batch} rows")
    if not ctrl.native_law():
        raise ExportError(f"cannot export {ctrl.name}: it implements compute(), not "
                          "control(); only a law written as control() traces to C")
    ctrl.reset(h, robot.wrap_mask())
    n = ctrl.n
    try:
        structure = _structure(ctrl.model.model)
    except (ValueError, ImportError) as exc:
        raise ExportError(f"cannot export {ctrl.name} for this arm: {exc}") from None
    pc = _params([ctrl.model.model])[0]
    start = np.asarray(robot.neutral() if q0 is None else q0, dtype=float).reshape(n)
    z = np.zeros(n)
    probe = Probe(start + 0.1, z + 0.2, start, z, z, pc)
    try:
        fc = control_function(ctrl, structure, pc_const=pc, probe=probe)
        body = emit_scalar(fc, "a3_law")
    except (ValueError, NotImplementedError) as exc:
        raise ExportError(f"cannot export {ctrl.name}: {exc}") from None
    states = len(ctrl.state_names) * n
    gains = {g: [float(x) for x in ctrl.gains[g][0]] for g in ctrl.gain_names}
    opts = law_options(ctrl)
    law = ExportedLaw(header="", source="", name=ctrl.name, nv=n, states=states, h=float(h),
                      eps=float(ctrl.eps), gains=gains, options=opts,
                      instructions=int(fc.n_instructions()),
                      joint_names=tuple(robot.joint_names), state_names=ctrl.state_names,
                      has_surface=bool(ctrl.has_surface))
    header = _header(law)
    source = _source(law, body, gain_rows(ctrl)[0], state_rows(ctrl)[0],
                     np.array([ctrl.h, ctrl.eps]), bool(ctrl.gain_names))
    return ExportedLaw(**{**law.__dict__, "header": header, "source": source})


def _header(law: ExportedLaw) -> str:
    joints = ", ".join(law.joint_names).replace("*/", "* /")
    states = (", ".join(law.state_names) + ": ARM3DOF_NV values each, one after the other"
              if law.state_names else "none: x[0] is unused")
    return f"""/* arm3dof_controller.h: the {law.name} law exported by arm3dof {__version__}.
 * Joints (ARM3DOF_NV, in the URDF's order): {joints}.
 * Units: q [rad], v [rad/s], a [rad/s^2], u [N m] (revolute joints). Gains, torque limits
 * and the control period are baked in (README.md, manifest.json). C99, libm only, no
 * allocation, no global state: every call reads only its arguments and constant tables. */
#ifndef ARM3DOF_CONTROLLER_H
#define ARM3DOF_CONTROLLER_H

#ifdef __cplusplus
extern "C" {{
#endif

#define ARM3DOF_NV {law.nv}
/* the law's internal state ({states}), at least 1 */
#define ARM3DOF_NX {law.nx}
/* the control period the law was designed for [s] */
#define ARM3DOF_H {number(law.h)}

typedef struct {{ double x[ARM3DOF_NX]; }} arm3dof_state;

/* Set the law's internal state to its start (before the first step). */
void arm3dof_init(arm3dof_state *s);

/* One control period: the torque u[ARM3DOF_NV] at the measured q, v and the reference
 * q_ref, v_ref, a_ref (each ARM3DOF_NV values); s is advanced. Call once every ARM3DOF_H
 * seconds. u must not alias an input. */
void arm3dof_step(arm3dof_state *s, const double *q, const double *v,
                  const double *q_ref, const double *v_ref, const double *a_ref, double *u);

/* arm3dof_step, and the sliding variable into sigma[ARM3DOF_NV] (zeros for a law without
 * one; sigma may be NULL). */
void arm3dof_step_s(arm3dof_state *s, const double *q, const double *v,
                    const double *q_ref, const double *v_ref, const double *a_ref, double *u,
                    double *sigma);

/* "arm3dof VERSION LAW": what wrote this controller. */
const char *arm3dof_version(void);

#ifdef __cplusplus
}}
#endif

#endif /* ARM3DOF_CONTROLLER_H */
"""


def _source(law: ExportedLaw, body: str, gains: np.ndarray, x0: np.ndarray, cfg: np.ndarray,
            has_gains: bool) -> str:
    gain_doc = "; ".join(f"{g} = {v}" for g, v in law.gains.items()) or "none"
    init = np.zeros(law.nx)
    init[:law.states] = x0
    return "\n".join([
        f"/* arm3dof_controller.c: the {law.name} law on {law.nv} joints, traced from its "
        f"control() and\n * written as C99 by arm3dof {__version__}.\n * Gains: {gain_doc}. */",
        "#include <math.h>",
        '#include "arm3dof_controller.h"', "",
        "/* the gains, gain after gain, each ARM3DOF_NV values */",
        _array("a3_gains", gains),
        "/* the control period [s] and the boundary layer */",
        _array("a3_cfg", cfg),
        "/* the law's initial state */",
        _array("a3_x0", init),
        "/* a3_law(q, v, x, q_ref, v_ref, a_ref, gains, model, cfg) -> (u, sigma, x+) */",
        body,
        "void arm3dof_init(arm3dof_state *s) {",
        "  int i;",
        "  for (i = 0; i < ARM3DOF_NX; ++i) s->x[i] = a3_x0[i];",
        "}", "",
        "void arm3dof_step_s(arm3dof_state *s, const double *q, const double *v,",
        "                    const double *q_ref, const double *v_ref, const double *a_ref,",
        "                    double *u, double *sigma) {",
        "  double next[ARM3DOF_NX];",
        "  const double *arg[9];",
        "  double *res[3];",
        "  int i;",
        "  arg[0] = q; arg[1] = v; arg[2] = s->x; arg[3] = q_ref; arg[4] = v_ref;",
        f"  arg[5] = a_ref; arg[6] = {'a3_gains' if has_gains else '0'}; arg[7] = 0; "
        "arg[8] = a3_cfg;",
        "  res[0] = u; res[1] = sigma; res[2] = next;",
        "  /* entries the law leaves structurally zero are not written: zero them first */",
        "  for (i = 0; i < ARM3DOF_NX; ++i) next[i] = 0.;",
        "  for (i = 0; i < ARM3DOF_NV; ++i) {",
        "    u[i] = 0.;",
        "    if (sigma) sigma[i] = 0.;",
        "  }",
        "  a3_law(arg, res);",
        "  for (i = 0; i < ARM3DOF_NX; ++i) s->x[i] = next[i];",
        "}", "",
        "void arm3dof_step(arm3dof_state *s, const double *q, const double *v,",
        "                  const double *q_ref, const double *v_ref, const double *a_ref,",
        "                  double *u) {",
        "  arm3dof_step_s(s, q, v, q_ref, v_ref, a_ref, u, 0);",
        "}", "",
        "const char *arm3dof_version(void) {",
        f'  return "arm3dof {__version__} {law.name}";',
        "}", ""])
