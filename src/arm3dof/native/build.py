"""Compiling the generated closed loop: the system C compiler and a cache that is trusted
like code.

A library is the generated C (:mod:`arm3dof.native.codegen`) with ``loop.c`` around it,
compiled once and cached. Its key is the SHA-256 of everything the bytes follow from and
nothing kept by hand: the generated source (its SHA-256), ``loop.c``, the compiler's
identity (its resolved path and ``--version``), the flags and the CPU (:meth:`Builds.key`).
A warm process need not generate the source to know that hash: the trace memo
(:mod:`.memo`) keeps it under the hash of what the source follows from, and a library found
that way runs its law once on the first sample against NumPy before it is used
(:meth:`Builds.get`'s ``check``; any difference, and the law is traced as before).

Where: :func:`~arm3dof.native.cache.cache_dir` (an absolute ``$ARM3DOF_CACHE``, else
``~/.cache/arm3dof``; a private temporary cache when those are empty, relative or could
let another user plant code, said in one line on stderr).

Trust: a build is compiled in a private temporary directory, copied to a temporary name in
the cache, loaded there and its description checked (``a3_nv()``, ``a3_lanes()``,
``a3_problem_size()`` and the key it was built for, ``a3_key()``); only then is it renamed
into place, with a sidecar file (``loop-KEY.json``) recording the key and the SHA-256 of
the library's bytes. A cached library is loaded only when the sidecar's key and hash match
its bytes (so a truncated file is rebuilt, never mapped: no SIGBUS) and, once loaded, its
description is checked again before any call; a mismatch rebuilds. A failed build (the
compiler fails, times out or writes an empty or unloadable file) is never cached.
Temporary files go on every exit (an exception, Ctrl-C); a compiler over its time budget
is killed with its children.

Measured on the 2-core development machine: 0.3–1.2 s for the thesis arm's laws, 1.3–3.3 s
for a 6- or 7-joint arm. A line on stderr says what is compiled and, when it is done, how
long it took; nothing is printed when the library is cached. The compiler runs at nice 10.
"""

from __future__ import annotations

import ctypes
import functools
import hashlib
import json
import logging
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Callable, Hashable
from pathlib import Path

from .cache import cache_dir, fallback, file_reason, unsafe_reason
from .interface import PROBLEM

__all__ = ["COMPILE_SECONDS", "FLAGS", "MAX_SOURCE_BYTES", "Builds", "cache_dir",
           "casadi_version", "compiler", "compiler_identity", "enabled", "unsafe_reason"]
# cache_dir and unsafe_reason live in .cache; re-exported here, where callers found them

log = logging.getLogger(__name__)

_HERE = Path(__file__).parent
#: Compiler flags: no floating-point contraction, so the loop repeats the NumPy path's
#: arithmetic (rounding aside from libm); -O2 compiles large generated files quickly;
#: -march=native for this machine's vector width (the CPU is part of the cache key).
FLAGS = ("-O2", "-march=native", "-ffp-contract=off", "-fno-math-errno", "-shared", "-fPIC",
         "-pthread", "-w")
#: Largest generated C source compiled [bytes] (Panda's largest law is ~0.4 MB); larger
#: runs on the NumPy path, with one line on stderr saying why.
MAX_SOURCE_BYTES = 32_000_000
#: Time budget of one compilation [s] (wall, both attempts); over it the compiler is
#: killed and the problem runs on the NumPy path.
COMPILE_SECONDS = 300.0


def enabled() -> bool:
    """False when ``ARM3DOF_NATIVE=0`` (everything then runs on the NumPy path)."""
    return os.environ.get("ARM3DOF_NATIVE", "1") != "0"


def casadi_version() -> str:
    """The installed CasADi's version ("" without CasADi)."""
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
    """The C compiler (``$CC``, cc, gcc or clang) as a resolved path, or None (looked up
    once per ``CC`` and ``PATH``, if the file found is still there)."""
    found = _compiler(os.environ.get("CC", ""), os.environ.get("PATH", ""))
    if found is not None and not os.path.isfile(found):
        _compiler.cache_clear()
        found = _compiler(os.environ.get("CC", ""), os.environ.get("PATH", ""))
    return found


@functools.lru_cache(maxsize=8)
def _compiler(cc: str, path: str) -> str | None:
    for name in (cc, "cc", "gcc", "clang"):
        found = shutil.which(name, path=path) if name else None
        if found:
            return os.path.realpath(found)
    return None


