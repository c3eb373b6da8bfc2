"""A memo across processes: from what a law's generated C follows from to that C's hash.

The library cache (:mod:`.build`) is keyed by the SHA-256 of the generated C, so without
this memo every process traces the law and the plant step on CasADi symbols (0.2 s on the
thesis arm, 0.4-0.5 s on Panda) only to learn which library it already has. The memo maps
a *trace key* — the SHA-256 of everything the tracing reads — to the SHA-256 and size of
the C it produced; a warm process looks the library up by that hash and skips the trace.

The trace key (:func:`trace_key`) is made of

* the memo's format, arm3dof's version, Python's, NumPy's and Pinocchio's, and CasADi's
  installed files (names, sizes, times: it is not imported for this);
* the SHA-256 of every ``*.py`` and ``*.c`` file of the parts of arm3dof the generator and
  the laws can use (:data:`_HASHED`: the native loop's layer and those below it, which is
  all they may import; any edit there re-traces);
* the law, a built-in one (its classes all in those parts of arm3dof): its class's module
  and name and those of its bases, their methods by compiled code and their plain
  attributes by value, and each instance attribute but the loop's inputs, by value (what
  the in-process memo of :mod:`.loop` compares);
* the arm: the controller model's kinematic structure and inertial parameters (folded into
  the C), the plant's zero-parameter pattern, the friction law and its boundary layer, the
  joint count.

No key is made (the law is traced in every process, as before the memo) for a plug-in —
any class outside arm3dof: what its module reads (the modules it imports and what they
import, objects among its globals, files, the environment) cannot be pinned down, and a
fingerprint of its own file and direct imports ran a stale library when a module two
imports away changed — nor when an instance attribute cannot be compared by value.

An entry (``trace-KEY.json`` in :func:`~.cache.cache_dir`, beside the libraries) is trusted
like them: it is read only when it is a regular file of this user that nobody else can
write, and used only when it names the trace key asked for and its own SHA-256 over its
fields matches (a truncated or edited entry is ignored, and the law traced). It is written
under a temporary name, mode 0600, then renamed into place, and only after the library was
had (a failed trace or build is never recorded). Even then the library is not trusted
blindly: :mod:`.loop` runs its law on the first sample and compares it with the NumPy law
before any use (:func:`~.codegen.check_law`); a difference re-traces.
"""

from __future__ import annotations

import abc
import functools
import hashlib
import json
import os
import sys
import tempfile
import types
from pathlib import Path
from typing import Any

from .cache import cache_dir, file_reason

__all__ = ["FORMAT", "NOT_CONFIG", "UNPLAIN", "has_unplain", "lookup", "package_digest", "plain",
           "record", "trace_key"]

#: the memo's format (part of every key: a change of what an entry means starts afresh)
FORMAT = "arm3dof-trace-memo 1"
_PACKAGE = Path(__file__).resolve().parents[1]
UNPLAIN = object()
#: instance attributes that are inputs of the loop or not part of the law
NOT_CONFIG = frozenset({"model", "gains", "batch", "state", "ops", "h", "eps", "n"})


def plain(x: Any) -> Any:
    """``x`` as a hashable memo part, :data:`UNPLAIN` for a value that cannot be compared
    by value (an object of its own), None for what cannot shape a law (functions, ...)."""
    import numpy as np

    if isinstance(x, np.ndarray):
        return (x.dtype.str, x.shape, x.tobytes())
    if x is None or isinstance(x, bool | int | float | str | bytes | np.generic):
        return x
    if isinstance(x, tuple | list | frozenset | set):
        return tuple(plain(v) for v in (sorted(x, key=repr) if isinstance(x, set | frozenset)
                                        else x))
    if isinstance(x, dict):
        return tuple(sorted((str(k), plain(v)) for k, v in x.items()))
    if callable(x) or isinstance(x, type):
        return None
    return UNPLAIN


