"""The symbolic array namespace: a control law traced on CasADi symbols for one run.

:class:`SymbolicOps` implements :class:`arm3dof.controllers.ops.Ops` on ``SX`` columns of
length ``n``; the model terms come from :class:`arm3dof.model.symbolic.Structure` with the
controller model's inertial parameters as a symbolic input, so one generated law serves any
model of the same arm. :mod:`arm3dof.native.codegen` traces a law through it.
"""

from __future__ import annotations

from typing import Any

import casadi as ca
import numpy as np

from ..model.symbolic import Structure

__all__ = ["SymbolicOps"]


def _like(x: Any, shape: tuple[int, int]) -> Any:
    """``x`` as an SX of ``shape`` (a number or a 1×1 symbol is repeated)."""
    if isinstance(x, int | float | np.floating | np.integer):
        return ca.SX(ca.DM.ones(*shape) * float(x))
    if isinstance(x, ca.SX | ca.DM) and x.shape == (1, 1) and shape != (1, 1):
        return ca.SX(ca.DM.ones(*shape)) * x
    return x


class SymbolicOps:
    """:class:`~arm3dof.controllers.ops.Ops` on ``SX`` columns ``(n, 1)``.

    Args:
        structure: the arm's symbolic dynamics.
        params: the controller model's inertial parameters, an ``SX`` (10 n, 1).
    """

    sqrt = staticmethod(ca.sqrt)
    abs = staticmethod(ca.fabs)
    tanh = staticmethod(ca.tanh)
    sign = staticmethod(ca.sign)
    floor = staticmethod(ca.floor)
    maximum = staticmethod(ca.fmax)
    minimum = staticmethod(ca.fmin)
    logical_and = staticmethod(ca.logic_and)

    def __init__(self, structure: Structure, params: Any) -> None:
        self.structure, self.p, self.n = structure, params, structure.n

    def clip(self, x: Any, lo: Any, hi: Any) -> Any:
        return ca.fmin(ca.fmax(x, lo), hi)  # NumPy's clip: minimum(maximum(x, lo), hi)

    def where(self, cond: Any, a: Any, b: Any) -> Any:
        shape = (self.n, 1)
        return ca.if_else(_like(cond, shape), _like(a, shape), _like(b, shape))

    def const(self, x: np.ndarray) -> Any:
        return ca.DM(np.broadcast_to(np.asarray(x, dtype=float), (self.n,)).reshape(-1, 1))

    def zeros(self) -> Any:
        return ca.DM.zeros(self.n, 1)

    def wrapped(self, e: Any, wrap: np.ndarray | None) -> Any:
        if wrap is None:
            return e
        parts = []
        for j in range(self.n):
            x = e[j]
            if wrap[j]:  # NumPy's remainder(x + π, 2π) − π, by floor
                y = x + np.pi
                x = (y - 2 * np.pi * ca.floor(y / (2 * np.pi))) - np.pi
            parts.append(x)
        return ca.vertcat(*parts)

    def rnea(self, q: Any, v: Any, a: Any) -> Any:
        return self.structure.rnea(q, _like(v, (self.n, 1)), _like(a, (self.n, 1)), self.p)

    def coriolis_times(self, q: Any, v: Any, w: Any) -> Any:
        return self.structure.coriolis_times(q, v, w, self.p)

    def gravity(self, q: Any) -> Any:
        return self.structure.gravity(q, self.p)

    def inverse_inertia(self, q: Any) -> Any:
        """``M⁻¹(q)`` column by column, ``M⁻¹ e_i`` from the articulated-body algorithm."""
        eye = np.eye(self.n)
        return ca.horzcat(*(self.structure.solve_mass(q, ca.SX(ca.DM(eye[:, i])), self.p)
                            for i in range(self.n)))

    def matvec(self, m: Any, x: Any) -> Any:
        return ca.mtimes(m, x)

    def abs_row_sum(self, m: Any) -> Any:
        return ca.sum2(ca.fabs(m))
