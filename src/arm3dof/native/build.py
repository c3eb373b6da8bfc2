"""Compiling the generated closed loop: the system C compiler and a cache.

A library is the generated C (:mod:`arm3dof.native.codegen`) with ``loop.c`` around it,
compiled once and cached under ``$ARM3DOF_CACHE`` (default ``~/.cache/arm3dof``) by the
digest of its source, so the same arm and controller configuration never compile twice.
Measured on the 2-core development machine: 0.3–1.2 s for the thesis arm's laws, 1.3–3.3 s
for a 6- or 7-joint arm. A line on stderr says what is compiled and, when it is done, how
long it took; nothing is printed when the library is cached. The compiler runs at nice 10.
"""

from __future__ import annotations

import ctypes
import functools
import hashlib
import logging
import os
import shutil
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Callable
from pathlib import Path

__all__ = ["FLAGS", "Builds", "cache_dir", "casadi_version", "compiler", "enabled"]

log = logging.getLogger(__name__)

_HERE = Path(__file__).parent
#: Compiler flags: no floating-point contraction, so the loop repeats the NumPy path's
#: arithmetic (rounding aside from libm); -O2 compiles large generated files quickly;
#: -march=native for this machine's vector width (the CPU is part of the cache key).
FLAGS = ("-O2", "-march=native", "-ffp-contract=off", "-fno-math-errno", "-shared", "-fPIC",
         "-pthread", "-w")


def enabled() -> bool:
    """False when ``ARM3DOF_NATIVE=0`` (everything then runs on the NumPy path)."""
    return os.environ.get("ARM3DOF_NATIVE", "1") != "0"


def cache_dir() -> Path:
    """Where compiled loops are kept (``$ARM3DOF_CACHE`` or ``~/.cache/arm3dof``)."""
    return Path(os.environ.get("ARM3DOF_CACHE", Path.home() / ".cache" / "arm3dof"))


def casadi_version() -> str:
    """The installed CasADi's version ("" without CasADi), part of every cache key."""
    try:
        import casadi
    except ImportError:
        return ""
    return str(getattr(casadi, "__version__", ""))


@functools.lru_cache(maxsize=1)
def _cpu() -> str:
    """What -march=native compiles for: the CPU's model and flags (Linux), else the platform."""
    try:
        with open("/proc/cpuinfo") as f:
            text = f.read(65536)
    except OSError:
        import platform

        return platform.machine() + platform.processor()
    keep = [line for line in text.splitlines()
            if line.startswith(("model name", "flags", "Features", "CPU part"))]
    return "\n".join(dict.fromkeys(keep))


def compiler() -> str | None:
    """The C compiler (``$CC``, cc, gcc or clang), or None if there is none."""
    for name in (os.environ.get("CC", ""), "cc", "gcc", "clang"):
        if name and shutil.which(name):
            return name
    return None


@functools.lru_cache(maxsize=1)
def _driver() -> bytes:
    """``loop.c``'s text (read once)."""
    return (_HERE / "loop.c").read_bytes()


def _digest(*parts: str | bytes) -> str:
    h = hashlib.sha256()
    for p in parts:
        h.update(p.encode() if isinstance(p, str) else p)
        h.update(b"\0")
    return h.hexdigest()[:20]


def _compile(source: str, n: int, dest: Path) -> None:
    """Compile ``source`` + ``loop.c`` into ``dest`` (atomically), at nice 10."""
    cc = compiler()
    if cc is None:
        raise RuntimeError("no C compiler found (set CC)")
    dest.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="arm3dof-native-") as tmpdir:
        work = Path(tmpdir)
        (work / "a3_gen.c").write_text(source)
        tmp = work / "loop.so"
        cmd = [cc, *FLAGS, f"-DA3_NV={n}", f"-I{work}", str(_HERE / "loop.c"), "-o", str(tmp)]
        nice = [] if not shutil.which("nice") else ["nice", "-n", "10"]
        # with glibc's vector math (libmvec) where it links, else libm lane by lane
        proc = subprocess.run([*nice, *cmd, "-DA3_MVEC", "-lmvec", "-lm"], capture_output=True,
                              text=True, check=False)
        if proc.returncode != 0:
            proc = subprocess.run([*nice, *cmd, "-lm"], capture_output=True, text=True,
                                  check=False)
        if proc.returncode != 0:
            raise RuntimeError(f"compiling the native loop failed ({proc.returncode}): "
                               f"{proc.stderr.strip().splitlines()[-1:] or ''}")
        fd, staged = tempfile.mkstemp(dir=dest.parent, prefix=f".{dest.name}.")
        os.close(fd)
        try:
            shutil.copyfile(tmp, staged)
            os.chmod(staged, 0o755)
            os.replace(staged, dest)
        finally:
            Path(staged).unlink(missing_ok=True)


class Builds:
    """The process's compiled loops: loaded libraries, builds under way, failures."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._libs: dict[str, ctypes.CDLL] = {}
        self._building: dict[str, threading.Lock] = {}
        self._failed: dict[str, str] = {}

    @staticmethod
    def key(*parts: str | bytes) -> str:
        """The cache key of a loop: what it is generated from (``parts``), ``loop.c`` and the
        flags."""
        return _digest(*parts, _driver(), *FLAGS, _cpu())

    def path(self, key: str) -> Path:
        return cache_dir() / f"loop-{key}.so"

    def get(self, key: str, source: Callable[[], str], n: int, what: str) -> ctypes.CDLL:
        """The library ``key``: loaded, or from the cache, or generated (``source()``) and
        compiled now (announced on stderr with the time it took; one build at a time per
        key, across threads).

        Raises:
            RuntimeError: generating or compiling failed (the message says why; remembered).
        """
        with self._lock:
            if key in self._libs:
                return self._libs[key]
            if key in self._failed:
                raise RuntimeError(self._failed[key])
            lock = self._building.setdefault(key, threading.Lock())
        with lock:
            with self._lock:
                if key in self._libs:
                    return self._libs[key]
            path = self.path(key)
            if not path.exists():
                self._build(key, source, n, what)
            with self._lock:
                if key in self._failed:
                    raise RuntimeError(self._failed[key])
                return self._load(key, path)

    def _load(self, key: str, path: Path) -> ctypes.CDLL:
        lib = ctypes.CDLL(str(path))
        lib.a3_loop.restype = ctypes.c_int
        self._libs[key] = lib
        return lib

    def _build(self, key: str, source: Callable[[], str], n: int, what: str) -> None:
        start = time.monotonic()
        try:
            text = source()
        except ValueError as exc:  # the law does not trace: nothing to compile
            with self._lock:
                self._failed[key] = str(exc)
            return
        print(f"arm3dof: compiling the native closed loop for {what} (once)", file=sys.stderr,
              flush=True)
        try:
            _compile(text, n, self.path(key))
        except (RuntimeError, OSError) as exc:
            with self._lock:
                self._failed[key] = str(exc)
            log.warning("native loop unavailable, using NumPy: %s", exc)
        else:
            print(f"arm3dof: native closed loop for {what} compiled in "
                  f"{time.monotonic() - start:.1f} s", file=sys.stderr, flush=True)
