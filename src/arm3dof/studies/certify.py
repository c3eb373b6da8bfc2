"""A gain certificate: do a sliding-mode law's gains satisfy the published conditions for the
perturbation its sliding dynamics actually see?

**The sliding dynamics.** With the model feed-forward, each joint's sliding variable obeys

    ṡ_j = b_j v_j + φ_j,     b_j = (M_p⁻¹(q))_jj,   v = u − u_ff,

where ``v`` is the law's own torque (the super-twisting or switching term), ``b_j`` its
input gain through the plant's inverse inertia, and ``φ_j`` everything else: the coupling
with the other joints, friction, disturbances, the mismatch between the plant and the
controller's model, the reference. A super-twisting law ``v = −k1|s|^½ sgn s − ∫k2 sgn s``
then is the algorithm of :mod:`arm3dof.theory.supertwisting` with ``κ1 = b k1``, ``κ2 = b k2`` and
the perturbation ``ρ = φ``; the conditions need a bound ``L >= |ρ̇|``.

**How L is estimated (empirically).** The scenario is simulated with the gains on the
nominal plant and on ``K`` plants drawn as ``arm3dof sweep`` draws them (payload, link
masses, friction, noise seed). At every control instant ``φ`` is evaluated exactly from the
plant's model (forward dynamics at the recorded state and torque; ``b`` from unit-torque
forward dynamics), and ``ρ̇ ≈ (φ_{k+1} − φ_k)/h``; ``L`` is the largest ``|ρ̇|`` over the
runs (the 99th percentile is reported beside it), and ``b̲ = min b`` over the runs. The
conditions are checked with ``κ = b̲ k`` (the smallest input gain is the worst case for
conditions that ask for large gains). A certificate built on an estimated ``L`` is
*empirical*: it holds for the perturbations these runs produced, sampled at ``h``, not for
every possible one; with ``tanh``/``sat`` switching it describes the law outside its
boundary layer.

On the MuJoCo plant (``engine = "mujoco"`` in ``[plant]``, ``--plant mujoco``) the runs are
MuJoCo's, and ``φ``, ``b`` are still evaluated from the rigid-body model along them: what
MuJoCo adds (armature, damping, dry friction, limits, a motor lag) appears in the recorded
states, not in ``b`` (docs/mujoco.md).

**SMC's reaching condition** ``b̲ η > max |φ|`` is checked the same way for a law with a
reaching gain.

**Which gains.** Certify reads what a law declares in its
:class:`~arm3dof.controllers.theory.Theory` — the surface gain ``c``, the twisting pair or
the reaching gain, whatever their names — so a plug-in is certified like the built-ins. A
law that adapts its gains during a run (``adaptive``: ASTA) is checked with the smallest
values they take over the runs (the worst case for conditions that ask for large gains),
and the range they take is reported beside the verdict (``gain_range``).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from ..controllers import Controller
from ..controllers.gains import GainsSpec, resolve_gains
from ..controllers.options import options_for
from ..exceptions import ConfigError
from ..model.batch import PlantBatch
from ..model.dynamics import Dynamics
from ..model.mismatch import PlantChange
from ..model.perturbations import subtract_friction
from ..robots.robot import Robot
from ..scenarios import ResolvedScenario, Scenario, resolve_scenario
from ..simulate import simulate
from ..simulate.result import SimResult
from ..theory.supertwisting import CONDITIONS

__all__ = ["Certificate", "CertificatePlan", "JointCertificate", "Verdict", "certify",
           "perturbation", "plan_certificate"]


@dataclass(frozen=True)
class Verdict:
    """One condition at one joint: inside or not, the largest bound the gains tolerate under
    it (``l_max``, in the units of ``L``), and the margin ``l_max / L − 1``."""

    condition: str
    name: str
    source: str
    inside: bool
    l_max: float
    margin: float


@dataclass(frozen=True)
class JointCertificate:
    """The certificate of one joint.

    Attributes:
        joint: its name.
        bound: the estimated bound ``L`` on ``|ρ̇|`` [rad/s³] (super-twisting) or on
            ``|φ|`` [rad/s²] (reaching), the largest over the runs.
        bound_q99: the 99th percentile of the same samples.
        b_min, b_max: the input gain ``(M⁻¹)_jj`` over the runs [1/(kg·m²)].
        gains: the gains checked (the twisting pair or the reaching gain, by the names
            the law declares; for an adaptive law the smallest values over the runs).
        verdicts: one per condition.
        gain_range: for an adaptive law, ``name -> (min, max)`` over the runs; else empty.
    """

    joint: str
    bound: float
    bound_q99: float
    b_min: float
    b_max: float
    gains: dict[str, float]
    verdicts: tuple[Verdict, ...]
    gain_range: dict[str, tuple[float, float]] = field(default_factory=dict)


@dataclass(frozen=True)
class Certificate:
    """A law's certificate on a scenario: per joint, each condition's verdict."""

    controller: str
    kind: str  # "super-twisting" or "reaching"
    scenario: str
    robot: str
    runs: int
    diverged: int
    gains: dict[str, list[float]]
    joints: tuple[JointCertificate, ...]
    method: str = field(default="")

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)


def perturbation(res: SimResult, ctrl: Controller, plant: Dynamics | PlantBatch,
                 friction: Any = None, tau_d: np.ndarray | None = None
                 ) -> tuple[np.ndarray, np.ndarray]:
    """``φ`` and ``b`` of the module docstring at every sample of ``res``: (B, T, n) each.

    Args:
        res: the simulation (``ctrl``'s batch).
        ctrl: the controller it ran (its feed-forward and the surface gain its theory
            declares are used).
        plant: the plant's dynamics (a stack of plants applies its own friction: pass
            ``friction=None``).
        friction: the plant's friction (None: none).
        tau_d: the disturbance torques it saw, (T, n), or None.
    """
    surface = ctrl.theory.surface
    if surface is None:
        raise ConfigError(f"{ctrl.name} declares no sliding surface (Theory(surface=GAIN)) "
                          "to certify")
    batch, steps, n = res.q.shape
    c = ctrl.gains[surface]
    phi = np.full((batch, steps, n), np.nan)
    b = np.full((batch, steps, n), np.nan)
    eye = np.eye(n)
    buf, tau = np.empty((batch, n)), np.empty((batch, n))
    fv = fs = None
    if friction is not None and friction.active:
        fv, fs = np.asarray(friction.viscous, float), np.asarray(friction.coulomb, float)
    applied_all = res.u if res.tau is None else res.tau
    ctrl.reset(res.h)
    for k in range(steps):
        q, v = res.q[:, k], res.v[:, k]
        if not np.all(np.isfinite(q)):
            ok = np.isfinite(q).all(axis=1)
            if not ok.any():
                continue
        else:
            ok = np.ones(batch, dtype=bool)
        q = np.where(ok[:, None], q, 0.0)
        v = np.where(ok[:, None], v, 0.0)
        u_ff = ctrl.feedforward(ctrl.ops, ctrl.gains, q, v, res.v_ref[k], res.a_ref[k])
        applied = np.where(ok[:, None], applied_all[:, k], 0.0)
        if tau_d is not None:
            applied = applied - tau_d[k]
        if fv is not None and fs is not None:
            subtract_friction(applied, v, fv, fs, friction.law == "smooth", friction.eps,
                              tau, buf)
            applied = tau.copy()
        acc = plant.aba(q, v, applied)
        zero = np.zeros_like(q)
        a0 = plant.aba(q, zero, zero)
        b_k = np.stack([(plant.aba(q, zero, np.broadcast_to(eye[j], q.shape)) - a0)[:, j]
                        for j in range(n)], axis=1)
        sdot = c * (v - res.v_ref[k]) + (acc - res.a_ref[k])
        u = np.where(ok[:, None], res.u[:, k], 0.0)
        phi[:, k] = np.where(ok[:, None], sdot - b_k * (u - u_ff), np.nan)
        b[:, k] = np.where(ok[:, None], b_k, np.nan)
    return phi, b


def _margin(l_max: float, bound: float) -> float:
    """``l_max / bound − 1``; inf for a zero bound, NaN for an unknown one."""
    if not bound > 0:
        return math.inf if bound == 0 else math.nan
    return l_max / bound - 1


def _verdicts(kind: str, names: Sequence[str], gains: Mapping[str, float], bound: float,
              b_min: float) -> tuple[Verdict, ...]:
    """The verdicts for ``gains`` (by the law's names: the reaching gain, or the twisting
    pair in order) at the bound ``L`` and input gain ``b_min``."""
    if kind == "reaching":
        l_max = b_min * gains[names[0]]
        return (Verdict("reaching", "reaching condition b η > |φ|", "Utkin, IEEE TAC 22(2) "
                        "(1977)", bool(bound < l_max), l_max, _margin(l_max, bound)),)
    k1, k2 = (b_min * gains[g] for g in names)
    out = []
    for cond in CONDITIONS:
        l_max = cond.l_max(k1, k2)
        out.append(Verdict(cond.key, cond.name, cond.source, cond.holds(bound, l_max), l_max,
                           _margin(l_max, bound)))
    return tuple(out)


def _observe(ctrl: Controller, seen: list[dict[str, np.ndarray]]) -> None:
    """Record ``ctrl.theory_gains()`` in force at every control instant of a NumPy-path run
    (an adaptive law's checked gains over the run), by wrapping the instance's ``compute``."""
    inner = ctrl.compute

    def compute(*args: Any) -> Any:  # the gains in force at this instant, then the law
        seen.append({k: np.array(v[0]) for k, v in ctrl.theory_gains().items()})
        return inner(*args)

    setattr(ctrl, "compute", compute)  # noqa: B010 - on this instance only


def certify(
    robot: Robot,
    scenario: Scenario | ResolvedScenario,
    controller: type[Controller],
    gains: GainsSpec = None,
    *,
    samples: int = 8,
    seed: int = 0,
    options: Mapping[str, Any] | None = None,
    plants: Sequence[PlantChange] | None = None,
    model: Any = None,
) -> Certificate:
    """The certificate of ``controller``'s gains on ``scenario`` (module docstring).

    Args:
        robot, scenario: the arm and the scenario (resolved for the arm).
        controller: a law with ``twisting_gains`` (super-twisting) or a ``reaching_gain``.
        gains: as for :func:`~arm3dof.controllers.gains.resolve_gains` (default: the thesis's
            preset on its arm, else the law's defaults).
        samples: sampled plants besides the nominal one (``arm3dof sweep``'s draws).
        seed: the draws' seed.
        options: controller options (switching, eps, law, torque_limit, anti_windup).
        plants: the plants to use instead of the draws (the nominal one is always first).
        model: the controllers' model (a URDF path or a loaded robot with ``robot``'s
            joints, :mod:`arm3dof.identify.controller_model`); the plants stay ``robot``'s.

    Raises:
        ConfigError: a law without a condition to check, or bad gains or options.
    """
    return plan_certificate(robot, scenario, controller, gains, samples=samples, seed=seed,
                            options=options, plants=plants, model=model).run()


@dataclass(frozen=True)
class CertificatePlan:
    """A certificate checked and ready to run (:func:`plan_certificate`): every input refused
    before any simulation, so a command can announce the runs only once they will happen."""

    robot: Robot
    setup: ResolvedScenario
    controller: type[Controller]
    table: dict[str, list[float]]
    options: dict[str, Any]
    changes: tuple[PlantChange, ...]
    seed: int
    model: Robot | None = None  # the controllers' model when it is not ``robot``

    @property
    def runs(self) -> int:
        return len(self.changes)

    def run(self) -> Certificate:
        """Simulate the runs and build the certificate (module docstring)."""
        return _run(self)


def plan_certificate(
    robot: Robot,
    scenario: Scenario | ResolvedScenario,
    controller: type[Controller],
    gains: GainsSpec = None,
    *,
    samples: int = 8,
    seed: int = 0,
    options: Mapping[str, Any] | None = None,
    plants: Sequence[PlantChange] | None = None,
    model: Any = None,
) -> CertificatePlan:
    """Check the inputs of :func:`certify` (same arguments) and resolve the gains, options
    and plants, without simulating.

    Raises:
        ConfigError, InvalidGains: a law without a condition to check, bad samples, gains
            or options.
    """
    from ..identify.controller_model import controller_model
    from .sweep import draw_samples

    if controller.theory.kind is None:
        raise ConfigError(f"{controller.name} is neither a super-twisting law nor has a "
                          "reaching gain: there is no condition to certify (a law declares "
                          "them in its Theory)")
    if controller.theory.surface is None:
        raise ConfigError(f"{controller.name} declares no sliding surface "
                          "(Theory(surface=GAIN)) to certify")
    if isinstance(samples, bool) or not isinstance(samples, int) or not 0 <= samples <= 1000:
        raise ConfigError(f"samples must be an integer in [0, 1000], got {samples!r}")
    ctrl_model = controller_model(robot, model)
    setup = resolve_scenario(robot, scenario)
    sc = setup.scenario
    table = resolve_gains(controller, robot, setup.q0, gains, h=sc.h, design=ctrl_model,
                          passes=setup.passes)
    opts = options_for(controller, robot, dict(options or {}))
    controller(Dynamics(ctrl_model), table, **opts)  # refuse bad gains or options now
    draws = list(plants) if plants is not None else [
        s.change for s in draw_samples(seed, 0, samples)]
    return CertificatePlan(robot, setup, controller, table, opts,
                           (PlantChange(), *draws), seed,
                           None if ctrl_model is robot else ctrl_model)


def _run(plan: CertificatePlan) -> Certificate:
    robot, sc, controller = plan.robot, plan.setup.scenario, plan.controller
    table, opts, changes = plan.table, plan.options, plan.changes
    theory = controller.theory
    kind, names = str(theory.kind), theory.checked
    nominal = Dynamics(robot)
    model = nominal if plan.model is None else Dynamics(plan.model)  # the controllers'
    phis, bs, diverged = [], [], 0
    seen: list[dict[str, np.ndarray]] = []
    engine = plan.setup.plant  # every sampled plant on the scenario's engine
    for change in changes:
        run = resolve_scenario(robot, sc, change.with_engine_of(engine))
        plant = nominal if run.plant_model is None else Dynamics(run.plant_model)
        ctrl = controller(model, table, **opts)
        if theory.adaptive:
            _observe(ctrl, seen)
        res = simulate(plant, ctrl, sc.reference, run.q0, run.v0, duration=sc.duration, h=sc.h,
                       substeps=sc.substeps, friction=run.friction, disturbance=sc.disturbance,
                       on_divergence="mark", wrap=robot.wrap_mask(),
                       backend="numpy" if engine.engine == "pinocchio" else "auto",
                       actuator=sc.actuator, sensor=sc.sensor, engine=engine.engine,
                       mujoco=engine.mujoco)
        diverged += int(res.diverged[0])
        tau_d = (sc.disturbance.sample(res.t, robot.nv)
                 if sc.disturbance is not None and sc.disturbance.active else None)
        phi, b = perturbation(res, controller(model, table, **opts), plant, run.friction,
                              tau_d)
        phis.append(phi[0])
        bs.append(b[0])
    h = sc.h
    joints = []
    for j, name in enumerate(robot.joint_names):
        if kind == "super-twisting":
            samples_j = np.concatenate([np.abs(np.diff(p[:, j])) / h for p in phis])
        else:
            samples_j = np.concatenate([np.abs(p[:, j]) for p in phis])
        samples_j = samples_j[np.isfinite(samples_j)]
        bound = float(samples_j.max()) if samples_j.size else math.nan
        q99 = float(np.percentile(samples_j, 99)) if samples_j.size else math.nan
        b_all = np.concatenate([b[:, j] for b in bs])
        b_all = b_all[np.isfinite(b_all)]
        b_min, b_max = ((float(b_all.min()), float(b_all.max())) if b_all.size
                        else (math.nan, math.nan))
        g = {name_: float(np.asarray(table[name_], dtype=float).reshape(-1)[
            j if np.size(table[name_]) > 1 else 0]) for name_ in names}
        span: dict[str, tuple[float, float]] = {}
        if seen:  # an adaptive law: checked at the smallest values over the runs
            for name_ in names:
                vals = np.array([x[name_][j] for x in seen], dtype=float)
                vals = vals[np.isfinite(vals)]
                if vals.size:
                    span[name_] = (float(vals.min()), float(vals.max()))
                    g[name_] = span[name_][0]
        joints.append(JointCertificate(name, bound, q99, b_min, b_max, g,
                                       _verdicts(kind, names, g, bound, b_min), span))
    what = "|ρ̇| = |dφ/dt|" if kind == "super-twisting" else "|φ|"
    method = (f"{what} evaluated from the plant's model at every control instant (h = {h:g} s) "
              f"of {len(changes)} runs: the nominal plant and {len(changes) - 1} sampled "
              f"plants (seed {plan.seed}); L = the largest value, the input gain b = min "
              "(M⁻¹)_jj over the runs. Empirical: it holds for the perturbations these runs "
              "produced."
              + (" The law adapts its gains: checked at the smallest values they took over "
                 "the runs (their range is in gain_range)." if seen else ""))
    return Certificate(controller.name, kind, sc.name, robot.name, len(changes), diverged,
                       {k: [float(x) for x in np.asarray(v, dtype=float).reshape(-1)]
                        for k, v in table.items()}, tuple(joints), method)
