"""The array namespace a control law is written against, once for both paths.

A law's :meth:`~arm3dof.controllers.base.Controller.control` takes an ``ops`` object and
does all its arithmetic with Python operators and ``ops``'s functions, never with NumPy
directly. Two namespaces implement :class:`Ops`:

* :class:`NumpyOps` (here): a batch of ``B`` runs, every value a ``(B, n)`` array (a
  constant ``(n,)``), the model terms from Pinocchio (:class:`~arm3dof.model.dynamics.Dynamics`).
  This is the reference path, used by :func:`~arm3dof.simulate.simulate` with
  ``backend="numpy"`` and for every law that is not written this way.
* :class:`arm3dof.native.symbolic_ops.SymbolicOps`: one run, every value a CasADi ``SX``
  column ``(n, 1)``, the model terms from the symbolic RNEA/ABA of
  :mod:`arm3dof.model.symbolic`. The native closed loop traces the law through it once and
  generates C from the expression, so a plug-in controller written against ``ops`` runs
  natively without anyone writing C.

So a law may use: ``+ − * /`` and unary minus between values and numbers; comparisons
(``<``, ``>``, ...) only inside :meth:`Ops.where`; and the functions below. Python ``if``
on a *value* is not allowed (a symbolic value has no truth); ``if`` on the law's
configuration (``self.law``, ``self.torque_limit is None``) is.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, Protocol

import numpy as np

if TYPE_CHECKING:  # annotations only: the controllers load without Pinocchio
    from ..model.dynamics import Dynamics

__all__ = ["NumpyOps", "Ops"]

Value = Any  # a (B, n) ndarray on the NumPy path, an SX (n, 1) column on the symbolic one


class Ops(Protocol):
    """The functions a law may call (each elementwise unless it says otherwise)."""

    def sqrt(self, x: Value) -> Value: ...
    def abs(self, x: Value) -> Value: ...
    def tanh(self, x: Value) -> Value: ...
    def sign(self, x: Value) -> Value: ...
    def floor(self, x: Value) -> Value: ...
    def maximum(self, a: Value, b: Value) -> Value: ...
    def minimum(self, a: Value, b: Value) -> Value: ...
    def clip(self, x: Value, lo: Value, hi: Value) -> Value: ...

    def where(self, cond: Value, a: Value, b: Value) -> Value:
        """``a`` where ``cond`` holds, else ``b`` (``cond`` from a comparison)."""

    def logical_and(self, a: Value, b: Value) -> Value: ...

    def const(self, x: np.ndarray) -> Value:
        """A per-joint constant ``(n,)`` (torque limits, ...) as a value of this namespace."""

    def zeros(self) -> Value:
        """Zeros shaped like a state."""

    def wrapped(self, e: Value, wrap: np.ndarray | None) -> Value:
        """``e`` with the joints of the bool mask ``wrap`` (n,) wrapped to [−π, π)."""

    def rnea(self, q: Value, v: Value, a: Value) -> Value:
        """Inverse dynamics ``M(q) a + C(q, v) v + G(q)`` of the controller's model [N·m]."""

    def coriolis_times(self, q: Value, v: Value, w: Value) -> Value:
        """``C(q, v) w`` [N·m] (zero when ``w`` is)."""

    def gravity(self, q: Value) -> Value:
        """``G(q)`` [N·m]."""

    def inverse_inertia(self, q: Value) -> Value:
        """``M⁻¹(q)`` [1/(kg·m²)]: (B, n, n) on the NumPy path, (n, n) on the symbolic."""

    def matvec(self, m: Value, x: Value) -> Value:
        """``m x`` for an :meth:`inverse_inertia` ``m``."""

    def abs_row_sum(self, m: Value) -> Value:
        """``Σ_j |m_ij|`` of an :meth:`inverse_inertia` ``m``."""


class NumpyOps:
    """:class:`Ops` on ``(B, n)`` NumPy arrays, the model terms from ``model``.

    Args:
        model: the controller's model.
        batch: runs ``B``.
    """

    sqrt = staticmethod(np.sqrt)
    abs = staticmethod(np.abs)
    tanh = staticmethod(np.tanh)
    sign = staticmethod(np.sign)
    floor = staticmethod(np.floor)
    maximum = staticmethod(np.maximum)
    minimum = staticmethod(np.minimum)
    clip = staticmethod(np.clip)
    where = staticmethod(np.where)
    logical_and = staticmethod(np.logical_and)

    def __init__(self, model: Dynamics, batch: int) -> None:
        self.model, self.batch, self.n = model, int(batch), int(model.nv)
        self._zeros = np.zeros((self.batch, self.n))

    def const(self, x: np.ndarray) -> np.ndarray:
        return np.asarray(x, dtype=float)

    def zeros(self) -> np.ndarray:
        return np.zeros((self.batch, self.n))

    def wrapped(self, e: np.ndarray, wrap: np.ndarray | None) -> np.ndarray:
        if wrap is None:
            return e
        e = np.array(e, dtype=float)
        e[:, wrap] = np.remainder(e[:, wrap] + np.pi, 2 * np.pi) - np.pi
        return e

    def rnea(self, q: np.ndarray, v: np.ndarray, a: np.ndarray) -> np.ndarray:
        return self.model.rnea(q, np.broadcast_to(v, q.shape), np.broadcast_to(a, q.shape))

    def coriolis_times(self, q: np.ndarray, v: np.ndarray, w: np.ndarray) -> np.ndarray:
        w = np.broadcast_to(w, q.shape)
        if not w.any():  # a reference at rest: C v_ref = 0, two RNEA calls saved
            return np.zeros(q.shape)
        return self.model.coriolis_times(q, v, w)

    def gravity(self, q: np.ndarray) -> np.ndarray:
        return self.model.gravity(q)

    def inverse_inertia(self, q: np.ndarray) -> np.ndarray:
        """Column by column from batched forward dynamics: ``aba(q, 0, G(q) + e_i) = M⁻¹ e_i``."""
        zero = np.zeros_like(q)
        g = self.model.gravity(q)
        cols = []
        for i in range(self.n):
            tau = g.copy()
            tau[:, i] += 1.0
            cols.append(self.model.aba(q, zero, tau))
        return np.stack(cols, axis=2)

    def matvec(self, m: np.ndarray, x: np.ndarray) -> np.ndarray:
        return np.einsum("bij,bj->bi", m, x)

    def abs_row_sum(self, m: np.ndarray) -> np.ndarray:
        return np.abs(m).sum(axis=2)
