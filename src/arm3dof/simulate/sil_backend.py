"""Software in the loop: a :class:`~.problem.Problem` with an exported controller's C in
place of the law.

The export directory (:mod:`arm3dof.export`, ``arm3dof export``) is checked against the run
(:func:`arm3dof.export.files.check_export`: the same arm, law, options and control period;
the gains are the directory's), its ``arm3dof_controller.c`` is compiled as it was written
into a temporary directory with the plant step beside it (:mod:`arm3dof.export.plant`, the
native loop's plant step on one run), and every run is simulated by calling the exported
``arm3dof_step`` once per control period through ctypes-bound C. The trajectory agrees with
the native and NumPy backends' to rounding (tests/test_export_sil.py: within 1e-9 rad).
An actuator lag or a sensor model is the NumPy path's alone and is refused here.
"""

from __future__ import annotations

import ctypes
from pathlib import Path

import numpy as np

from ..exceptions import ConfigError
from ..model.plant import AbaKernel
from .problem import Problem, raise_diverged, result_of
from .result import SimResult

__all__ = ["run"]


def _ptr(a: np.ndarray | None, kind: type = ctypes.c_double) -> object:
    return None if a is None else a.ctypes.data_as(ctypes.POINTER(kind))


def run(p: Problem, folder: str | Path, aba: AbaKernel | None = None) -> SimResult:
    """Simulate ``p`` with the controller exported in ``folder`` (``aba`` is unused: the
    plant step is compiled C).

    Raises:
        ExportError: ``folder`` is not an export directory for this run (names the
            difference), or the C does not compile.
        ConfigError: an actuator, a sensor or a plant the loop cannot take.
        Diverged: a run diverged and ``p.mode`` is ``"raise"``.
    """
    from ..export.compile import load_library
    from ..export.files import check_export
    from ..export.plant import SIL, plant_source, sil_source
    from ..native.loop import _friction, _params, _plant_models, _signature, _structure

    del aba
    folder = Path(folder)
    ctrl = p.controller
    check_export(folder, ctrl, p.h)
    if p.extras:
        raise ConfigError("software in the loop cannot run an actuator lag or a sensor model "
                          "(the NumPy path's alone)")
    models = _plant_models(p.plant)
    if models is None:
        raise ConfigError(f"software in the loop cannot run a plant of type "
                          f"{type(p.plant).__name__}")
    sig = _signature(ctrl.model.model)
    if any(_signature(m) != sig for m in dict.fromkeys(models)):
        raise ConfigError("software in the loop: a plant model's kinematics differ from the "
                          "controller model's")
    batch, n, steps = ctrl.batch, ctrl.n, p.t.size
    fv, fs, smooth, eps, f_stride = _friction(p.plant, p.friction, n)
    eps = eps if smooth else 1.0
    pp = _params(models)
    fixed = np.where(np.all(pp == 0.0, axis=0), 0.0, np.nan)
    plant = plant_source(_structure(ctrl.model.model), smooth, eps, fixed)
    files = {name: (folder / name).read_text()
             for name in ("arm3dof_controller.h", "arm3dof_controller.c")}
    files["a3_sil.c"] = sil_source(plant)
    lib = load_library(files)
    lib.a3s_run.restype, lib.a3s_run.argtypes = ctypes.c_int, [ctypes.POINTER(SIL.ctypes_type())]
    lib.a3s_nv.restype = lib.a3s_struct_size.restype = ctypes.c_int
    if lib.a3s_nv() != n or lib.a3s_struct_size() != ctypes.sizeof(SIL.ctypes_type()):
        raise ConfigError(f"{folder}'s controller is for {lib.a3s_nv()} joints, not {n}")
    arrays = [np.ascontiguousarray(a, dtype=float) for a in (p.q_ref, p.v_ref, p.a_ref,
                                                              p.q0, p.v0)]
    taud = None if p.tau_d is None else np.ascontiguousarray(p.tau_d, dtype=float)
    shape = (batch, steps, n)
    q, v, u, s = (np.empty(shape) for _ in range(4))
    div_k = np.empty(batch, dtype=np.intc)
    one_plant = len({id(m) for m in models}) == 1
    problem = SIL.ctypes_type()(
        B=batch, n=n, T=steps, substeps=p.substeps, P=pp.shape[1], h=p.h,
        max_speed=p.max_speed, q_ref=_ptr(arrays[0]), v_ref=_ptr(arrays[1]),
        a_ref=_ptr(arrays[2]), tau_d=_ptr(taud),
        taud_rows=int(taud is not None and taud.ndim == 3), q0=_ptr(arrays[3]),
        v0=_ptr(arrays[4]), pp=_ptr(pp), pp_stride=0 if one_plant else pp.shape[1],
        fv=_ptr(fv), fs=_ptr(fs), f_stride=f_stride, q_out=_ptr(q), v_out=_ptr(v),
        u_out=_ptr(u), s_out=_ptr(s), diverged_k=_ptr(div_k, ctypes.c_int))
    if lib.a3s_run(ctypes.byref(problem)):
        raise MemoryError("software in the loop could not allocate its work arrays")
    del arrays, taud
    k = div_k.astype(int)
    div = k < steps
    if div.any() and p.mode == "raise":
        first = int(k[div].min())
        raise_diverged(p, int(np.flatnonzero(k == first)[0]), float(p.t[first]),
                       np.flatnonzero(k == first).tolist())
    return result_of(p, q, v, u, s if ctrl.has_surface else None, None, div, k, "sil",
                     f"the controller exported in {folder}")
