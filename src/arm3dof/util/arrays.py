"""Checking arrays at the boundary of the public array API.

Pinocchio's bindings (eigenpy) abort the interpreter instead of raising when an output
array has the wrong scalar type (``Dynamics.aba(..., out=np.zeros((1, 3), np.float32))``
was ``Fatal Python error: Aborted``), and the generated native step reads raw memory. So
every public function that hands arrays to native code checks them here first: the dtype
(real numbers only: no complex, boolean, object, string or date arrays), the shape, and
for an output array also float64, C order, alignment, writeability and that it does not
overlap an input. A bad array is a :class:`~arm3dof.exceptions.ConfigError` (a
``ValueError``) that names the argument.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..exceptions import ConfigError

__all__ = ["as_real", "check_out", "state_rows"]

#: NumPy kinds of real numbers: signed and unsigned integers, floats.
_REAL_KINDS = frozenset("iuf")


def _describe(x: Any) -> str:
    if isinstance(x, np.ndarray):
        return f"an array of dtype {x.dtype} and shape {x.shape}"
    return f"a {type(x).__name__}"


def as_real(x: Any, what: str) -> np.ndarray:
    """``x`` as a float64 array, refusing what is not real numbers (with ``what`` named)."""
    if x is None or isinstance(x, str | bytes | bytearray | memoryview | dict | set):
        raise ConfigError(f"{what} must be an array of real numbers, got {_describe(x)}")
    try:
        raw = np.asarray(x)
    except (TypeError, ValueError, OverflowError, RecursionError, MemoryError):
        raise ConfigError(f"{what} must be an array of real numbers, got {_describe(x)}") \
            from None
    if raw.dtype.kind == "O":  # a list mixing numbers and other things, or ragged
        try:
            raw = np.asarray(x, dtype=float)
        except (TypeError, ValueError, OverflowError):
            raise ConfigError(f"{what} must be an array of real numbers, got a "
                              f"{type(x).__name__} holding other things") from None
    if raw.dtype.kind not in _REAL_KINDS:
        raise ConfigError(f"{what} must be an array of real numbers, got {_describe(raw)}")
    with np.errstate(over="ignore"):  # a huge integer or float128 becomes inf: judged later
        return np.asarray(raw, dtype=np.float64)


def state_rows(x: Any, n: int, what: str,
               rows: tuple[int, str] | None = None) -> np.ndarray:
    """``x`` as a C-ordered float64 ``(B, n)`` array (a ``(n,)`` vector is one row).

    Args:
        rows: ``(B, name)``: the number of rows required and the argument that set it.
    """
    arr = as_real(x, what)
    if arr.ndim == 1:
        arr = arr[None, :]
    if arr.ndim != 2 or arr.shape[1] != n:
        raise ConfigError(f"{what} must have shape (B, {n}) or ({n},), got {arr.shape}")
    if rows is not None and arr.shape[0] != rows[0]:
        raise ConfigError(f"{what} has {arr.shape[0]} row(s), {rows[1]} has {rows[0]}; give "
                          "every argument one row per state")
    return np.ascontiguousarray(arr)


def check_out(out: Any, shape: tuple[int, ...], what: str = "out",
              inputs: tuple[np.ndarray, ...] = ()) -> np.ndarray:
    """An output array native code may write: float64, ``shape``, C-contiguous, aligned,
    writeable, and not overlapping any of ``inputs``."""
    if not isinstance(out, np.ndarray):
        raise ConfigError(f"{what} must be a NumPy array, got {_describe(out)}")
    if out.dtype != np.float64:
        raise ConfigError(f"{what} must have dtype float64, got {out.dtype}")
    if out.shape != shape:
        raise ConfigError(f"{what} must have shape {shape}, got {out.shape}")
    flags = out.flags
    if not (flags.c_contiguous and flags.aligned):
        raise ConfigError(f"{what} must be a C-contiguous, aligned array (np.ascontiguousarray)")
    if not flags.writeable:
        raise ConfigError(f"{what} is read-only")
    if any(np.may_share_memory(out, x) for x in inputs):
        raise ConfigError(f"{what} must not share memory with an input")
    return out
