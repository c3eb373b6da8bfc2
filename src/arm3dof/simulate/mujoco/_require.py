"""The ``mujoco`` module, or a one-line :class:`~arm3dof.exceptions.ConfigError` saying
which extra to install (MuJoCo is optional: ``pip install "arm3dof[mujoco]"``)."""

from __future__ import annotations

from typing import Any

from ...exceptions import ConfigError

__all__ = ["MIN_VERSION", "mujoco"]

#: The oldest MuJoCo tested with everything used here (``MjSpec.compiler``, which 3.2.0 does
#: not have, and the ``mjDSBL_AUTORESET`` flag); 3.2.7, 3.3.0 and 4.2.0 pass the tests.
MIN_VERSION = (3, 2, 7)

try:
    import mujoco as _mujoco
except ImportError:
    raise ConfigError('the MuJoCo plant needs MuJoCo: pip install "arm3dof[mujoco]" '
                      "(Python >= 3.11)") from None


def _version(text: str) -> tuple[int, ...]:
    parts = []
    for p in text.split(".")[:3]:
        digits = "".join(c for c in p if c.isdigit())
        parts.append(int(digits or 0))
    return tuple(parts)


if _version(getattr(_mujoco, "__version__", "0")) < MIN_VERSION:
    raise ConfigError(f"the MuJoCo plant needs mujoco >= {'.'.join(map(str, MIN_VERSION))}, "
                      f"found {_mujoco.__version__}: pip install -U \"arm3dof[mujoco]\"")

mujoco: Any = _mujoco