def has_unplain(x: Any) -> bool:
    """Whether :data:`UNPLAIN` is anywhere in the nested tuple ``x``."""
    if x is UNPLAIN:
        return True
    return isinstance(x, tuple) and any(has_unplain(v) for v in x)


#: the parts of arm3dof a law and the generator can use: the native loop's layer and those
#: below it (nothing imports upward: tests/test_layout.py)
_HASHED = ("exceptions.py", "version.py", "util", "theory", "robots", "presets", "outputs",
           "model", "controllers", "thesis", "native")


@functools.lru_cache(maxsize=1)
def package_digest() -> str:
    """SHA-256 over the relative path and bytes of every ``*.py`` and ``*.c`` file of the
    arm3dof parts in :data:`_HASHED` (~110 files, ~0.5 MB: a few ms)."""
    files: list[str] = []
    for part in _HASHED:
        top = _PACKAGE / part
        if top.is_file():
            files.append(str(top))
        for folder, dirs, names in os.walk(top):
            dirs[:] = [d for d in dirs if d != "__pycache__"]
            files += [os.path.join(folder, f) for f in names if f.endswith((".py", ".c"))]
    h = hashlib.sha256()
    for name in sorted(files):
        h.update(os.path.relpath(name, _PACKAGE).encode() + b"\0")
        with open(name, "rb") as f:
            h.update(f.read())
        h.update(b"\0")
    return h.hexdigest()


@functools.lru_cache(maxsize=1)
def _versions() -> tuple[str, ...]:
    import numpy as np
    import pinocchio as pin

    from ..version import __version__

    return (FORMAT, __version__, sys.version, np.__version__, _casadi(),
            str(getattr(pin, "__version__", "")))


def _casadi() -> str:
    """CasADi as it is installed, without importing it (a warm process need not): the path
    of its package and the name, size and modification time of its core library, its
    extension module and its Python files; "" without CasADi."""
    import importlib.util

    spec = importlib.util.find_spec("casadi")
    if spec is None or not spec.origin:
        return ""
    folder = Path(spec.origin).parent
    stamps = [str(folder)]
    with os.scandir(folder) as it:
        for e in sorted(it, key=lambda e: e.name):
            if e.name.startswith(("libcasadi.", "_casadi")) or e.name.endswith(".py"):
                st = e.stat()
                stamps.append(f"{e.name} {st.st_size} {st.st_mtime_ns}")
    return "\n".join(stamps)


def _builtin(c: type) -> bool:
    """Whether class ``c`` is defined in the parts of arm3dof whose files are hashed
    (:data:`_HASHED`)."""
    parts = c.__module__.split(".")
    return parts[0] == "arm3dof" and len(parts) > 1 and (
        parts[1] in _HASHED or f"{parts[1]}.py" in _HASHED)


def _code(co: types.CodeType, depth: int = 0) -> tuple[Any, ...]:
    """A compiled function's code without its line numbers (constants recursed, sets
    sorted: the same in every process)."""
    consts: list[Any] = []
    for c in co.co_consts:
        if isinstance(c, types.CodeType):
            consts.append(_code(c, depth + 1) if depth < 20 else "deep")
        elif isinstance(c, frozenset):
            consts.append(tuple(sorted(map(repr, c))))
        else:
            consts.append(repr(c))
    return (co.co_code, co.co_names, co.co_varnames, co.co_freevars, tuple(consts))


def _function(f: Any) -> Any:
    """A function by its code, defaults and the plain values of its closure; None when
    ``f`` is not a Python function."""
    f = getattr(f, "__func__", f)  # staticmethod, classmethod, bound method
    if isinstance(f, property):
        return tuple(_function(g) for g in (f.fget, f.fset, f.fdel))
    if not isinstance(f, types.FunctionType):
        inner = getattr(f, "__wrapped__", None)  # functools.wraps, cache, lru_cache
        return None if inner is None or inner is f else ("wrapped", _function(inner))
    cells = tuple(_function(c.cell_contents) or plain(c.cell_contents)
                  if c.cell_contents is not f else "self" for c in (f.__closure__ or ()))
    return (f.__module__, f.__qualname__, _code(f.__code__), plain(f.__defaults__),
            plain(f.__kwdefaults__), cells)


