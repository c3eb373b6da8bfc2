"""A user's controller class, run with one clear line when it fails.

A plug-in (``FILE.py:Class``, an entry point) is the user's code: when it raises, or
returns something else than the interface asks (``control()`` gives ``(u, s, state)``,
``u`` and ``s`` of shape (B, n), the state named by ``state_names``), the error is one
:class:`PluginError` naming its file and class with the exception's message; the
exception itself is kept as the ``__cause__`` (a traceback with ``-v``).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from ..exceptions import Arm3dofError, ConfigError

__all__ = ["PluginError", "is_builtin", "plugin_call", "plugin_probe", "plugin_where"]


class PluginError(ConfigError):
    """A user's controller class failed: one line naming its file and class and the
    exception's message (the exception itself is the ``__cause__``, for ``-v``)."""


def is_builtin(cls: type) -> bool:
    """Whether ``cls`` is one of arm3dof's own laws (not probed or wrapped)."""
    return cls.__module__.startswith("arm3dof.controllers.")


def plugin_where(cls: type) -> str:
    """Where a controller class comes from, for a message: ``FILE.py:Class`` (its
    ``source``), else ``module.Class``."""
    source = getattr(cls, "source", "")
    return source if ":" in source else f"{cls.__module__}.{cls.__qualname__}"


def plugin_call(ctrl: Any, q: Any, v: Any, q_ref: Any, v_ref: Any, a_ref: Any
                ) -> tuple[Any, Any]:
    """``ctrl.control(...)`` for a user's law, its result checked: ``(u, s, state)`` with
    ``u`` (and ``s``) of shape (B, n) and every state of :attr:`state_names`.

    Raises:
        PluginError: the law raised, or returned something else (file, class, message).
    """
    where = f"controller {plugin_where(type(ctrl))}"
    try:
        out = ctrl.control(ctrl.ops, ctrl.gains, ctrl.state, q, v, q_ref, v_ref, a_ref)
    except Arm3dofError:
        raise
    except Exception as exc:  # noqa: BLE001 - the user's code: one line, the cause kept
        raise PluginError(f"{where}: control() raised {type(exc).__name__}: {exc}") from exc
    if not isinstance(out, tuple) or len(out) != 3:
        got = f"{len(out)} values" if isinstance(out, tuple) else type(out).__name__
        raise PluginError(f"{where}: control() must return (u, s, state), got {got}")
    u, s, state = out
    shape = (ctrl.batch, ctrl.n)
    for label, x in (("u", u), ("s", s)):
        if x is None and label == "s":
            continue
        a = np.asarray(x) if isinstance(x, np.ndarray | float | int) else None
        if a is None or a.shape != shape:
            got = getattr(x, "shape", type(x).__name__)
            raise PluginError(f"{where}: control() returned {label} of shape {got}; "
                              f"expected {shape} (batch, joints)")
    if not isinstance(state, Mapping) or set(state) != set(ctrl.state_names):
        found = sorted(state) if isinstance(state, Mapping) else type(state).__name__
        raise PluginError(f"{where}: control() returned the state {found}; expected a dict "
                          f"of {sorted(ctrl.state_names)} (its state_names)")
    ctrl.state = dict(state)
    return u, s


def plugin_probe(ctrl: Any, q0: Any, v0: Any, h: float = 0.01) -> None:
    """Evaluate a user's law once on NumPy at ``(q0, v0)`` (reference = ``q0``, at rest) and
    check what it returns (:func:`plugin_call`), before a backend traces or runs it; the
    instance is reset afterwards. Built-in laws are not probed.

    Raises:
        PluginError: the law raised or returned something else than ``(u, s, state)``.
    """
    if is_builtin(type(ctrl)) or np.size(q0) != ctrl.n:
        return
    q = np.broadcast_to(np.asarray(q0, dtype=float), (ctrl.batch, ctrl.n)).copy()
    v = np.broadcast_to(np.asarray(v0, dtype=float), (ctrl.batch, ctrl.n)).copy()
    zero = np.zeros(ctrl.n)
    ctrl.reset(h)
    try:
        ctrl.compute(q, v, q[0], zero, zero, False)
    finally:
        ctrl.reset(h)
