"""Rigid-body dynamics on a batch of states, from Pinocchio.

The equation of motion is ``M(q) a + C(q, v) v + G(q) = tau``. All functions here take and
return arrays of shape ``(B, n)`` (one state per row) for a batch of ``B`` independent
states; a single state is ``B = 1``. These are the only Pinocchio dynamics calls in arm3dof.

Pinocchio's parallel algorithms (``abaInParallel``, ``rneaInParallel``) want one state per
*column*: a C-ordered ``(B, n)`` array's transpose is exactly such a Fortran-ordered
``(n, B)`` view, so no copy is made either way.

The Coriolis term with a vector other than ``v`` follows from RNEA by polarisation, because
Pinocchio's ``C`` is the Christoffel matrix (``C(q, v) w`` is symmetric bilinear in v, w)::

    C(q, v) w = [rnea(q, v + w, 0) - rnea(q, v - w, 0)] / 4
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from ..exceptions import ConfigError
from ..robots import Robot
from ..util.arrays import check_out, state_rows

__all__ = ["MAX_THREADS", "Dynamics"]

#: Most threads a :class:`Dynamics` may use (each holds a copy of the model and its data).
MAX_THREADS = 64


class Dynamics:
    """Batched forward and inverse dynamics of one robot model.

    Args:
        robot: the robot whose ``model`` is used.
        threads: threads for Pinocchio's parallel algorithms. One is the safe default on
            shared cores; two pay off on a dedicated 2-core machine for batches of tens.
    """

    def __init__(self, robot: Robot | pin.Model, threads: int = 1) -> None:
        model = robot.model if isinstance(robot, Robot) else robot
        if not isinstance(model, pin.Model):
            raise ConfigError(f"Dynamics needs a Robot or a pinocchio.Model, got "
                              f"{type(robot).__name__}")
        if isinstance(threads, bool) or not isinstance(threads, int | np.integer):
            raise ConfigError(f"threads must be an integer, got {threads!r}")
        if threads < 1:
            raise ConfigError(f"threads must be >= 1, got {threads}")
        if threads > MAX_THREADS:
            raise ConfigError(f"threads must be at most {MAX_THREADS}, got {threads}")
        self.model = model
        self.data = model.createData()
        self.threads = int(threads)
        self.pool = pin.ModelPool(model, max(self.threads, 1))
        self.nq, self.nv = int(model.nq), int(model.nv)

    # -- helpers -------------------------------------------------------------------------
    def threads_for(self, batch: int) -> int:
        """Threads worth using for ``batch`` states: one below 16 states per thread."""
        return max(1, min(self.threads, batch // 16))

    def _states(self, first: tuple[np.ndarray, int, str],
                *others: tuple[np.ndarray, int, str]) -> list[np.ndarray]:
        """The arguments as C-ordered float64 (B, n) arrays with the same B (checked: a
        wrong dtype or shape is a :class:`ConfigError` naming the argument)."""
        x0 = state_rows(*first)
        rows = (x0.shape[0], first[2])
        return [x0, *(state_rows(x, n, what, rows=rows) for x, n, what in others)]

    def _out(self, out: np.ndarray | None, batch: int, *inputs: np.ndarray) -> np.ndarray:
        if out is None:
            return np.empty((batch, self.nv))
        return check_out(out, (batch, self.nv), "out", inputs)

    # -- batched algorithms --------------------------------------------------------------
    def aba(
        self, q: np.ndarray, v: np.ndarray, tau: np.ndarray, out: np.ndarray | None = None
    ) -> np.ndarray:
        """Forward dynamics ``a = M⁻¹ (tau − C v − G)`` [rad/s²], shape (B, nv)."""
        q, v, tau = self._states((q, self.nq, "q"), (v, self.nv, "v"), (tau, self.nv, "tau"))
        out = self._out(out, q.shape[0], q, v, tau)
        if q.shape[0] == 0:
            return out
        pin.abaInParallel(self.threads_for(q.shape[0]), self.pool, q.T, v.T, tau.T, out.T)
        return out

    def aba_kernel(self, batch: int):
        """Unchecked forward dynamics for the simulator's hot loop.

        Returns ``f(q_t, v_t, tau_t, out_t)`` taking the *transposed* ``(n, B)`` views of
        C-ordered ``(B, n)`` arrays and writing ``a`` into ``out_t``; no validation, no
        allocation.
        """
        threads, pool, fn = self.threads_for(batch), self.pool, pin.abaInParallel

        def kernel(q_t: np.ndarray, v_t: np.ndarray, tau_t: np.ndarray, out_t: np.ndarray) -> None:
            fn(threads, pool, q_t, v_t, tau_t, out_t)

        return kernel

    def rnea(
        self, q: np.ndarray, v: np.ndarray, a: np.ndarray, out: np.ndarray | None = None
    ) -> np.ndarray:
        """Inverse dynamics ``tau = M a + C v + G`` [N·m], shape (B, nv)."""
        q, v, a = self._states((q, self.nq, "q"), (v, self.nv, "v"), (a, self.nv, "a"))
        out = self._out(out, q.shape[0], q, v, a)
        if q.shape[0] == 0:
            return out
        pin.rneaInParallel(self.threads_for(q.shape[0]), self.pool, q.T, v.T, a.T, out.T)
        return out

    def gravity(self, q: np.ndarray) -> np.ndarray:
        """Generalised gravity ``G(q)`` [N·m], shape (B, nv)."""
        (q,) = self._states((q, self.nq, "q"))
        zero = np.zeros((q.shape[0], self.nv))
        return self.rnea(q, zero, zero)

    def coriolis_times(self, q: np.ndarray, v: np.ndarray, w: np.ndarray) -> np.ndarray:
        """``C(q, v) w`` [N·m] by RNEA polarisation (no Coriolis matrix formed), (B, nv)."""
        q, v, w = self._states((q, self.nq, "q"), (v, self.nv, "v"), (w, self.nv, "w"))
        zero = np.zeros_like(v)
        plus = self.rnea(q, v + w, zero)
        minus = self.rnea(q, v - w, zero)
        return 0.25 * (plus - minus)

    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """Joint-space inertia ``M(q)`` [kg·m²], shape (B, nv, nv), symmetric."""
        (q,) = self._states((q, self.nq, "q"))
        out = np.empty((q.shape[0], self.nv, self.nv))
        for b, qb in enumerate(q):
            m = pin.crba(self.model, self.data, qb)
            out[b] = np.triu(m) + np.triu(m, 1).T
        return out

    def coriolis_matrix(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Christoffel Coriolis/centripetal matrix ``C(q, v)`` [N·m·s], (B, nv, nv)."""
        q, v = self._states((q, self.nq, "q"), (v, self.nv, "v"))
        out = np.empty((q.shape[0], self.nv, self.nv))
        for b in range(q.shape[0]):
            out[b] = pin.computeCoriolisMatrix(self.model, self.data, q[b], v[b])
        return out
