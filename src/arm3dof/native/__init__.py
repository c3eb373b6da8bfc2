"""The native plant step: one control period of RK4 for a whole batch in one C++ call.

The simulator's plant integration spends most of its time in Python between Pinocchio
calls (about ten NumPy operations per RK4 stage). ``plant.cpp`` beside this file does the
same RK4 step — torque held, friction inside each stage, same arithmetic order — with
Pinocchio's own ABA template compiled from the installed Pinocchio headers, looping over the
batch with OpenMP. The Python path stays the reference: the tests check that both agree.

The library is compiled on first use with the system C++ compiler (``c++``/``g++``) against
the headers of the ``pin``, ``cmeel-boost`` and ``cmeel-eigen`` wheels, and cached under
``$ARM3DOF_CACHE`` (default ``~/.cache/arm3dof``), keyed by a hash of the source, the
Pinocchio version and the flags. Compiling takes one to two minutes; if it is not possible
the simulator falls back to the NumPy path (``available()`` says which).
"""

from __future__ import annotations

import ctypes
import hashlib
import logging
import os
import shutil
import subprocess
import sys
import sysconfig
import tempfile
import threading
from pathlib import Path

import numpy as np
import pinocchio as pin

__all__ = ["NativePlant", "available", "build", "is_built", "library_path"]

log = logging.getLogger(__name__)

_SOURCE = Path(__file__).with_name("plant.cpp")
_FLAGS = [
    "-O3", "-march=native", "-ffp-contract=off", "-std=c++17", "-fopenmp", "-shared",
    "-fPIC", "-DNDEBUG", "-DBOOST_MPL_LIMIT_LIST_SIZE=30", "-DBOOST_MPL_LIMIT_VECTOR_SIZE=30",
    "-DBOOST_MPL_CFG_NO_PREPROCESSED_HEADERS", "-w",
]
_lock = threading.Lock()
_lib: ctypes.CDLL | None = None
_failed: str | None = None

_D = ctypes.POINTER(ctypes.c_double)
_I = ctypes.POINTER(ctypes.c_int)


def _prefix() -> Path | None:
    for root in {sysconfig.get_paths()["purelib"], sysconfig.get_paths()["platlib"]}:
        cand = Path(root) / "cmeel.prefix" / "include"
        if (cand / "pinocchio").is_dir():
            return cand
    return None


def _compiler() -> str | None:
    for name in (os.environ.get("CXX", ""), "c++", "g++", "clang++"):
        if name and shutil.which(name):
            return name
    return None


def library_path() -> Path:
    """Where the compiled library lives (it may not exist yet)."""
    key = hashlib.sha256(
        _SOURCE.read_bytes() + pin.__version__.encode() + " ".join(_FLAGS).encode()
        + sys.platform.encode()
    ).hexdigest()[:16]
    cache = Path(os.environ.get("ARM3DOF_CACHE", Path.home() / ".cache" / "arm3dof"))
    return cache / f"plant-{key}.so"


def is_built() -> bool:
    """True if the library for this source, Pinocchio and flags is already compiled."""
    return library_path().exists()


def build() -> Path:
    """Compile the library if needed (atomically; one to two minutes) and return its path.

    Raises:
        RuntimeError: no compiler, no Pinocchio/Eigen headers, or the compilation failed.
    """
    out = library_path()
    if out.exists():
        return out
    inc = _prefix()
    cxx = _compiler()
    if inc is None or not (inc / "eigen3" / "Eigen").is_dir():
        raise RuntimeError("Pinocchio/Eigen headers not found (install pin and cmeel-eigen)")
    if cxx is None:
        raise RuntimeError("no C++ compiler found (set CXX)")
    out.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=out.parent, prefix=".plant-", suffix=".so")
    os.close(fd)
    cmd = [cxx, *_FLAGS, f"-I{inc}", f"-I{inc / 'eigen3'}", str(_SOURCE), "-o", tmp]
    log.info("compiling the native plant step (once): %s", " ".join(cmd))
    try:
        proc = subprocess.run(cmd, capture_output=True, text=True, check=False)
        if proc.returncode != 0:
            raise RuntimeError(f"compiling {_SOURCE.name} failed:\n{proc.stderr[-2000:]}")
        os.chmod(tmp, 0o755)
        os.replace(tmp, out)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
    return out


def _load(compile_if_missing: bool) -> ctypes.CDLL | None:
    global _lib, _failed
    with _lock:
        if _lib is not None:
            return _lib
        if os.environ.get("ARM3DOF_NATIVE", "1") == "0":
            return None
        if not compile_if_missing and not is_built():
            return None
        if _failed is not None:
            return None
        try:
            lib = ctypes.CDLL(str(build()))
        except (RuntimeError, OSError) as exc:
            _failed = str(exc)
            log.warning("native plant step unavailable, using NumPy: %s", exc)
            return None
        lib.a3_plant_create.restype = ctypes.c_void_p
        lib.a3_plant_create.argtypes = [ctypes.c_int, _I, _I, _D, _D, _D, _D, ctypes.c_int]
        lib.a3_plant_destroy.argtypes = [ctypes.c_void_p]
        lib.a3_aba.argtypes = [ctypes.c_void_p, ctypes.c_int, _D, _D, _D, _D, ctypes.c_int]
        lib.a3_rk4.argtypes = [ctypes.c_void_p, ctypes.c_int, ctypes.c_int, ctypes.c_double,
                               _D, _D, _D, _D, _D, ctypes.c_int, ctypes.c_int,
                               ctypes.c_double, ctypes.c_int]
        _lib = lib
        return lib


