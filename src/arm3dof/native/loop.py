"""The native closed loop: a whole batch over the whole horizon in one call to generated C.

:func:`attempt` is what the native backend of :func:`arm3dof.simulate.simulate` (full
record) and :func:`arm3dof.simulate.simulate_cost` (only J, for tuning and sweeps) calls; it
returns None and the reason when the native loop cannot take the problem, and the NumPy
path, which stays the reference, runs it (:func:`closed_loop`: the same, without the
reason). The call into C passes one struct (:data:`~arm3dof.native.interface.PROBLEM`).
It can take a problem when:

* the law is written as :meth:`~arm3dof.controllers.base.Controller.control` (every built-in
  law, and a plug-in written that way) and traces on symbols;
* there is no actuator lag and no sensor model (those run on the NumPy path);
* every plant model has the controller model's kinematic structure (masses and inertias
  may differ per run: a plant mismatch, robust tuning's plants, a sweep's samples);
* a C compiler is there and ``ARM3DOF_NATIVE`` is not ``0``.

A loop that is not compiled yet is compiled on first use (0.3-1 s for the thesis arm, 3-7 s
for a 7-joint arm, announced on stderr; :class:`~arm3dof.native.build.Builds`), for
``"auto"`` as for ``"native"``: the path a problem takes never depends on timing, so the
same inputs give the same bytes.
"""

from __future__ import annotations

import contextlib
import ctypes
import hashlib
import os
import weakref
from collections.abc import Hashable
from dataclasses import dataclass
from typing import Any, NoReturn

import numpy as np
import pinocchio as pin

from ..controllers.base import Controller
from ..exceptions import ConfigError
from .build import Builds, compiler, enabled
from .interface import PROBLEM
from .memo import NOT_CONFIG, has_unplain, plain
from .probe import Probe, check_law, gain_rows, law_at, state_rows

__all__ = ["BUILDS", "LoopOutput", "attempt", "closed_loop", "cores"]

#: The process's compiled loops.
BUILDS = Builds()
_structures: dict[str, Any] = {}
#: per plant batch (its ``models`` fixed when it is made): the ids of its models, the
#: signatures of the distinct ones and their stacked parameters (a sweep's chunk runs every
#: controller on one batch: its models are hashed once, not once per controller)
_facts: weakref.WeakKeyDictionary[Any, tuple[tuple[int, ...], frozenset[str], np.ndarray]] = \
    weakref.WeakKeyDictionary()


