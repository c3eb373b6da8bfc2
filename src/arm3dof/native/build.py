"""Compiling the generated closed loop: the system C compiler, a cache, background builds.

A library is the generated C (:mod:`arm3dof.native.codegen`) with ``loop.c`` around it,
compiled once and cached under ``$ARM3DOF_CACHE`` (default ``~/.cache/arm3dof``) by the
digest of its source, so the same arm and controller configuration never compile twice. The
thesis arm's loop compiles in a few seconds; meanwhile (``background=True``) the caller
carries on with the NumPy path and a line on stderr says what is being built and, when it is
done, how long it took. Compilation runs at a lower priority (nice 10) so that it takes
only what the simulation leaves.
"""

from __future__ import annotations

import ctypes
import hashlib
import logging
import os
import shutil
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

__all__ = ["FLAGS", "Builds", "cache_dir", "compiler", "enabled"]

log = logging.getLogger(__name__)

_HERE = Path(__file__).parent
#: Compiler flags: no floating-point contraction, so the loop repeats the NumPy path's
#: arithmetic (rounding aside from libm); -O2 compiles large generated files quickly.
FLAGS = ("-O2", "-ffp-contract=off", "-fno-math-errno", "-shared", "-fPIC", "-pthread", "-w")


def enabled() -> bool:
    """False when ``ARM3DOF_NATIVE=0`` (everything then runs on the NumPy path)."""
    return os.environ.get("ARM3DOF_NATIVE", "1") != "0"


def cache_dir() -> Path:
    """Where compiled loops are kept (``$ARM3DOF_CACHE`` or ``~/.cache/arm3dof``)."""
    return Path(os.environ.get("ARM3DOF_CACHE", Path.home() / ".cache" / "arm3dof"))


def compiler() -> str | None:
    """The C compiler (``$CC``, cc, gcc or clang), or None if there is none."""
    for name in (os.environ.get("CC", ""), "cc", "gcc", "clang"):
        if name and shutil.which(name):
            return name
    return None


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
        cmd = [cc, *FLAGS, f"-DA3_NV={n}", f"-I{work}", str(_HERE / "loop.c"), "-o", str(tmp),
               "-lm"]
        nice = [] if not shutil.which("nice") else ["nice", "-n", "10"]
        proc = subprocess.run(nice + cmd, capture_output=True, text=True, check=False)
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
        self._running: dict[str, threading.Thread] = {}
        self._failed: dict[str, str] = {}

    @staticmethod
    def key(source: str) -> str:
        return _digest(source, (_HERE / "loop.c").read_bytes(), *FLAGS)

    def path(self, key: str) -> Path:
        return cache_dir() / f"loop-{key}.so"

    def get(self, source: str, n: int, what: str, wait: bool) -> ctypes.CDLL | None:
        """The library of ``source``: loaded from the cache, or compiled now (``wait``), or
        None while it compiles in the background (started here if it is not yet).

        Raises:
            RuntimeError: ``wait`` and the compilation failed (the message says why).
        """
        key = self.key(source)
        with self._lock:
            if key in self._libs:
                return self._libs[key]
            if key in self._failed:
                if wait:
                    raise RuntimeError(self._failed[key])
                return None
            path = self.path(key)
            if path.exists():
                return self._load(key, path)
            thread = self._running.get(key)
            if thread is None:
                thread = threading.Thread(target=self._build, args=(key, source, n, what),
                                          name=f"arm3dof-build-{key[:8]}", daemon=True)
                self._running[key] = thread
                thread.start()
        if not wait:
            return None
        thread.join()
        with self._lock:
            if key in self._failed:
                raise RuntimeError(self._failed[key])
            return self._load(key, self.path(key))

    def _load(self, key: str, path: Path) -> ctypes.CDLL:
        lib = ctypes.CDLL(str(path))
        lib.a3_loop.restype = ctypes.c_int
        self._libs[key] = lib
        return lib

    def _build(self, key: str, source: str, n: int, what: str) -> None:
        start = time.monotonic()
        print(f"arm3dof: compiling the native closed loop for {what} (once; NumPy meanwhile)",
              file=sys.stderr, flush=True)
        try:
            _compile(source, n, self.path(key))
        except (RuntimeError, OSError) as exc:
            with self._lock:
                self._failed[key] = str(exc)
            log.warning("native loop unavailable, using NumPy: %s", exc)
        else:
            print(f"arm3dof: native closed loop for {what} compiled in "
                  f"{time.monotonic() - start:.1f} s", file=sys.stderr, flush=True)
        finally:
            with self._lock:
                self._running.pop(key, None)

    def wait_all(self) -> None:
        """Wait for the builds under way (tests, and before a process exits)."""
        while True:
            with self._lock:
                threads = list(self._running.values())
            if not threads:
                return
            for t in threads:
                t.join()