def _class_body(c: type) -> Any:
    """A class's functions by code and its plain attributes by value."""
    out: list[Any] = []
    for k, v in sorted(vars(c).items()):
        if k in ("__dict__", "__weakref__", "__doc__", "__module__", "__qualname__"):
            continue
        fn = _function(v)
        if fn is not None:
            out.append((k, fn))
        else:
            p = plain(v)
            if p is not None and not has_unplain(p):
                out.append((k, p))
    return tuple(out)


def _law(ctrl: Any) -> Any:
    """The law's part of the trace key (module docstring), or None when it cannot be
    pinned down: a class outside arm3dof (a plug-in) or an instance attribute that cannot
    be compared by value."""
    if not all(_builtin(c) for c in type(ctrl).__mro__ if c not in (object, abc.ABC)):
        return None  # what a plug-in's module reads is not ours to pin down: traced
    own = []
    for k, v in sorted(vars(ctrl).items()):
        if k in NOT_CONFIG or k.startswith("_df"):
            continue
        p = plain(v)
        if p is None and v is not None or has_unplain(p):
            return None  # a function or an object held by the instance
        own.append((k, p))
    classes = tuple((c.__module__, c.__qualname__, _class_body(c))
                    for c in type(ctrl).__mro__ if c is not object)
    return (tuple(own), classes)


def trace_key(ctrl: Any, *rest: Any) -> str | None:
    """The SHA-256 of everything ``ctrl``'s generated closed loop follows from (module
    docstring), with ``rest`` (the arm's part, bytes and plain values); None when the law
    cannot be pinned down (then it is traced)."""
    law = _law(ctrl)
    if law is None:
        return None
    h = hashlib.sha256()
    for part in (*_versions(), package_digest(), repr(law), *map(repr, rest)):
        h.update(part.encode())
        h.update(b"\0")
    return h.hexdigest()


def _path(key: str) -> Path:
    return cache_dir() / f"trace-{key[:32]}.json"


def _seal(key: str, source: str, size: int, n: int) -> str:
    return hashlib.sha256(f"{FORMAT}\0{key}\0{source}\0{size}\0{n}".encode()).hexdigest()


def lookup(key: str, n: int) -> tuple[str, int] | None:
    """``(SHA-256 of the generated C, its size [bytes])`` recorded for the trace ``key`` on
    ``n`` joints, or None (no entry, not ours, another key, corrupt)."""
    path = _path(key)
    try:
        if not os.path.lexists(path) or file_reason(path):
            return None
        meta = json.loads(path.read_text())
    except (OSError, ValueError):
        return None
    if not isinstance(meta, dict):
        return None
    source, size = meta.get("source"), meta.get("bytes")
    if meta.get("key") != key or meta.get("nv") != n or not isinstance(source, str) \
            or not isinstance(size, int) or meta.get("sha256") != _seal(key, source, size, n):
        return None
    return source, size


def record(key: str, source: str, size: int, n: int) -> None:
    """Record that the trace ``key`` on ``n`` joints gave C of SHA-256 ``source`` and
    ``size`` bytes (atomically, mode 0600; a failure to write is ignored: the next process
    traces again)."""
    path = _path(key)
    entry = {"key": key, "source": source, "bytes": size, "nv": n,
             "sha256": _seal(key, source, size, n)}
    name = ""
    try:
        fd, name = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.")
        with os.fdopen(fd, "w") as f:
            json.dump(entry, f)
        os.chmod(name, 0o600)
        os.replace(name, path)
        name = ""
    except OSError:
        pass
    finally:
        if name:
            Path(name).unlink(missing_ok=True)