def cores() -> int:
    """The cores this process may run on (``os.sched_getaffinity``), at least 1."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):  # not on Linux
        return max(1, os.cpu_count() or 1)


@dataclass(frozen=True)
class LoopOutput:
    """What one native call returns.

    Attributes:
        q, v, u: positions [rad], speeds [rad/s], torques [N·m], each (B, T, n), NaN from a
            run's divergence on (None when only the cost was asked for).
        s: the sliding variable (B, T, n), or None (no surface, or cost only).
        cost: J (4.25) of each run (B,), inf if it diverged (None for a full record).
        diverged_k: the sample index at which each run diverged, T if it did not, (B,).
    """

    q: np.ndarray | None
    v: np.ndarray | None
    u: np.ndarray | None
    s: np.ndarray | None
    cost: np.ndarray | None
    diverged_k: np.ndarray


def _signature(model: pin.Model) -> str:
    """The kinematic structure of ``model`` (everything the symbolic dynamics read but the
    inertias: gravity, each joint's parent, kind, axis and placement, nq, nv and the
    armature, which they refuse unless zero), as the SHA-256 of its bytes."""
    h = hashlib.sha256(f"{model.nq} {model.nv}".encode())
    for x in (model.gravity.linear, model.armature):
        h.update(np.ascontiguousarray(x, dtype=float).tobytes())
    for j in range(1, model.njoints):
        jm = model.joints[j]
        kind = jm.shortname()
        h.update(f"\0{model.parents[j]} {kind}\0".encode())
        if kind in ("JointModelRevoluteUnaligned", "JointModelPrismaticUnaligned"):
            h.update(np.ascontiguousarray(jm.extract().axis, dtype=float).tobytes())
        h.update(np.ascontiguousarray(model.jointPlacements[j].homogeneous, dtype=float)
                 .tobytes())
    return h.hexdigest()


def _structure(model: pin.Model, sig: str | None = None) -> Any:
    """The symbolic dynamics of ``model`` (of signature ``sig``, None: computed here),
    made once per signature.

    Raises:
        ValueError: the symbolic dynamics do not support ``model`` (or CasADi is missing).
    """
    sig = _signature(model) if sig is None else sig
    if sig not in _structures:
        try:
            from ..model.symbolic import Structure
        except ImportError as exc:
            raise ValueError(str(exc)) from None
        _structures[sig] = Structure(model)
    return _structures[sig]


def _memo(ctrl: Controller, *rest: Any) -> Hashable:
    """The in-process memo of a law's generated loop (:class:`~.build.Builds`): the class
    object itself, every instance attribute by value and the plain class attributes of its
    classes (values; methods and descriptors are the class's code), and ``rest``. Within one
    process a class's code does not change (a law monkeypatched at run time is the
    exception: the memo would not see it), so the tracing, 0.2-0.8 s, is done once per
    configuration and process; across processes the trace memo (:mod:`.memo`) names the
    generated source's hash, and the library is checked on the first sample. An instance
    attribute that cannot be compared by value makes the memo unique
    (traced every time)."""
    cls = type(ctrl)
    own = tuple(sorted((k, plain(v)) for k, v in vars(ctrl).items()
                       if k not in NOT_CONFIG and not k.startswith("_df")))
    if has_unplain(own):  # the class attributes kept are plain, ``rest`` is
        return object()
    klass = tuple((c, tuple(sorted((k, pv) for k, v in vars(c).items()
                                   if not k.startswith("__")
                                   and (pv := plain(v)) is not None and not has_unplain(pv))))
                  for c in cls.__mro__ if c is not object)
    return (cls, own, klass, *rest)  # CasADi's version is the process's: not a part


def _plant_models(plant: Any) -> list[pin.Model] | None:
    models = getattr(plant, "models", None)
    if models is not None:
        return list(models)
    model = getattr(plant, "model", None)
    return [model] if isinstance(model, pin.Model) else None


def _inertial_params(model: pin.Model) -> np.ndarray:
    """:func:`arm3dof.model.symbolic.inertial_params` (the same bits, tested), without
    importing CasADi with that module: (10 (njoints − 1),), per body mass [kg], centre of
    mass [m], Ixx, Ixy, Iyy, Ixz, Iyz, Izz about it [kg m^2]."""
    inertias, rows = model.inertias, []
    for j in range(1, model.njoints):
        inert = inertias[j]
        i3 = np.asarray(inert.inertia)
        rows.append((inert.mass, *np.asarray(inert.lever), i3[0, 0], i3[0, 1], i3[1, 1],
                     i3[0, 2], i3[1, 2], i3[2, 2]))
    return np.array(rows, dtype=float).reshape(-1)


def _params(models: list[pin.Model]) -> np.ndarray:
    rows = {id(m): _inertial_params(m) for m in models}
    return np.ascontiguousarray(np.stack([rows[id(m)] for m in models]))


def _plant_facts(plant: Any, models: list[pin.Model]) -> tuple[frozenset[str], np.ndarray]:
    """The signatures of the distinct ``models`` of ``plant`` and their parameters
    (:func:`_params`), remembered for a plant batch while it lives and holds the same model
    objects (a single-model plant is not remembered: its model may be edited in place)."""
    ids = tuple(map(id, models))
    try:
        hit = _facts.get(plant) if len(models) > 1 else None
    except TypeError:  # a plant that cannot be hashed or weakly referenced
        hit = None
    if hit is not None and hit[0] == ids:
        return hit[1], hit[2]
    sigs = frozenset(_signature(m) for m in dict.fromkeys(models))
    pp = _params(models)
    if len(models) > 1:
        with contextlib.suppress(TypeError):  # such a plant is not remembered
            _facts[plant] = (ids, sigs, pp)
    return sigs, pp


class _Declined(Exception):
    """The native loop cannot take the problem and the NumPy path may (``"auto"``)."""


def _refuse(backend: str, why: str) -> NoReturn:
    if backend == "native":
        raise ConfigError(f"the native closed loop cannot run this: {why}; use backend "
                          "'numpy' or 'auto'")
    raise _Declined(why)


def _ptr(a: np.ndarray | None, kind: Any = ctypes.c_double) -> Any:
    return None if a is None else a.ctypes.data_as(ctypes.POINTER(kind))


def closed_loop(plant: Any, ctrl: Controller, **kw: Any) -> LoopOutput | None:
    """:func:`attempt`'s output, or None where the NumPy path is to run."""
    return attempt(plant, ctrl, **kw)[0]