def available(compile_if_missing: bool = False) -> bool:
    """Whether the native step can be used (optionally compiling it now)."""
    return _load(compile_if_missing) is not None


_KINDS = {"JointModelRX": 0, "JointModelRY": 1, "JointModelRZ": 2,
          "JointModelRevoluteUnaligned": 3, "JointModelPX": 4, "JointModelPY": 5,
          "JointModelPZ": 6, "JointModelPrismaticUnaligned": 7}


def _ptr(a: np.ndarray, kind=_D):  # noqa: ANN001
    return a.ctypes.data_as(kind)


class NativePlant:
    """A Pinocchio model rebuilt inside the native library, for batched RK4 steps.

    Args:
        model: the Pinocchio model (1-dof revolute or prismatic joints, nq = nv).
        threads: OpenMP threads for the batch loop.

    Raises:
        ValueError: a joint kind the native step does not handle (use the NumPy path).
    """

    def __init__(self, model: pin.Model, threads: int = 1) -> None:
        lib = _load(False)
        if lib is None:
            raise RuntimeError("the native plant step is not built; call native.build()")
        self._lib, self.threads, self.n = lib, max(1, int(threads)), int(model.nv)
        nj = model.njoints - 1
        parents = np.array([model.parents[j] for j in range(1, model.njoints)], dtype=np.int32)
        kinds = np.empty(nj, dtype=np.int32)
        axes = np.zeros((nj, 3))
        placements = np.empty((nj, 12))
        inertias = np.empty((nj, 10))
        for j in range(1, model.njoints):
            jm = model.joints[j]
            kind = _KINDS.get(jm.shortname())
            if kind is None:
                raise ValueError(f"native step: unsupported joint {jm.shortname()}")
            kinds[j - 1] = kind
            if kind in (3, 7):
                axes[j - 1] = np.asarray(jm.extract().axis)
            mj = model.jointPlacements[j]
            placements[j - 1, :9] = np.asarray(mj.rotation).reshape(-1)
            placements[j - 1, 9:] = mj.translation
            ij = model.inertias[j]
            ic = np.asarray(ij.inertia)
            inertias[j - 1] = [ij.mass, *ij.lever, ic[0, 0], ic[0, 1], ic[1, 1], ic[0, 2],
                               ic[1, 2], ic[2, 2]]
        gravity = np.array(model.gravity.linear, dtype=float)
        self._arrays = (parents, kinds, axes, placements, inertias, gravity)
        self._handle = ctypes.c_void_p(lib.a3_plant_create(
            nj, _ptr(parents, _I), _ptr(kinds, _I), _ptr(axes), _ptr(placements),
            _ptr(inertias), _ptr(gravity), self.threads))
        self._zero = np.zeros(self.n)

    def aba(self, q: np.ndarray, v: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """Forward dynamics for C-contiguous (B, n) arrays (for tests)."""
        q, v, tau = (np.ascontiguousarray(x, dtype=float) for x in (q, v, tau))
        out = np.empty_like(q)
        self._lib.a3_aba(self._handle, q.shape[0], _ptr(q), _ptr(v), _ptr(tau), _ptr(out),
                         self.threads)
        return out

    def stepper(self, batch: int, fv: np.ndarray | None, fs: np.ndarray | None,
                smooth: bool, eps: float, threads: int = 1):
        """A function ``step(u_held, q, v, dt, substeps)`` advancing (B, n) arrays in place.

        ``fv``/``fs`` None means no friction; ``threads`` is capped by the constructor's.
        """
        lib, handle = self._lib, self._handle
        threads = max(1, min(int(threads), self.threads))
        on = fv is not None
        fv_a = np.array(np.broadcast_to(np.asarray(fv if on else 0.0, dtype=float), (self.n,)))
        fs_a = np.array(np.broadcast_to(np.asarray(fs if on else 0.0, dtype=float), (self.n,)))
        fv_p, fs_p = _ptr(fv_a), _ptr(fs_a)
        keep = (fv_a, fs_a)

        def step(u_held: np.ndarray, q: np.ndarray, v: np.ndarray, dt: float,
                 substeps: int) -> None:
            _ = keep
            lib.a3_rk4(handle, batch, substeps, dt, _ptr(u_held), _ptr(q), _ptr(v), fv_p,
                       fs_p, int(on), int(smooth), eps, threads)

        return step

    def __del__(self) -> None:
        handle = getattr(self, "_handle", None)
        if handle is not None and self._lib is not None:
            self._lib.a3_plant_destroy(handle)