@functools.lru_cache(maxsize=16)
def _identity(path: str, mtime_ns: int, size: int) -> str:
    try:
        proc = subprocess.run([path, "--version"], capture_output=True, text=True, timeout=30,
                              check=False, stdin=subprocess.DEVNULL)
        version = proc.stdout + proc.stderr
    except (OSError, subprocess.TimeoutExpired) as exc:
        version = f"({type(exc).__name__})"
    return f"{path}\n{mtime_ns} {size}\n{version}"


def compiler_identity(cc: str) -> str:
    """The compiler as part of a key: its resolved path, file stamp and ``--version``."""
    st = os.stat(cc)
    return _identity(cc, st.st_mtime_ns, st.st_size)


@functools.lru_cache(maxsize=1)
def _driver() -> bytes:
    """``loop.c``'s text (read once)."""
    return (_HERE / "loop.c").read_bytes()


def _sha256(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def _run(cmd: list[str], deadline: float) -> tuple[int, str]:
    """Run ``cmd`` in its own process group until ``deadline`` (monotonic); on a timeout or
    any exception (Ctrl-C) the whole group (the driver and cc1) is killed."""
    left = deadline - time.monotonic()
    if left <= 0:
        return -1, "over its time budget"
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            stdin=subprocess.DEVNULL, start_new_session=True)
    try:
        _, err = proc.communicate(timeout=left)
    except BaseException as exc:
        try:
            os.killpg(proc.pid, signal.SIGKILL)
        except OSError:
            pass
        proc.communicate()
        if isinstance(exc, subprocess.TimeoutExpired):
            return -1, f"the compiler ran over its {COMPILE_SECONDS:g} s budget"
        raise
    return proc.returncode, err


def _compile(source: str, n: int, key: str, work: Path) -> Path:
    """Compile ``source`` + ``loop.c`` for ``key`` in the private directory ``work``.

    Raises:
        RuntimeError: no compiler, it failed, ran over budget, or wrote an empty library.
    """
    cc = compiler()
    if cc is None:
        raise RuntimeError("no C compiler found (set CC)")
    (work / "a3_gen.c").write_text(source)
    out = work / "loop.so"
    cmd = [cc, *FLAGS, f"-DA3_NV={n}", f'-DA3_KEY="{key}"', f"-I{work}",
           str(_HERE / "loop.c"), "-o", str(out)]
    nice = [] if not shutil.which("nice") else ["nice", "-n", "10"]
    deadline = time.monotonic() + COMPILE_SECONDS
    # with glibc's vector math (libmvec) where it links, else libm lane by lane
    code, err = _run([*nice, *cmd, "-DA3_MVEC", "-lmvec", "-lm"], deadline)
    if code > 0:
        out.unlink(missing_ok=True)
        code, err = _run([*nice, *cmd, "-lm"], deadline)
    if code != 0:
        last = err.strip().splitlines()[-1:] or [""]
        raise RuntimeError(f"compiling the native loop failed ({code}): {last[0]}")
    if not out.is_file() or out.stat().st_size == 0:
        raise RuntimeError("the compiler reported success but wrote no library")
    return out


def _describe(lib: ctypes.CDLL, key: str, n: int) -> str:
    """What is wrong with the loaded ``lib`` for ``key`` on ``n`` joints, or ""."""
    from .interface import LANES

    try:
        nv, lanes, size, got = lib.a3_nv, lib.a3_lanes, lib.a3_problem_size, lib.a3_key
    except AttributeError as exc:
        return f"it is not an arm3dof loop ({exc})"
    for f in (nv, lanes, size):
        f.restype, f.argtypes = ctypes.c_int, []
    got.restype, got.argtypes = ctypes.c_char_p, []
    raw = got()
    if raw is None or raw.decode(errors="replace") != key:
        return "it was built for another problem (its key differs)"
    if nv() != n:
        return f"it is for {nv()} joints, not {n}"
    if lanes() != LANES:
        return f"it has {lanes()} lanes, not {LANES}"
    if size() != ctypes.sizeof(PROBLEM.ctypes_type()):
        return "its problem struct differs from this arm3dof's"
    lib.a3_loop.restype = ctypes.c_int
    lib.a3_loop.argtypes = [ctypes.POINTER(PROBLEM.ctypes_type())]
    return ""


