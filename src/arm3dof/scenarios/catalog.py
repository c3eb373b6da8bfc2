"""Which scenarios ship with arm3dof: their directory and names, read without loading any
(the standard library only, so a command's parser can list them at start-up, and one
malformed file there breaks only the command that uses it)."""

from __future__ import annotations

from importlib import resources
from pathlib import Path

__all__ = ["available_scenarios", "builtin_dir"]


def builtin_dir() -> Path:
    """The directory of the shipped scenario files (``*.toml``)."""
    return Path(str(resources.files(__package__ or "arm3dof.scenarios")))


def available_scenarios() -> list[str]:
    """Names of the scenarios shipped with arm3dof (the stems of ``*.toml`` there)."""
    return sorted(p.stem for p in builtin_dir().glob("*.toml"))