def attempt(
    plant: Any, ctrl: Controller, *, t: np.ndarray, q_ref: np.ndarray, v_ref: np.ndarray,
    a_ref: np.ndarray, tau_d: np.ndarray | None, q0: np.ndarray, v0: np.ndarray,
    substeps: int, friction: Any, max_speed: float, wrap: np.ndarray | None, backend: str,
    threads: int | None = None, cost_weight: float | None = None,
    extras: bool = False,
) -> tuple[LoopOutput | None, str]:
    """Run the batch natively: ``(output, "")``, or ``(None, why)`` for the NumPy path (see
    the module docstring).

    Args:
        plant: a :class:`~arm3dof.model.dynamics.Dynamics` or a
            :class:`~arm3dof.model.batch.PlantBatch`.
        ctrl: the controller, already :meth:`~Controller.reset` for the run.
        t: the sample times [s], (T,). q_ref, v_ref, a_ref: the reference, each (T, n).
        tau_d: the held disturbance torques (T, n) [N·m], or None.
        q0, v0: the initial state, each (B, n).
        substeps: RK4 steps per control period.
        friction: the plant's :class:`~arm3dof.model.perturbations.Friction` or None (a
            ``PlantBatch`` carries its own).
        max_speed: the divergence bound [rad/s]. wrap: (n,) bool, wrapped joints, or None.
        backend: ``"auto"`` or ``"native"`` (which raises instead of returning None).
            Anything else (``"numpy"``) returns None.
        threads: threads to use; None: :func:`cores`, never more than the runs.
        cost_weight: only J with this torque weight ``w``, no record.
        extras: the caller needs what this loop does not give (an actuator, a sensor).

    Raises:
        ConfigError: ``backend="native"`` and the loop cannot run here (the message says why).
    """
    if backend not in ("auto", "native"):
        return None, f"backend {backend!r} asked for"
    try:
        return _run(plant, ctrl, t=t, q_ref=q_ref, v_ref=v_ref, a_ref=a_ref, tau_d=tau_d,
                    q0=q0, v0=v0, substeps=substeps, friction=friction,
                    max_speed=max_speed, wrap=wrap, backend=backend, threads=threads,
                    cost_weight=cost_weight, extras=extras), ""
    except _Declined as exc:
        return None, str(exc)


