"""Compiling an exported controller with the system C compiler, in private temporary
directories (nothing is cached on disk: a build is a second or two, and an uncached library
cannot be replaced by another user between runs).

:func:`load_library` builds a shared library of C sources and loads it (memoised in this
process by the SHA-256 of the sources and flags); :func:`build_program` builds an executable
into a directory the caller owns. The compiler is :func:`arm3dof.native.build.compiler`.
"""

from __future__ import annotations

import ctypes
import hashlib
import subprocess
import tempfile
from collections.abc import Mapping, Sequence
from pathlib import Path

from .law import ExportError

__all__ = ["FLAGS", "STRICT", "build_program", "compile_check", "load_library"]

#: flags of arm3dof's own builds of an exported controller: no contraction (the native
#: loop's arithmetic), no errno from libm
FLAGS = ("-O2", "-ffp-contract=off", "-fno-math-errno")
#: what the exported source must compile with, warning-free
STRICT = ("-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", "-pedantic")
_TIMEOUT = 300.0
_LIBS: dict[str, ctypes.CDLL] = {}


def _cc() -> str:
    from ..native.build import compiler

    cc = compiler()
    if cc is None:
        raise ExportError("no C compiler found (set CC)")
    return cc


def _compile(cmd: list[str]) -> None:
    try:
        proc = subprocess.run(cmd, capture_output=True, text=True, timeout=_TIMEOUT,
                              check=False, stdin=subprocess.DEVNULL)
    except subprocess.TimeoutExpired:
        raise ExportError(f"the compiler ran over its {_TIMEOUT:g} s budget") from None
    if proc.returncode != 0:
        first = (proc.stderr.strip().splitlines() or [""])[0]
        raise ExportError(f"compiling failed ({proc.returncode}): {first}")


def _write(folder: Path, files: Mapping[str, str]) -> list[str]:
    for name, text in files.items():
        (folder / name).write_text(text)
    return [str(folder / name) for name in files if name.endswith(".c")]


def load_library(files: Mapping[str, str], flags: Sequence[str] = FLAGS) -> ctypes.CDLL:
    """The shared library of ``files`` (name -> text; the ``.c`` ones are compiled),
    built in a temporary directory and loaded.

    Raises:
        ExportError: no compiler, or it failed.
    """
    h = hashlib.sha256()
    for part in (*sorted(files.items()), *flags):
        h.update(repr(part).encode())
    key = h.hexdigest()
    if key in _LIBS:
        return _LIBS[key]
    with tempfile.TemporaryDirectory(prefix="arm3dof-export-") as tmp:
        folder = Path(tmp)
        sources = _write(folder, files)
        out = folder / "lib.so"
        _compile([_cc(), *flags, "-shared", "-fPIC", f"-I{folder}", *sources, "-o", str(out),
                  "-lm"])
        lib = ctypes.CDLL(str(out))  # the mapping outlives the file
    _LIBS[key] = lib
    return lib


def build_program(folder: Path, sources: Sequence[Path], out: Path,
                  flags: Sequence[str] = FLAGS, libs: Sequence[str] = ("-lm",)) -> Path:
    """Compile ``sources`` (with ``-I`` ``folder``) into the executable ``out``.

    Raises:
        ExportError: no compiler, or it failed.
    """
    _compile([_cc(), *flags, f"-I{folder}", *map(str, sources), "-o", str(out), *libs])
    return out


def compile_check(folder: Path, flags: Sequence[str] = STRICT) -> None:
    """Compile ``folder``'s ``arm3dof_controller.c`` to an object with ``flags`` (the
    strict set by default), into a temporary file.

    Raises:
        ExportError: it does not compile warning-free (the first message).
    """
    with tempfile.TemporaryDirectory(prefix="arm3dof-check-") as tmp:
        _compile([_cc(), *flags, "-c", str(folder / "arm3dof_controller.c"), "-o",
                  str(Path(tmp) / "c.o")])