class Builds:
    """The process's compiled loops: loaded libraries, keys of the configurations already
    generated in this process (an in-process memo: the tracing is not repeated), builds
    under way, failures."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._libs: dict[str, ctypes.CDLL] = {}
        self._keys: dict[Hashable, str] = {}
        self._building: dict[Hashable, threading.Lock] = {}
        self._failed: dict[Hashable, str] = {}

    @staticmethod
    def key(source: str, n: int) -> str:
        """The cache key of the loop of ``source`` on ``n`` joints (:meth:`key_of` its
        SHA-256)."""
        return Builds.key_of(_sha256(source.encode()), n)

    @staticmethod
    def key_of(source_sha256: str, n: int) -> str:
        """The cache key of the loop of the source of SHA-256 ``source_sha256`` on ``n``
        joints: SHA-256 of that hash, ``loop.c``, the compiler's identity, the flags and
        the CPU."""
        cc = compiler()
        h = hashlib.sha256()
        for part in (source_sha256, _driver(), compiler_identity(cc) if cc else "",
                     *FLAGS, f"-DA3_NV={n}", _cpu()):
            h.update(part.encode() if isinstance(part, str) else part)
            h.update(b"\0")
        return h.hexdigest()

    @staticmethod
    def path(key: str) -> Path:
        """Where the library of ``key`` is cached (:func:`cache_dir`)."""
        return cache_dir() / f"loop-{key[:32]}.so"

    def get(self, memo: Hashable, source: Callable[[], str], n: int, what: str,
            trace: Callable[[], str | None] | None = None,
            check: Callable[[ctypes.CDLL], str] | None = None) -> ctypes.CDLL:
        """The library of the configuration ``memo``: loaded in this process, or from the
        cache (verified), or generated (``source()``) and compiled now (announced on stderr
        with the time it took; one build at a time per configuration, across threads).

        ``trace()``: the configuration's key across processes (:mod:`.memo`), or None. With
        one, a library the memo names for it is loaded without calling ``source()`` when
        ``check(lib)`` finds nothing wrong (it returns why not, "" when all is right); else,
        and after every ``source()``, the memo is brought up to date once the library is had.

        Raises:
            RuntimeError: generating or compiling failed (the message says why; remembered
                for ``memo`` in this process).
        """
        with self._lock:
            lib = self._libs.get(self._keys.get(memo, ""))
            if lib is not None:
                return lib
            if memo in self._failed:
                raise RuntimeError(self._failed[memo])
            lock = self._building.setdefault(memo, threading.Lock())
        with lock:
            with self._lock:
                lib = self._libs.get(self._keys.get(memo, ""))
                if lib is not None:
                    return lib
                if memo in self._failed:
                    raise RuntimeError(self._failed[memo])
            try:
                tkey = _guarded(trace)
                lib, key = self._remembered(tkey, check, n)
                if lib is None:
                    lib, key = self._obtain(source, n, what, tkey)
            except RuntimeError as exc:
                with self._lock:
                    self._failed[memo] = str(exc)
                raise
            with self._lock:
                self._keys[memo] = key
                self._libs[key] = lib
            return lib

    def _remembered(self, tkey: str | None, check: Callable[[ctypes.CDLL], str] | None,
                    n: int) -> tuple[ctypes.CDLL | None, str]:
        """The library the trace memo names for the trace key ``tkey``, verified and
        checked, or (None, "") (then the law is traced)."""
        from . import memo

        hit = memo.lookup(tkey, n) if tkey else None
        if hit is None or hit[1] > MAX_SOURCE_BYTES:
            return None, ""
        key = self.key_of(hit[0], n)
        with self._lock:
            lib = self._libs.get(key)
        if lib is None:
            lib = _load_cached(self._where(key), key, n)
        if lib is None:
            return None, ""
        try:
            why = check(lib) if check is not None else ""
        except Exception as exc:  # noqa: BLE001 - a law's code at the probe: re-trace
            why = f"{type(exc).__name__}: {exc}"
        if why:
            log.info("the cached native loop fails its first-sample check (%s); tracing", why)
            return None, ""
        return lib, key

    def _where(self, key: str) -> Path:
        """:meth:`path`, or the private cache's when a file there is not trustworthy."""
        path = self.path(key)
        for p in (path, _sidecar(path)):
            why = file_reason(p) if os.path.lexists(p) else ""
            if why:  # a file in our own cache that another user could have written
                return fallback(str(path.parent), why) / path.name
        return path

    def _obtain(self, source: Callable[[], str], n: int, what: str,
                tkey: str | None = None) -> tuple[ctypes.CDLL, str]:
        lib, key, text = self._traced(source, n, what)
        if tkey:  # only now: a failed trace or build is never remembered
            from . import memo

            memo.record(tkey, _sha256(text.encode()), len(text), n)
        return lib, key

    def _traced(self, source: Callable[[], str], n: int,
                what: str) -> tuple[ctypes.CDLL, str, str]:
        try:
            text = source()
        except ValueError as exc:  # the law does not trace: nothing to compile
            raise RuntimeError(str(exc)) from None
        if len(text) > MAX_SOURCE_BYTES:
            why = (f"the generated C for {what} is {len(text) / 1e6:.1f} MB, over the "
                   f"{MAX_SOURCE_BYTES / 1e6:g} MB budget")
            print(f"arm3dof: warning: {why}; using NumPy", file=sys.stderr, flush=True)
            raise RuntimeError(why)
        key = self.key(text, n)
        with self._lock:
            if key in self._libs:
                return self._libs[key], key, text
        path = self._where(key)
        lib = _load_cached(path, key, n)
        if lib is not None:
            return lib, key, text
        return self._build(text, key, n, what, path), key, text

    def _build(self, text: str, key: str, n: int, what: str, path: Path) -> ctypes.CDLL:
        start = time.monotonic()
        print(f"arm3dof: compiling the native closed loop for {what} (once)", file=sys.stderr,
              flush=True)
        staged: list[Path] = []
        try:
            with tempfile.TemporaryDirectory(prefix="arm3dof-native-") as tmpdir:
                built = _compile(text, n, key, Path(tmpdir))
                data = built.read_bytes()
            lib = _stage_and_load(data, key, n, path, staged)
        except (RuntimeError, OSError) as exc:
            print(f"arm3dof: warning: the native loop for {what} is unavailable, using NumPy: "
                  f"{exc}", file=sys.stderr, flush=True)
            raise RuntimeError(str(exc)) from None
        finally:
            for p in staged:
                p.unlink(missing_ok=True)
        print(f"arm3dof: native closed loop for {what} compiled in "
              f"{time.monotonic() - start:.1f} s", file=sys.stderr, flush=True)
        return lib


