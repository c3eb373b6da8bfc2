"""Coulomb friction at every RK4 stage of MuJoCo's integrator, through its passive-force
callback (``mjcb_passive``), for :func:`~arm3dof.simulate.mujoco.loop.simulate_mujoco`'s
``coulomb="stage"``.

MuJoCo holds ``qfrc_applied`` constant over one ``mj_step``, so a friction torque given
there is evaluated once per step. ``mjcb_passive`` is called by every evaluation of the
passive forces, i.e. at each of RK4's four stages at that stage's velocity: subtracting
``Fs sgn(θ̇)`` (or ``Fs tanh(θ̇/ε)``) there evaluates the friction exactly where the Pinocchio
plant does. MuJoCo has one such callback per process, and no model compiles while one
written in Python is installed, so :data:`ENGINE_LOCK` (which :func:`~arm3dof.simulate.mujoco.
model.build_model` also takes) serialises the runs that use it against every compile and
other such runs in this process; a callback installed by someone else is refused.
"""

from __future__ import annotations

import threading
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from typing import Any

import numpy as np

from ...exceptions import ConfigError
from ._require import mujoco

__all__ = ["ENGINE_LOCK", "coulomb_at_every_stage"]

#: Held while a model compiles and while the passive callback is installed.
ENGINE_LOCK = threading.RLock()

#: id(MjData) -> (dof addresses (k,), Fs (k,) [N·m], smooth, eps [rad/s])
_ENTRIES: dict[int, tuple[np.ndarray, np.ndarray, bool, float]] = {}


def _passive(m: Any, d: Any) -> None:
    """MuJoCo's passive-force callback: ``qfrc_passive −= Fs sgn(qvel)`` on our dofs."""
    entry = _ENTRIES.get(id(d))
    if entry is None:
        return
    dadr, fs, smooth, eps = entry
    vel = d.qvel[dadr]
    sgn = np.tanh(vel / eps) if smooth else np.sign(vel)
    d.qfrc_passive[dadr] -= fs * sgn


@contextmanager
def coulomb_at_every_stage(
        entries: Sequence[tuple[Any, np.ndarray, np.ndarray, bool, float]]) -> Iterator[None]:
    """Install the callback for ``entries`` — ``(MjData, dof addresses, Fs, smooth, eps)``,
    the addresses and ``Fs`` any matching shapes — for the block; ENGINE_LOCK is held.

    Raises:
        ConfigError: another passive callback is installed in this process.
    """
    with ENGINE_LOCK:
        previous = mujoco.get_mjcb_passive()
        if previous is not None and previous is not _passive:
            raise ConfigError("coulomb = 'stage' needs MuJoCo's passive-force callback, and "
                              "another one is installed in this process")
        for d, dadr, fs, smooth, eps in entries:
            _ENTRIES[id(d)] = (np.asarray(dadr).ravel(), np.asarray(fs, dtype=float).ravel(),
                               bool(smooth), float(eps))
        mujoco.set_mjcb_passive(_passive)
        try:
            yield
        finally:
            mujoco.set_mjcb_passive(None)
            for d, *_ in entries:
                _ENTRIES.pop(id(d), None)