def _run(
    plant: Any, ctrl: Controller, *, t: np.ndarray, q_ref: np.ndarray, v_ref: np.ndarray,
    a_ref: np.ndarray, tau_d: np.ndarray | None, q0: np.ndarray, v0: np.ndarray,
    substeps: int, friction: Any, max_speed: float, wrap: np.ndarray | None, backend: str,
    threads: int | None, cost_weight: float | None, extras: bool,
) -> LoopOutput:
    if not enabled():
        _refuse(backend, "ARM3DOF_NATIVE=0")
    if extras:
        _refuse(backend, "an actuator lag or a sensor model runs on the NumPy path")
    if not ctrl.native_law():
        _refuse(backend, f"{ctrl.name} implements compute(), not control()")
    if compiler() is None:
        _refuse(backend, "no C compiler found (set CC)")
    models = _plant_models(plant)
    if models is None:
        _refuse(backend, f"a plant of type {type(plant).__name__}")
    cm = ctrl.model.model
    sig = _signature(cm)  # the symbolic dynamics are made only to trace (source())
    pc = _params([cm])
    if all(m is cm for m in models):
        pp = pc
    else:
        sigs, pp = _plant_facts(plant, models)
        if sigs != {sig}:
            _refuse(backend, "a plant model's kinematics differ from the controller model's")
    batch, n, steps = ctrl.batch, ctrl.n, t.size
    fv, fs, smooth, eps, f_stride = _friction(plant, friction, n)
    eps = eps if smooth else 1.0  # the sign law has no boundary layer
    if pp.shape[0] not in (1, batch):
        raise ConfigError(f"{pp.shape[0]} plant models for {batch} runs")
    one_plant = len({id(m) for m in models}) == 1
    # the plant's zero parameters (point masses' inertias, levers on an axis) are baked in,
    # the others read per run: folding zeros is exact, so a run gives the same bits alone
    # as in any batch (folding other constants would reorder rounding)
    fixed = np.where(np.all(pp == 0.0, axis=0), 0.0, np.nan)
    memo = _memo(ctrl, sig, smooth, eps, pc.tobytes(), fixed.tobytes())

    probe = Probe(q0[0], v0[0], q_ref[0], v_ref[0], a_ref[0], pc[0])

    def source() -> str:
        structure = _structure(cm, sig)
        from .codegen import generate

        return generate(ctrl, structure, smooth, eps, pc_const=pc[0], pp_const=fixed,
                        probe=probe).source

    def trace() -> str | None:
        from .memo import trace_key

        return trace_key(ctrl, sig, smooth, eps, pc.tobytes(), fixed.tobytes(), n)

    def check(lib: ctypes.CDLL) -> str:
        """The library's law on the first sample against NumPy (as the trace is checked)."""
        m, g = len(ctrl.state_names) * n, len(ctrl.gain_names) * n
        sizes = (n, n, m, n, n, n, g, pc.shape[1], 2, n, n, m)  # inputs, then outputs
        return check_law(ctrl, probe, lambda q, v, st, qr, vr, ar, gs, _pc, cfg: law_at(
            lib, [q, v, st, qr, vr, ar, gs, None, cfg], sizes))  # pc baked in, as below

    what = f"{ctrl.name} on this {n}-joint arm"
    try:
        lib = BUILDS.get(memo, source, n, what, trace, check)
    except (RuntimeError, ValueError) as exc:  # it does not trace, or did not compile
        _refuse(backend, str(exc))
    states, n_gains = len(ctrl.state_names) * n, len(ctrl.gain_names) * n
    has_surface = bool(ctrl.has_surface)
    gains, st0 = gain_rows(ctrl), state_rows(ctrl)
    wrap_i = np.zeros(n, dtype=np.intc) if wrap is None else np.asarray(wrap, dtype=np.intc)
    contiguous = [np.ascontiguousarray(a, dtype=float) for a in (t, q_ref, v_ref, a_ref, q0, v0)]
    t_c, qr_c, vr_c, ar_c, q0_c, v0_c = contiguous
    taud_c = None if tau_d is None else np.ascontiguousarray(tau_d, dtype=float)
    if taud_c is not None and taud_c.shape not in ((steps, n), (steps, batch, n)):
        raise ConfigError(f"disturbance torques of shape {taud_c.shape}; expected "
                          f"({steps}, {n}) or ({steps}, {batch}, {n})")
    taud_rows = int(taud_c is not None and taud_c.ndim == 3)
    record = cost_weight is None
    shape = (batch, steps, n)
    q_out = np.empty(shape) if record else None
    v_out = np.empty(shape) if record else None
    u_out = np.empty(shape) if record else None
    s_out = np.empty(shape) if record and has_surface else None
    cost = None if record else np.empty(batch)
    div_k = np.empty(batch, dtype=np.intc)
    nthreads = max(1, min(batch, cores() if threads is None else int(threads)))
    problem = PROBLEM.ctypes_type()(
        B=batch, n=n, T=steps, substeps=substeps, m=states, G=n_gains, P=pp.shape[1],
        h=ctrl.h, eps=ctrl.eps, max_speed=max_speed,
        w=0.0 if cost_weight is None else cost_weight,
        t=_ptr(t_c), q_ref=_ptr(qr_c), v_ref=_ptr(vr_c), a_ref=_ptr(ar_c), tau_d=_ptr(taud_c),
        taud_rows=taud_rows, q0=_ptr(q0_c), v0=_ptr(v0_c), st0=_ptr(st0), gains=_ptr(gains),
        pp=_ptr(pp), pp_stride=0 if one_plant else pp.shape[1], fv=_ptr(fv), fs=_ptr(fs),
        f_stride=f_stride, wrap=_ptr(wrap_i, ctypes.c_int), q_out=_ptr(q_out),
        v_out=_ptr(v_out), u_out=_ptr(u_out), s_out=_ptr(s_out), cost=_ptr(cost),
        diverged_k=_ptr(div_k, ctypes.c_int), threads=nthreads)
    keep = (t_c, qr_c, vr_c, ar_c, taud_c, q0_c, v0_c, st0, gains, pp, fv, fs, wrap_i)
    failed = lib.a3_loop(ctypes.byref(problem))
    del keep
    if failed:
        raise MemoryError("the native closed loop could not allocate its work arrays")
    return LoopOutput(q=q_out, v=v_out, u=u_out, s=s_out, cost=cost,
                      diverged_k=div_k.astype(int))


def _friction(plant: Any, friction: Any, n: int) -> tuple[np.ndarray, np.ndarray, bool, float,
                                                          int]:
    """``(fv, fs, smooth, eps, stride)``: per-run rows from a plant batch, else one row."""
    from ..model.plant import RunFriction

    rows = plant.run_friction if isinstance(plant, RunFriction) else None
    if rows is not None:
        return (np.ascontiguousarray(rows.viscous, dtype=float),
                np.ascontiguousarray(rows.coulomb, dtype=float), bool(rows.smooth),
                float(rows.eps), n)
    if friction is None or not friction.active:
        z = np.zeros(n)
        return z, z.copy(), False, 1.0, 0
    fv = np.ascontiguousarray(np.broadcast_to(np.asarray(friction.viscous, float), (n,)))
    fs = np.ascontiguousarray(np.broadcast_to(np.asarray(friction.coulomb, float), (n,)))
    return fv, fs, friction.law == "smooth", float(friction.eps), 0
