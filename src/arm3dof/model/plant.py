"""The plant contract the simulator relies on.

:func:`~arm3dof.simulate.simulate` integrates anything that is a :class:`Plant`: one model
on a batch of states (:class:`~arm3dof.model.dynamics.Dynamics`), or different models
stacked per run (:class:`~arm3dof.model.batch.PlantBatch`, which applies its per-run
friction inside its kernel). The native closed loop (:mod:`arm3dof.native.loop`) reads the
models themselves (``model`` or ``models``) and compiles them.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Protocol

import numpy as np

__all__ = ["AbaKernel", "Plant"]

#: ``kernel(q_t, v_t, tau_t, out_t)``: forward dynamics on the transposed ``(n, B)`` views of
#: C-ordered ``(B, n)`` arrays, writing the accelerations into ``out_t``; unchecked.
AbaKernel = Callable[[np.ndarray, np.ndarray, np.ndarray, np.ndarray], None]


class Plant(Protocol):
    """What the simulator needs from a plant (``nq == nv``)."""

    nq: int
    nv: int

    def aba_kernel(self, batch: int) -> AbaKernel:
        """The hot-loop forward dynamics for a batch of ``batch`` runs."""
        ...

    def threads_for(self, batch: int) -> int:
        """Threads worth using for a batch of ``batch`` runs."""
        ...
