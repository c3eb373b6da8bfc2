"""Open loop: zero torque (Fig. 5.2). Not a control law; used by the ``openloop`` scenario."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from .base import Controller, Design

if TYPE_CHECKING:  # annotations only: the controllers load without Pinocchio
    from ..model.dynamics import Dynamics

__all__ = ["OpenLoop"]


class OpenLoop(Controller):
    """``u = 0`` for every run of a batch of ``batch``."""

    name = "openloop"
    label = "open loop"
    gain_names = ()
    options = frozenset()

    @classmethod
    def default_gains(cls, design: Design) -> dict[str, np.ndarray]:
        return {}

    def __init__(self, model: Dynamics, batch: int = 1) -> None:
        self.model, self.n, self.batch = model, model.nv, batch
        self.law, self.switching, self.eps, self.torque_limit = "thesis", "sign", 1.0, None
        self.gains = {}
        self.h = 0.01
        self.wrap = None
        self.anti_windup = False
        self._zeros = np.zeros((batch, self.n))

    def compute(self, q, v, q_ref, v_ref, a_ref, moving):  # type: ignore[override]
        return np.zeros((self.batch, self.n)), None
