"""The plant beside an exported controller: one RK4 step in plain C, and the loop that runs
the exported ``arm3dof_step`` against it (software in the loop, the real-time rehearsal).

The plant step is the native loop's (:func:`arm3dof.native.codegen.plant_function`: torque
held, friction inside every stage, the same parameters baked in) written on one point
(:mod:`.scalar`). :data:`SIL` declares the struct Python hands the loop
(:class:`arm3dof.native.interface.StructSpec`: the C typedef and the ctypes type from one
description). ``a3s_run`` follows ``loop.c``'s order of operations for each run: the law on
the sampled state, the torque minus the held disturbance over ``substeps`` RK4 steps, and a
run whose state turns non-finite or whose speed passes ``max_speed`` stops (diverged).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..native.interface import StructSpec
from .scalar import emit_scalar

__all__ = ["SIL", "plant_source", "sil_source"]

#: what ``a3s_run(const A3Sil*)`` reads and writes; arrays C-ordered float64
SIL = StructSpec("A3Sil", (
    ("B", "int", "runs"),
    ("n", "int", "joints"),
    ("T", "int", "samples"),
    ("substeps", "int", "RK4 steps per control period"),
    ("P", "int", "plant parameters per run"),
    ("h", "double", "control period [s]"),
    ("max_speed", "double", "divergence bound [rad/s]"),
    ("q_ref", "in", "reference (T, n)"),
    ("v_ref", "in", "reference speed (T, n)"),
    ("a_ref", "in", "reference acceleration (T, n)"),
    ("tau_d", "in", "held disturbance (T, n) or (T, B, n), or NULL"),
    ("taud_rows", "int", "1 when tau_d is (T, B, n)"),
    ("q0", "in", "initial positions (B, n)"),
    ("v0", "in", "initial speeds (B, n)"),
    ("pp", "in", "plant parameters (1 or B, P)"),
    ("pp_stride", "int", "0: one row for all runs, else P"),
    ("fv", "in", "viscous friction (1 or B, n)"),
    ("fs", "in", "Coulomb friction (1 or B, n)"),
    ("f_stride", "int", "0: one row for all runs, else n"),
    ("q_out", "out", "positions (B, T, n)"),
    ("v_out", "out", "speeds (B, T, n)"),
    ("u_out", "out", "torques (B, T, n)"),
    ("s_out", "out", "sliding variable (B, T, n)"),
    ("diverged_k", "out_int", "sample of divergence, T if none (B)"),
))


def plant_source(structure: Any, smooth: bool, eps: float, pp_const: np.ndarray | None) -> str:
    """C99 of ``static void a3_rk4(const double *const *arg, double *const *res)``: one RK4
    step, arguments ``(q, v, u, dt, pp, fv, fs) -> (q+, v+)``, and ``a3_plant_step``, which
    takes ``substeps`` of them in place."""
    from ..native.codegen import plant_function

    body = emit_scalar(plant_function(structure, smooth, eps, pp_const), "a3_rk4")
    return body + """
static void a3_plant_step(int n, int substeps, double *q, double *v, const double *u,
                          double dt, const double *pp, const double *fv, const double *fs,
                          double *qn, double *vn) {
  int k, j;
  for (k = 0; k < substeps; ++k) {
    const double *arg[7];
    double *res[2];
    arg[0] = q; arg[1] = v; arg[2] = u; arg[3] = &dt; arg[4] = pp; arg[5] = fv; arg[6] = fs;
    res[0] = qn; res[1] = vn;
    a3_rk4(arg, res);
    for (j = 0; j < n; ++j) { q[j] = qn[j]; v[j] = vn[j]; }
  }
}
"""


def sil_source(plant: str) -> str:
    """The translation unit of the software-in-the-loop library: the plant, :data:`SIL`'s
    struct and ``a3s_run``, calling the exported ``arm3dof_step_s`` (linked beside it)."""
    return "\n".join([
        "#include <math.h>", "#include <stdlib.h>", '#include "arm3dof_controller.h"',
        SIL.c_declaration(), plant, r"""
/* every run over the horizon; returns 1 when work arrays could not be had */
int a3s_run(const A3Sil *p) {
  const int n = p->n, T = p->T;
  int b, i, j;
  double *buf = (double *)malloc(sizeof(double) * (size_t)(6 * n + 1));
  if (!buf) return 1;
  for (b = 0; b < p->B; ++b) {
    double *q = buf, *v = buf + n, *u = buf + 2 * n, *uh = buf + 3 * n, *qn = buf + 4 * n;
    double *vn = buf + 5 * n;
    const double *pp = p->pp + (size_t)b * p->pp_stride;
    const double *fv = p->fv + (size_t)b * p->f_stride, *fs = p->fs + (size_t)b * p->f_stride;
    double sig[ARM3DOF_NV];
    arm3dof_state s;
    int done = T;
    arm3dof_init(&s);
    for (j = 0; j < n; ++j) { q[j] = p->q0[(size_t)b * n + j]; v[j] = p->v0[(size_t)b * n + j]; }
    for (i = 0; i < T; ++i) {
      size_t o = ((size_t)b * T + i) * n, r = (size_t)i * n;
      int bad = 0;
      arm3dof_step_s(&s, q, v, p->q_ref + r, p->v_ref + r, p->a_ref + r, u, sig);
      for (j = 0; j < n; ++j) {
        p->q_out[o + j] = q[j]; p->v_out[o + j] = v[j]; p->u_out[o + j] = u[j];
        p->s_out[o + j] = sig[j];
      }
      if (i == T - 1) break;
      for (j = 0; j < n; ++j) {
        const double *td = p->tau_d ? p->tau_d + ((size_t)i * (p->taud_rows ? p->B : 1)
                                                  + (p->taud_rows ? b : 0)) * n : NULL;
        uh[j] = td ? u[j] - td[j] : u[j];
      }
      a3_plant_step(n, p->substeps, q, v, uh, p->h / p->substeps, pp, fv, fs, qn, vn);
      for (j = 0; j < n; ++j)
        if (!isfinite(q[j]) || !isfinite(v[j]) || fabs(v[j]) > p->max_speed) bad = 1;
      if (bad) { done = i + 1; break; }
    }
    p->diverged_k[b] = done;
    for (i = done; i < T; ++i)
      for (j = 0; j < n; ++j) {
        size_t o = ((size_t)b * T + i) * n + j;
        p->q_out[o] = p->v_out[o] = p->u_out[o] = p->s_out[o] = NAN;
      }
  }
  free(buf);
  return 0;
}
int a3s_nv(void) { return ARM3DOF_NV; }
int a3s_struct_size(void) { return (int)sizeof(A3Sil); }
"""])
