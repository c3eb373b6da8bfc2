"""The plant contract the simulator relies on.

:func:`~arm3dof.simulate.simulate` integrates anything that is a :class:`Plant`: one model
on a batch of states (:class:`~arm3dof.model.dynamics.Dynamics`), or different models
stacked per run (:class:`~arm3dof.model.batch.PlantBatch`, which applies its per-run
friction inside its kernel). The native closed loop (:mod:`arm3dof.native.loop`) reads the
models themselves (``model`` or ``models``) and compiles them, and a plant that applies
friction of its own per run says so through :class:`RunFriction` (the coefficients the
native loop then uses in place of the simulator's ``friction``).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

__all__ = ["AbaKernel", "FrictionRows", "Plant", "RunFriction"]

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


@dataclass(frozen=True)
class FrictionRows:
    """Friction coefficients per run, all of one law.

    Attributes:
        viscous: ``Fv`` [N·m·s/rad], (B, n). coulomb: ``Fs`` [N·m], (B, n).
        smooth: ``tanh(v/eps)`` in place of ``sign(v)``. eps: that boundary layer [rad/s].
    """

    viscous: np.ndarray
    coulomb: np.ndarray
    smooth: bool
    eps: float


@runtime_checkable
class RunFriction(Protocol):
    """A plant that applies friction of its own inside its kernel, one row per run
    (:class:`~arm3dof.model.batch.PlantBatch`); ``run_friction`` is None when it has
    none."""

    @property
    def run_friction(self) -> FrictionRows | None:
        ...
