"""The first sample a law is checked at, and the rows the loop reads (no CasADi here).

:func:`check_law` compares a law given as a function of the loop's inputs — the traced
CasADi function (:mod:`.codegen`) or a compiled library's (:func:`law_at`) — with
the NumPy law at one :class:`Probe`: what catches a law that leaves ``ops`` when it is
traced, and a cached library that is not this law's before a process runs it.
"""

from __future__ import annotations

import ctypes
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..controllers.base import Controller

__all__ = ["Probe", "check_law", "gain_rows", "law_at", "state_rows"]


@dataclass(frozen=True)
class Probe:
    """One sample the traced law is checked at: the run's first state and reference, the
    first run's gains and internal state, and the controller model's parameters."""

    q: np.ndarray
    v: np.ndarray
    q_ref: np.ndarray
    v_ref: np.ndarray
    a_ref: np.ndarray
    pc: np.ndarray


def check_law(ctrl: Controller, probe: Probe, law: Callable[..., Sequence[Any]]) -> str:
    """What differs between ``law`` and ``ctrl``'s NumPy law at ``probe`` (the first run's
    gains and initial state), or "".

    ``law(q, v, st, q_ref, v_ref, a_ref, gains, pc, cfg)`` gives ``(u, s, st⁺)``, each flat:
    the traced function, or a compiled library's (:func:`law_at`). Compared to
    1e-9 (relative and absolute), NaN where NumPy's is NaN.
    """
    from ..controllers.ops import NumpyOps

    n = ctrl.n
    gains = {k: ctrl.gains[k][:1] for k in ctrl.gain_names}
    state0 = ctrl.initial_state()
    state = {k: np.asarray(state0[k])[:1] for k in ctrl.state_names}
    q, v = probe.q.reshape(1, n), probe.v.reshape(1, n)
    u, s, new = ctrl.control(NumpyOps(ctrl.model, 1), gains, state, q, v, probe.q_ref,
                             probe.v_ref, probe.a_ref)
    want = [np.asarray(u, float).reshape(-1),
            np.zeros(n) if s is None else np.asarray(s, float).reshape(-1),
            np.concatenate([np.asarray(new[k], float).reshape(-1) for k in ctrl.state_names])
            if ctrl.state_names else np.zeros(0)]
    st = (np.concatenate([state[k].reshape(-1) for k in ctrl.state_names])
          if ctrl.state_names else np.zeros(0))
    got = law(probe.q, probe.v, st, probe.q_ref, probe.v_ref, probe.a_ref,
              gain_rows(ctrl)[0], probe.pc, np.array([ctrl.h, ctrl.eps]))
    for name, w, g in zip(("torque", "sliding variable", "state"), want, got, strict=True):
        g = np.asarray(g, dtype=float).reshape(-1)
        if g.shape != w.shape:
            return f"{ctrl.name}'s law gives {g.size} values of its {name}, NumPy {w.size}"
        ok = np.isclose(g, w, rtol=1e-9, atol=1e-9) | (np.isnan(g) & np.isnan(w))
        if not ok.all():
            return (f"{ctrl.name}'s law on symbols gives another {name} than on NumPy "
                    f"({g[~ok][0]:.6g} vs {w[~ok][0]:.6g}); compute with ops' functions "
                    "only (no float(), math or NumPy of a value)")
    return ""


def gain_rows(ctrl: Controller) -> np.ndarray:
    """The gains as the loop reads them: (B, len(gain_names) n), gain after gain."""
    return np.ascontiguousarray(np.concatenate([ctrl.gains[g] for g in ctrl.gain_names],
                                               axis=1)) if ctrl.gain_names \
        else np.zeros((ctrl.batch, 0))


def state_rows(ctrl: Controller) -> np.ndarray:
    """The law's initial state as the loop reads it: (B, m n)."""
    st = ctrl.initial_state()
    if not ctrl.state_names:
        return np.zeros((ctrl.batch, 0))
    return np.ascontiguousarray(np.concatenate(
        [np.broadcast_to(st[k], (ctrl.batch, ctrl.n)) for k in ctrl.state_names], axis=1))


def law_at(lib: ctypes.CDLL, inputs: list[np.ndarray | None], sizes: tuple[int, ...],
           ) -> list[np.ndarray]:
    """The compiled law ``a3_law`` (``a3_ctrl``) of a loaded ``lib`` at one point: each of
    ``inputs`` (flat, None read as zeros, as the loop passes the baked-in parameters) on
    every lane, the first lane of each output. ``sizes``: the values of each input, then
    of each output, as this configuration's law has them; the library's law must declare
    the same (``a3_law_io``) before it is called, so a library of another law is never
    handed buffers of the wrong size.

    Raises:
        ValueError: ``lib`` has no ``a3_law`` or its law's sizes differ from ``sizes``.
    """
    from .interface import LANES

    try:
        fn, io = lib.a3_law, lib.a3_law_io
    except AttributeError as exc:
        raise ValueError(f"the library has no law to check ({exc})") from None
    io.restype, io.argtypes = ctypes.c_int, [ctypes.c_int]
    declared = tuple(io(i) for i in range(len(sizes))) + (io(len(sizes)),)
    if declared != (*sizes, -1):
        raise ValueError(f"its law's inputs and outputs have {declared[:-1]} values, this "
                         f"law's {sizes}")
    for x, k in zip(inputs, sizes, strict=False):
        if x is not None and np.asarray(x).size != k:
            raise ValueError(f"an input of {np.asarray(x).size} values where {k} are read")
    fn.restype = None
    dp = ctypes.POINTER(ctypes.c_double)
    keep = [None if x is None else np.ascontiguousarray(
        np.repeat(np.asarray(x, dtype=float).reshape(-1, 1), LANES, axis=1)) for x in inputs]
    outs = [np.zeros((max(k, 1), LANES)) for k in sizes[len(inputs):]]
    arg = (dp * len(keep))(*(dp() if a is None else a.ctypes.data_as(dp) for a in keep))
    res = (dp * len(outs))(*(o.ctypes.data_as(dp) for o in outs))
    fn(arg, res)
    return [o[:k, 0].copy() for o, k in zip(outs, sizes[len(inputs):], strict=True)]
