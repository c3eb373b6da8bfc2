"""Open loop: zero torque (Fig. 5.2). Not a control law; used by the ``openloop`` scenario."""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

import numpy as np

from .base import Controller, Design
from .ops import NumpyOps
from .schema import GainSchema

if TYPE_CHECKING:  # annotations only: the controllers load without Pinocchio
    from ..model.dynamics import Dynamics

__all__ = ["OpenLoop"]


class OpenLoop(Controller):
    """``u = 0`` for every run of a batch of ``batch``: no gains, no options.

    It is written as :meth:`compute` (not ``control()``), so it runs on the NumPy path, the
    one the open-loop figures were made with.
    """

    name = "openloop"
    label = "open loop"
    schema = GainSchema(())
    options = frozenset()
    default_eps = 1.0

    @classmethod
    def default_gains(cls, design: Design) -> dict[str, np.ndarray]:
        return {}

    @classmethod
    def default_caveat(cls, design: Design) -> str | None:
        """None: no feedback, nothing to settle."""
        return None

    def __init__(self, model: Dynamics, gains: Mapping[str, Any] | None = None,
                 batch: int = 1, **options: Any) -> None:
        super().__init__(model, gains or {}, **options)
        self.batch = int(batch)
        self.ops = NumpyOps(model, self.batch)

    def compute(self, q, v, q_ref, v_ref, a_ref, moving):  # type: ignore[override]
        return np.zeros((self.batch, self.n)), None
