"""Robots: a URDF (bundled, example-robot-data, or a path) loaded into Pinocchio.

:mod:`.catalog` names the robots, :mod:`.urdf` reads and checks the untrusted file,
:mod:`.files` resolves its mesh and texture paths, :mod:`.build` builds and checks the
Pinocchio models, :mod:`.robot` holds the :class:`Robot`, and :mod:`.loader` ties them
together in :func:`load_robot` (its docstring gives the loading rules).
"""

from __future__ import annotations

from importlib import import_module
from typing import TYPE_CHECKING

from .catalog import BUNDLED_ROBOTS, ERD_ROBOTS, available_robots, bundled_urdf_dir

if TYPE_CHECKING:
    from .loader import load_robot
    from .robot import Robot

# the Pinocchio-backed names load on first use (PEP 562): listing the robots stays light
_LAZY = {"load_robot": ".loader", "Robot": ".robot"}

__all__ = ["BUNDLED_ROBOTS", "ERD_ROBOTS", "Robot", "available_robots", "bundled_urdf_dir",
           "load_robot"]


def __getattr__(name: str) -> object:
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(import_module(module, __name__), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
