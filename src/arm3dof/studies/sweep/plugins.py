"""Which controller plug-ins a sweep loads, and whether a resume may load them.

A plug-in (``FILE.py:Class`` or ``package.module:Class``) is code: importing it runs it. A
sweep records each plug-in's *source* (the spec that loads it again) and the SHA-256 of
its file. A resume reads those from ``sweep.json``, which is data — a directory someone
sent can name any file — so it imports a plug-in only when the user names it again
(``--controllers FILE.py:Class``) or says the sweep's plug-ins may run
(``--trust-plugins``), and in both cases only when the file still has the recorded
SHA-256. Registered names (the built-in laws) and the entry points of installed packages
(group ``arm3dof.controllers``) are installed code and load without asking.
"""

from __future__ import annotations

import hashlib
import sys
from collections.abc import Iterable, Mapping, Sequence
from importlib.metadata import entry_points
from pathlib import Path

from ...controllers import Controller
from ...controllers.registry import ENTRY_POINT_GROUP
from ...exceptions import ConfigError

__all__ = ["check_plugins", "plugin_digests", "plugin_file", "source_of_spec"]


def _installed() -> set[str]:
    """The ``module:Class`` values of the installed entry points (read from metadata; no
    plug-in is imported)."""
    return {ep.value for ep in entry_points(group=ENTRY_POINT_GROUP)}


def _is_file(where: str) -> bool:
    return where.endswith(".py") or "/" in where or "\\" in where


def source_of_spec(spec: str) -> str | None:
    """The source a controller spec loads (what :attr:`Controller.source` will read),
    without importing anything: ``/abs/file.py:Class`` for a file, the spec for a module,
    None for a registered name."""
    spec = spec.strip()
    if ":" not in spec:
        return None
    where, _, cls = spec.rpartition(":")
    if _is_file(where):
        return f"{Path(where).expanduser().resolve()}:{cls}"
    return spec


def plugin_file(source: str) -> Path | None:
    """The file a plug-in source names (a file source), else None."""
    where = source.rpartition(":")[0]
    return Path(where) if ":" in source and _is_file(where) else None


def _sha256(path: Path) -> str:
    try:
        return hashlib.sha256(path.read_bytes()).hexdigest()
    except OSError as exc:
        raise ConfigError(f"cannot read the plug-in file {path}: {exc.strerror or exc}"
                          ) from None


def plugin_digests(classes: Iterable[type[Controller]]) -> dict[str, str]:
    """Source -> SHA-256 of the file, for every class loaded from a file or a module (a
    module without a file, e.g. a namespace, records ``""``)."""
    out: dict[str, str] = {}
    for cls in classes:
        source = getattr(cls, "source", "") or cls.name
        if ":" not in source:
            continue
        path = plugin_file(source)
        if path is None:
            module = sys.modules.get(cls.__module__)
            file = getattr(module, "__file__", None)
            path = Path(file) if file else None
        out[source] = _sha256(path) if path is not None else ""
    return out


def check_plugins(sources: Sequence[str], digests: Mapping[str, str],
                  named: Sequence[str] | None, trust: bool, where: str) -> None:
    """Refuse, before anything is imported, a resume that would run a plug-in the user did
    not name, or a plug-in file whose bytes changed since the sweep started.

    Args:
        sources: the sweep's controller sources (``sweep.json``).
        digests: source -> SHA-256 of its file, as the sweep recorded them.
        named: the controller specs the user gave for the resume (None: none).
        trust: the user allowed the sweep's own plug-ins (``--trust-plugins``).
        where: the sweep's directory (for the messages).

    Raises:
        ConfigError: one line: which file would run and how to allow it, a named
            controller the sweep does not use, or a plug-in file that changed.
    """
    given = {s for s in (source_of_spec(n) for n in (named or ())) if s is not None}
    plugins = [s for s in sources if ":" in s]
    extra = sorted(given - set(plugins))
    if extra:
        raise ConfigError(f"--resume {where}: the sweep does not use {extra[0]} (its "
                          f"controllers: {', '.join(sources)})")
    installed = _installed() if plugins else set()
    for source in plugins:
        if source in given or trust or source in installed:
            continue
        path = plugin_file(source)
        what = f"the plug-in file {path}" if path else f"the module {source.rpartition(':')[0]}"
        raise ConfigError(f"--resume {where} would execute {what} (named in its sweep.json, "
                          f"not by you); name it with --controllers {source}, or pass "
                          "--trust-plugins to run the sweep's plug-ins")
    for source in plugins:
        path = plugin_file(source)
        if path is None:
            continue  # a module's file is compared after import (its digest in the plan)
        if not path.is_file():
            raise ConfigError(f"--resume {where}: the plug-in file {path} is gone")
        if _sha256(path) != digests.get(source):
            raise ConfigError(f"--resume {where}: the plug-in file {path} changed since the "
                              "sweep started (its SHA-256 differs); its chunks would mix two "
                              "laws: start a new sweep")