def _guarded(trace: Callable[[], str | None] | None) -> str | None:
    """``trace()``, None when there is none or it raises (the law is then traced)."""
    if trace is None:
        return None
    try:
        return trace()
    except Exception as exc:  # noqa: BLE001 - whatever a law instance holds
        log.info("no trace key (%s: %s)", type(exc).__name__, exc)
        return None


def _sidecar(path: Path) -> Path:
    return path.with_suffix(".json")


def _load_cached(path: Path, key: str, n: int) -> ctypes.CDLL | None:
    """The cached library at ``path`` if its sidecar names ``key`` and the SHA-256 of its
    bytes, both files are ours and its description is right; else None (rebuild)."""
    side = _sidecar(path)
    if not (os.path.lexists(path) and os.path.lexists(side)):
        return None
    if file_reason(path) or file_reason(side):
        return None
    try:
        meta = json.loads(side.read_text())
        data = path.read_bytes()
    except (OSError, ValueError):
        return None
    if not isinstance(meta, dict) or meta.get("key") != key or \
            meta.get("sha256") != _sha256(data):
        return None
    try:
        lib = ctypes.CDLL(str(path))
    except OSError:
        return None
    return lib if not _describe(lib, key, n) else None


def _stage_and_load(data: bytes, key: str, n: int, path: Path,
                    staged: list[Path]) -> ctypes.CDLL:
    """Write ``data`` under a temporary name beside ``path``, load it, check its
    description, then rename it (and its sidecar) into place. Temporary names are appended
    to ``staged`` for the caller to remove.

    Raises:
        RuntimeError: it does not load or describes itself wrongly (nothing is cached).
    """
    folder = path.parent
    fd, name = tempfile.mkstemp(dir=folder, prefix=f".{path.name}.")
    staged.append(Path(name))
    with os.fdopen(fd, "wb") as f:
        f.write(data)
    os.chmod(name, 0o700)
    try:
        lib = ctypes.CDLL(name)
    except OSError as exc:
        raise RuntimeError(f"the compiled library does not load ({exc})") from None
    why = _describe(lib, key, n)
    if why:
        raise RuntimeError(f"the compiled library is wrong: {why}")
    fd, side = tempfile.mkstemp(dir=folder, prefix=f".{path.name}.json.")
    staged.append(Path(side))
    with os.fdopen(fd, "w") as f:
        json.dump({"key": key, "sha256": _sha256(data), "nv": n}, f)
    os.chmod(side, 0o600)
    os.replace(name, path)
    os.replace(side, _sidecar(path))
    return lib
