"""The native closed loop (generated C, one call per batch) against the NumPy reference path.

Both paths integrate the same zero-order-held law and RK4 plant in the same order of
operations, so they agree to rounding (differences of 1e-16..1e-10 from libm, CasADi's
expression folding and the order of sums). The tolerances below are far above that and far
below any modelling difference; where a run amplifies rounding on its own (sign friction at
rest, a law at the edge of stability) the duration is cut, and a comment says so (each such
case was checked by perturbing the NumPy path's q0 by 1e-15, which diverges as much).

What is covered: every registered law on every kind of arm; friction (sign, smooth),
disturbances, substeps, torque limits with and without anti-windup, the full law, the
switching functions, h and eps as run-time inputs; moving references and wrapped joints;
batches (rows == runs alone, threads); divergence (mark and raise); per-run plants and the
cost-only mode; plug-ins, laws that cannot be traced, ``ARM3DOF_NATIVE=0``; the build cache;
determinism.
"""

from __future__ import annotations

import dataclasses
import functools
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
import pytest

from arm3dof import load_robot, load_scenario
from arm3dof.analysis.metrics import cost_j
from arm3dof.controllers import (
    CONTROLLERS,
    SMC,
    Controller,
    available_controllers,
    get_controller,
)
from arm3dof.controllers.gains import resolve_gains
from arm3dof.exceptions import ConfigError, Diverged
from arm3dof.model.batch import PlantBatch
from arm3dof.model.dynamics import Dynamics
from arm3dof.model.mismatch import PlantChange, plant_model
from arm3dof.model.perturbations import Friction
from arm3dof.native import build, loop
from arm3dof.native.build import compiler
from arm3dof.scenarios import ResolvedScenario, resolve_scenario
from arm3dof.simulate import simulate, simulate_cost
from arm3dof.simulate.references import Step
from arm3dof.simulate.result import SimResult

pytestmark = pytest.mark.skipif(compiler() is None, reason="no C compiler here")

ROOT = Path(__file__).resolve().parents[1]
PD_GRAVITY = f"{ROOT / 'examples' / 'controllers' / 'pd_gravity.py'}:PDGravity"
ROBOTS = ["arm3dof", "ur5", "panda", "double_pendulum", "kinova"]
BUILTIN = ["pid", "smc", "stsmc", "ctc", "asta", "istsmc"]
#: collected once: the registered laws (a plug-in loaded later is not a built-in)
LAWS = available_controllers()
#: native − NumPy, absolute: rad, rad/s, rad/s (s), N·m. Rounding is ~1e-13 on these runs.
TOL = {"q": 1e-9, "v": 1e-9, "s": 1e-9, "u": 1e-8}
#: and relative, for the samples just before a divergence (torques of 1e6 N·m)
RTOL = 1e-12
#: the thesis arm's step; 2 s holds the whole transient
SHORT = 2.0
#: a PID derivative gain [N·m·s/rad] that blows RK4 up within 0.06 s on the thesis step,
#: and one that does within 0.03 s
KD_SLOW, KD_FAST = 60.0, 2000.0


class Arm(NamedTuple):
    robot: Any
    dyn: Dynamics
    rs: ResolvedScenario
    wrap: np.ndarray | None


@functools.cache
def arm(name: str, scenario: str = "step") -> Arm:
    """A robot, its Dynamics and its resolved scenario (kinova: continuous joints wrap)."""
    robot = load_robot(name)
    wrap = robot.wrap_mask()
    rs = resolve_scenario(robot, load_scenario(scenario))
    assert rs.plant_model is None  # the nominal plant: the controller's model
    return Arm(robot, Dynamics(robot), rs, wrap if wrap.any() else None)


def _wrapping_step(a: Arm) -> Step:
    """Kinova's step with targets π + 0.2 rad and −(2π + 0.3) rad away on its first two
    continuous joints (0.3 rad on the others): wrapped errors of π − 0.2 and 0.3 rad."""
    assert a.wrap is not None
    cont = np.flatnonzero(a.wrap)
    target = a.rs.q0 + 0.3
    target[cont[0]] += np.pi - 0.1  # π + 0.2 in all
    target[cont[1]] -= 2 * np.pi + 0.6  # −(2π + 0.3) in all
    return Step(target)


def gains_for(law: str | type[Controller], a: Arm) -> dict[str, list[float]]:
    """Thesis gains on the thesis arm where the law has them, else its defaults."""
    return resolve_gains(law, a.robot, a.rs.q0, None, h=a.rs.scenario.h)


def make(spec: str | type[Controller], a: Arm, gains: dict | None = None,
         **options: Any) -> Controller:
    """The law ``spec`` on ``a``'s model with ``gains`` (default: :func:`gains_for`)."""
    cls = get_controller(spec) if isinstance(spec, str) else spec
    return cls(a.dyn, gains_for(cls, a) if gains is None else gains, **options)


def run(a: Arm, ctrl: Controller, backend: str, **kw: Any) -> SimResult:
    """``ctrl`` on ``a``'s scenario (keyword overrides win)."""
    sc = a.rs.scenario
    opts: dict[str, Any] = dict(duration=SHORT, h=sc.h, substeps=sc.substeps,
                                friction=a.rs.friction, disturbance=sc.disturbance,
                                wrap=a.wrap, scenario=sc.name, backend=backend)
    opts.update(kw)
    reference = opts.pop("reference", sc.reference)
    q0 = opts.pop("q0", a.rs.q0)
    return simulate(a.dyn, ctrl, reference, q0, a.rs.v0, **opts)


def both(a: Arm, factory: Any, **kw: Any) -> tuple[SimResult, SimResult]:
    """(NumPy, native) runs, each with a fresh controller from ``factory()``."""
    return run(a, factory(), "numpy", **kw), run(a, factory(), "native", **kw)


def assert_agree(native: SimResult, ref: SimResult) -> None:
    """Same divergence marks; q, v, u, s, e within :data:`TOL` (NaN where NaN)."""
    np.testing.assert_array_equal(native.diverged, ref.diverged)
    np.testing.assert_array_equal(native.diverged_at, ref.diverged_at)
    for name, atol in {**TOL, "e": TOL["q"]}.items():
        x, y = getattr(native, name), getattr(ref, name)
        if y is None:
            assert x is None, name
            continue
        np.testing.assert_allclose(x, y, rtol=RTOL, atol=atol, err_msg=name)


def assert_moves(res: SimResult) -> None:
    """The run is a real one: finite, and the arm moved (not a trivially equal pair)."""
    assert not res.diverged.any()
    assert np.all(np.isfinite(res.q)) and np.all(np.isfinite(res.u))
    assert np.abs(res.q - res.q[:, :1]).max() > 1e-3


def same_bytes(x: SimResult, y: SimResult) -> None:
    for name in ("q", "v", "u", "s", "e", "diverged", "diverged_at"):
        a, b = getattr(x, name), getattr(y, name)
        assert (a is None) == (b is None), name
        if a is not None:
            assert a.tobytes() == b.tobytes(), name


@pytest.fixture
def forget_user_controllers():
    """A plug-in file registers its class; put the registry back afterwards."""
    before = dict(CONTROLLERS)
    yield
    CONTROLLERS.clear()
    CONTROLLERS.update(before)


def test_every_builtin_law_is_registered():
    assert set(BUILTIN) <= set(LAWS)


# -- 1. every law on every arm ---------------------------------------------------------------
@pytest.mark.parametrize("law", LAWS)
@pytest.mark.parametrize("robot", ROBOTS)
def test_every_law_on_every_arm_matches_numpy(robot, law):
    """Each arm's resolved step (thesis friction on the thesis arm, none elsewhere) with the
    law's default gains (the thesis's on its arm); kinova's continuous joints wrap."""
    a = arm(robot)
    ref, nat = both(a, lambda: make(law, a))
    assert_moves(ref)
    assert_agree(nat, ref)


@pytest.mark.parametrize("law", LAWS)
@pytest.mark.parametrize("robot", ROBOTS)
def test_sign_friction_on_every_arm_matches_numpy(robot, law):
    """The thesis's sign friction on every arm. Sign friction at a speed crossing zero
    amplifies rounding: on the double pendulum ASTA's adaptive gain turns a 1e-15
    difference into 1e-5 rad/s within 1 s (the NumPy path from q0 + 1e-15 does the same),
    so the runs stop at 0.5 s. (eps, unused by the sign law, is set to the no-friction
    loop's so that the library built for the step serves: one build per law, not two.)"""
    a = arm(robot)
    friction = Friction(viscous=0.003, coulomb=0.04, eps=1.0)
    ref, nat = both(a, lambda: make(law, a), friction=friction, duration=0.5)
    assert_moves(ref)
    assert_agree(nat, ref)


@pytest.mark.parametrize("law", LAWS)
@pytest.mark.parametrize("robot", ROBOTS)
def test_moving_reference_matches_numpy(robot, law):
    """The sine scenario: the feed-forward's C(q, q̇) q̇r and M q̈r are nonzero (the step
    leaves them zero). Panda under PID (and SMC, ASTA) amplifies rounding from 1.2 s on,
    to 2e-9 N·m at 1.5 s, and the double pendulum under ASTA departs by 9 rad/s after 2 s;
    the NumPy path from q0 + 1e-15 does the same, so the runs stop at 1 s."""
    a = arm(robot, "sine")
    ref, nat = both(a, lambda: make(law, a), duration=1.0)
    assert np.abs(ref.v_ref).max() > 0.1 and np.abs(ref.a_ref).max() > 0.1
    assert_moves(ref)
    assert_agree(nat, ref)


@pytest.mark.parametrize("law", LAWS)
def test_wrapped_errors_match_numpy(law):
    """Kinova's continuous joints far from their targets (:func:`_wrapping_step`): the law
    sees wrapped errors (a floor-based wrap in the C, np.remainder on NumPy)."""
    a = arm("kinova")
    ref, nat = both(a, lambda: make(law, a), reference=_wrapping_step(a))
    cont = np.flatnonzero(a.wrap)
    assert np.abs(ref.e[0, 0, cont[:2]] - [np.pi - 0.2, 0.3]).max() < 1e-9
    assert_moves(ref)
    assert_agree(nat, ref)


# -- 2. the options --------------------------------------------------------------------------
STEP = load_scenario("step")
SMOOTH = dataclasses.replace(STEP.friction, law="smooth")
LIMITS = [6.0, 30.0, 10.0]  # [N·m]: every law saturates on the thesis step
OPTION_CASES: list[tuple[str, dict, dict]] = []
for _law in BUILTIN:
    OPTION_CASES += [
        (_law, {}, {"friction": SMOOTH}),
        (_law, {}, {"friction": dataclasses.replace(SMOOTH, eps=0.05)}),
        (_law, {}, {"friction": None}),
        (_law, {}, {"scenario_name": "disturbance"}),
        (_law, {}, {"substeps": 3}),
        (_law, {"torque_limit": LIMITS}, {}),
    ]
for _law in ("pid", "stsmc", "asta", "istsmc"):
    OPTION_CASES += [(_law, {"torque_limit": LIMITS, "anti_windup": aw}, {})
                     for aw in (True, False)]
    OPTION_CASES.append((_law, {"torque_limit": LIMITS, "anti_windup": False},
                         {"scenario_name": "disturbance", "substeps": 3}))
for _law in ("smc", "stsmc", "asta", "istsmc"):
    OPTION_CASES += [(_law, {"law": "full"}, {}),
                     (_law, {"law": "full"}, {"scenario_name": "sine"})]
for _law in ("smc", "stsmc", "asta"):
    OPTION_CASES += [(_law, {"switching": sw}, {}) for sw in ("sign", "tanh", "sat")]
    OPTION_CASES += [(_law, {"switching": sw, "eps": 0.3}, {}) for sw in ("tanh", "sat")]
for _law in ("pid", "stsmc", "asta", "istsmc"):
    OPTION_CASES.append((_law, {}, {"h": 0.005}))


def _case_id(case: tuple[str, dict, dict]) -> str:
    law, opts, kw = case
    parts = [law] + [f"{k}={v}" for k, v in opts.items()]
    for k, v in kw.items():
        if k == "friction":
            v = "none" if v is None else f"{v.law}{v.eps:g}"
        parts.append(f"{k}={v}")
    return "-".join(parts).replace(" ", "")


@pytest.mark.parametrize("case", OPTION_CASES, ids=[_case_id(c) for c in OPTION_CASES])
def test_options_match_numpy(case):
    """The thesis arm's step (2 s) under each option; none of these amplifies rounding there
    (the largest difference seen is 2e-10 N·m, a PID under torque limits without anti-windup)."""
    law, opts, kw = case
    kw = dict(kw)
    a = arm("arm3dof", kw.pop("scenario_name", "step"))
    ref, nat = both(a, lambda: make(law, a, **opts), **kw)
    assert_moves(ref)
    if "torque_limit" in opts:  # the limits bind, so the saturated branch is compared
        assert np.isclose(np.abs(ref.u), LIMITS).any()
    assert_agree(nat, ref)


@pytest.mark.parametrize("robot", ["ur5", "panda"])
def test_smooth_friction_and_disturbance_on_another_arm(robot):
    a = arm(robot, "disturbance")
    friction = Friction(viscous=0.003, coulomb=0.04, law="smooth", eps=0.01)
    ref, nat = both(a, lambda: make("stsmc", a, torque_limit=5.0, anti_windup=False),
                    friction=friction, substeps=2)
    assert_moves(ref)
    assert_agree(nat, ref)


def test_h_and_eps_are_inputs_not_builds(capfd):
    """A new h or eps runs the library already built for the law (no compile line) and
    still matches NumPy: the values reach the generated code at run time."""
    a = arm("arm3dof")
    run(a, make("stsmc", a), "native")  # built now if it is not yet
    capfd.readouterr()
    for opts, kw in (({"eps": 0.2}, {}), ({}, {"h": 0.005}), ({"eps": 2.0}, {"h": 0.004})):
        ref, nat = both(a, lambda opts=opts: make("stsmc", a, **opts), **kw)
        assert_agree(nat, ref)
    assert "compiling" not in capfd.readouterr().err


# -- 3. batches --------------------------------------------------------------------------------
def _scaled_gains(law: str, a: Arm, scale: np.ndarray) -> dict[str, np.ndarray]:
    return {g: np.asarray(v, dtype=float)[None, :] * scale[:, None]
            for g, v in gains_for(law, a).items()}


@pytest.mark.parametrize("law", BUILTIN)
@pytest.mark.parametrize("robot", ["arm3dof", "ur5"])
def test_batch_rows_equal_runs_alone(robot, law):
    """B = 3 rows of gains and initial states: each native row is bit-identical to the
    same run alone (native), and the batch matches the NumPy batch."""
    a = arm(robot, "disturbance")
    scale = np.array([1.0, 0.8, 1.2])
    gains = _scaled_gains(law, a, scale)
    n = a.robot.nv
    q0 = a.rs.q0 + 0.05 * np.arange(3)[:, None] * np.linspace(-1, 1, n)[None, :]
    cls = get_controller(law)
    batch = run(a, cls(a.dyn, gains), "native", q0=q0)
    assert batch.batch == 3
    assert_agree(batch, run(a, cls(a.dyn, gains), "numpy", q0=q0))
    for b in range(3):
        alone = run(a, cls(a.dyn, {g: v[b] for g, v in gains.items()}), "native", q0=q0[b])
        for name in ("q", "v", "u", "s"):
            x, y = getattr(batch, name), getattr(alone, name)
            if x is not None:
                assert x[b].tobytes() == y[0].tobytes(), (name, b)


@pytest.mark.parametrize("law", ["pid", "istsmc"])
def test_threads_give_identical_bytes(law):
    """Runs taken by one or two threads (and the default) give the same bytes, a diverged
    run included (its thread moves on to the next run early)."""
    a = arm("arm3dof", "disturbance")
    scale = np.array([1.0, 0.7, 1.3, 0.9, 1.1])
    gains = _scaled_gains(law, a, scale)
    if law == "pid":
        gains["kd"] = gains["kd"].copy()
        gains["kd"][1] = KD_SLOW
    cls = get_controller(law)
    runs = [run(a, cls(a.dyn, gains), "native", threads=t) for t in (1, 2, None, 2)]
    assert runs[0].diverged.tolist() == [False, law == "pid", False, False, False]
    for other in runs[1:]:
        same_bytes(runs[0], other)
    costs = [simulate_cost(a.dyn, cls(a.dyn, gains), a.rs.scenario.reference, a.rs.q0,
                           w=0.05, duration=SHORT, friction=a.rs.friction,
                           disturbance=a.rs.scenario.disturbance, backend="native",
                           threads=t) for t in (1, 2)]
    assert costs[0].tobytes() == costs[1].tobytes()


# -- 4. divergence -----------------------------------------------------------------------------
def _pid_rows(a: Arm, kd: list[float]):
    g = gains_for("pid", a)
    return get_controller("pid")(a.dyn, {"kp": g["kp"], "ki": g["ki"],
                                         "kd": np.array(kd)[:, None]})


def test_diverging_rows_are_marked_at_the_same_sample():
    a = arm("arm3dof")
    kd = [gains_for("pid", a)["kd"][0], KD_SLOW, KD_FAST, 2 * gains_for("pid", a)["kd"][0]]
    ref, nat = both(a, lambda: _pid_rows(a, kd))
    np.testing.assert_array_equal(ref.diverged, [False, True, True, False])
    assert ref.diverged_at[1] > ref.diverged_at[2] > 0  # the rows diverge at different times
    assert_agree(nat, ref)
    for b in (1, 2):
        k = int(round(nat.diverged_at[b] / nat.h))
        for name in ("q", "v", "u", "e"):
            arr = getattr(nat, name)[b]
            assert np.all(np.isfinite(arr[:k])) and np.all(np.isnan(arr[k:])), name


def test_a_speed_limit_marks_the_same_rows():
    """A row whose speed passes max_speed (not a blow-up) is marked at the same sample."""
    a = arm("arm3dof")
    gains = _scaled_gains("smc", a, np.array([1.0, 2.0]))
    cls = get_controller("smc")
    free = run(a, cls(a.dyn, gains), "numpy")
    peaks = np.abs(free.v).max(axis=(1, 2))
    assert peaks[0] != pytest.approx(peaks[1], rel=0.05)
    limit = float(peaks.mean())
    ref, nat = both(a, lambda: cls(a.dyn, gains), max_speed=limit)
    assert ref.diverged.sum() == 1
    assert_agree(nat, ref)


@pytest.mark.parametrize("case", ["kd-slow", "kd-fast", "max-speed"])
def test_a_single_diverging_run_raises_at_the_same_time(case):
    a = arm("arm3dof")
    errors = []
    for backend in ("numpy", "native"):
        if case == "max-speed":
            ctrl, kw = make("smc", a), {"max_speed": 0.5}
        else:
            ctrl, kw = _pid_rows(a, [KD_SLOW if case == "kd-slow" else KD_FAST]), {}
        with pytest.raises(Diverged) as info:
            run(a, ctrl, backend, **kw)
        errors.append(info.value)
    assert errors[0].time > 0
    assert errors[1].time == errors[0].time
    assert errors[1].runs == errors[0].runs == [0]
    assert str(errors[1]) == str(errors[0])


def test_a_batch_raises_at_its_first_divergence_like_numpy():
    a = arm("arm3dof")
    kd = [gains_for("pid", a)["kd"][0], KD_SLOW, KD_FAST]
    errors = []
    for backend in ("numpy", "native"):
        with pytest.raises(Diverged) as info:
            run(a, _pid_rows(a, kd), backend, on_divergence="raise")
        errors.append(info.value)
    assert errors[0].runs == [2]
    assert (errors[1].time, errors[1].runs) == (errors[0].time, errors[0].runs)


# -- 5. per-run plants and the cost -------------------------------------------------------------
def _plants(a: Arm, payloads: list[float], frictions: list[Friction | None]) -> PlantBatch:
    return PlantBatch([plant_model(a.robot, PlantChange(payload=p)) for p in payloads],
                      frictions)


PAYLOADS = {"arm3dof": [0.0, 0.5, 1.5], "ur5": [0.0, 0.5, 2.0]}  # [kg]: the thesis PID
# diverges under 2 kg on the thesis arm


@pytest.mark.parametrize(("robot", "law"), [("arm3dof", law) for law in BUILTIN]
                         + [("ur5", "stsmc"), ("ur5", "istsmc")])
def test_per_run_plants_match_numpy_and_each_plant_alone(robot, law):
    """Three payloads with their own friction (none, the thesis's, twice it): the native
    batch matches the NumPy batch, and each row matches that plant simulated alone (native,
    a Dynamics of the changed model), so each run reads its own parameters."""
    a = arm(robot)
    fr = Friction(viscous=0.003, coulomb=0.04)
    frictions = [None, fr, fr.scaled(2.0)]
    plants = _plants(a, PAYLOADS[robot], frictions)
    ctrl = functools.partial(make, law, a, _scaled_gains(law, a, np.ones(3)))
    sc = a.rs.scenario
    kw = dict(duration=SHORT, h=sc.h, wrap=a.wrap)
    ref = simulate(plants, ctrl(), sc.reference, a.rs.q0, backend="numpy", **kw)
    nat = simulate(plants, ctrl(), sc.reference, a.rs.q0, backend="native", **kw)
    assert_moves(ref)
    assert_agree(nat, ref)
    assert np.abs(ref.q[2] - ref.q[0]).max() > 1e-3  # the payloads matter
    for b, (payload, f) in enumerate(zip(PAYLOADS[robot], frictions, strict=True)):
        one = Dynamics(plant_model(a.robot, PlantChange(payload=payload)))
        alone = simulate(one, make(law, a), sc.reference, a.rs.q0, friction=f,
                         backend="native", **kw)
        for name, atol in TOL.items():
            x = getattr(nat, name)
            if x is not None:
                np.testing.assert_allclose(x[b], getattr(alone, name)[0], rtol=0, atol=atol,
                                           err_msg=f"{name} of run {b}")


def _cost_case(case: str):
    """(arm, plant, controller factory, simulate keywords) of a cost case."""
    a = arm("kinova" if case == "kinova-wrap" else "arm3dof",
            "disturbance" if case == "disturbance" else "step")
    sc = a.rs.scenario
    kw = dict(duration=SHORT, h=sc.h, friction=a.rs.friction, disturbance=sc.disturbance,
              wrap=a.wrap, reference=_wrapping_step(a) if case == "kinova-wrap"
              else sc.reference)
    if case == "plants":
        fr = Friction(viscous=0.003, coulomb=0.04)
        plant = _plants(a, PAYLOADS["arm3dof"], [fr, None, fr.scaled(3.0)])
        kw["friction"] = None
        return a, plant, lambda: make("stsmc", a, _scaled_gains("stsmc", a, np.ones(3))), kw
    if case == "diverging":
        kd = [gains_for("pid", a)["kd"][0], KD_SLOW]
        return a, a.dyn, lambda: _pid_rows(a, kd), kw
    law = {"kinova-wrap": "stsmc", "disturbance": "asta"}.get(case, case)
    return a, a.dyn, lambda: make(law, a), kw


COST_CASES = [*BUILTIN, "kinova-wrap", "disturbance", "plants", "diverging"]


@pytest.mark.parametrize("case", COST_CASES)
def test_simulate_cost_equals_cost_j(case):
    """J from the native loop's cost mode equals cost_j of the recorded run, native (to the
    order of a sum) and NumPy (to rounding); a diverged run costs inf in both."""
    a, plant, factory, kw = _cost_case(case)
    ctrl = factory()
    w = type(ctrl).cost_weight
    reference = kw.pop("reference")
    cost = simulate_cost(plant, ctrl, reference, a.rs.q0, w=w, backend="native", **kw)
    assert cost is not None and cost.shape == (ctrl.batch,)
    mark = {"on_divergence": "mark"}
    nat = cost_j(simulate(plant, factory(), reference, a.rs.q0, backend="native",
                          **kw, **mark), w)
    ref = cost_j(simulate(plant, factory(), reference, a.rs.q0, backend="numpy",
                          **kw, **mark), w)
    np.testing.assert_array_equal(np.isinf(cost), np.isinf(ref))
    assert np.isinf(cost).any() == (case == "diverging")
    finite = np.isfinite(ref)
    assert np.all(ref[finite] > 0)
    np.testing.assert_allclose(cost[finite], nat[finite], rtol=1e-13, atol=0)
    np.testing.assert_allclose(cost[finite], ref[finite], rtol=1e-10, atol=0)
    auto = simulate_cost(plant, factory(), reference, a.rs.q0, w=w, backend="auto", **kw)
    assert auto is not None and auto.tobytes() == cost.tobytes()
    assert simulate_cost(plant, factory(), reference, a.rs.q0, w=w, backend="numpy",
                         **kw) is None


# -- 6. plug-ins and laws that cannot be traced ---------------------------------------------------
@pytest.mark.usefixtures("forget_user_controllers")
@pytest.mark.parametrize("robot", ["arm3dof", "ur5"])
def test_the_example_plugin_runs_natively(robot):
    cls = get_controller(PD_GRAVITY)
    assert cls.native_law()
    a = arm(robot)
    ref, nat = both(a, lambda: make(cls, a))  # "native" raises if it cannot run it
    assert_moves(ref)
    assert_agree(nat, ref)


class ComputeOnly(Controller):
    """A plug-in written the old way: compute() only (PD with gravity, NumPy)."""

    name = "compute_only_test"
    gain_names = ("kp", "kd")

    @classmethod
    def default_gains(cls, design):
        return {"kp": 100.0 * design.inertia, "kd": 30.0 * design.inertia}

    def compute(self, q, v, q_ref, v_ref, a_ref, moving):
        g = self.gains
        return self.model.gravity(q) - g["kp"] * (q - q_ref) - g["kd"] * (v - v_ref), None


class BranchingLaw(SMC):
    """SMC with a Python ``if`` on a value: fine on NumPy arrays, no truth value on a
    symbol."""

    name = "branching_test"

    def control(self, ops, g, state, q, v, q_ref, v_ref, a_ref):
        u, s, new = super().control(ops, g, state, q, v, q_ref, v_ref, a_ref)
        if s[0, 0] > 100.0:  # never true here: the NumPy result is SMC's
            u = u * 0.5
        return u, s, new


class AnyLaw(SMC):
    """The same with NumPy's ``.any()`` on a comparison: a symbol has no ``.any``."""

    name = "any_test"

    def control(self, ops, g, state, q, v, q_ref, v_ref, a_ref):
        u, s, new = super().control(ops, g, state, q, v, q_ref, v_ref, a_ref)
        if (ops.abs(s) > 100.0).any():
            u = u * 0.5
        return u, s, new


class FloatLaw(SMC):
    """A law that takes a Python number of a value: ``float()`` of a CasADi symbol is NaN."""

    name = "float_test"

    def control(self, ops, g, state, q, v, q_ref, v_ref, a_ref):
        u, s, new = super().control(ops, g, state, q, v, q_ref, v_ref, a_ref)
        scale = np.clip(100.0 / (abs(float(s[0, 0])) + 1e-9), 0.0, 1.0)  # 1 here
        return u * scale, s, new


def _smc_gains(a: Arm) -> dict:
    return gains_for("smc", a)


@pytest.mark.parametrize("cls", [ComputeOnly, BranchingLaw])
def test_a_law_the_native_loop_cannot_take_falls_back(cls):
    """backend='auto' gives exactly the NumPy path's result; 'native' refuses in one line
    naming the law."""
    a = arm("arm3dof")
    gains = None if cls is ComputeOnly else _smc_gains(a)
    ref = run(a, make(cls, a, gains), "numpy")
    assert_moves(ref)
    same_bytes(run(a, make(cls, a, gains), "auto"), ref)
    with pytest.raises(ConfigError) as info:
        run(a, make(cls, a, gains), "native")
    msg = str(info.value)
    assert "\n" not in msg and cls.name in msg and "native" in msg
    w = cls.cost_weight
    assert simulate_cost(a.dyn, make(cls, a, gains), a.rs.scenario.reference, a.rs.q0,
                         w=w, duration=SHORT, friction=a.rs.friction) is None


def test_a_law_using_numpy_methods_falls_back():
    a = arm("arm3dof")
    ref = run(a, make(AnyLaw, a, _smc_gains(a)), "numpy")
    same_bytes(run(a, make(AnyLaw, a, _smc_gains(a)), "auto"), ref)
    with pytest.raises(ConfigError):
        run(a, make(AnyLaw, a, _smc_gains(a)), "native")


def test_a_law_taking_python_numbers_of_values_is_not_traced_to_nan():
    a = arm("arm3dof")
    ref = run(a, make(FloatLaw, a, _smc_gains(a)), "numpy")
    assert_moves(ref)
    auto = run(a, make(FloatLaw, a, _smc_gains(a)), "auto")
    assert_agree(auto, ref)


class ScaledPD(Controller):
    """A plug-in with an option of its own (a constructor argument the law reads)."""

    name = "scaled_pd_test"
    gain_names = ("kp", "kd")

    @classmethod
    def default_gains(cls, design):
        return {"kp": 100.0 * design.inertia, "kd": 30.0 * design.inertia}

    def __init__(self, model, gains, *, scale: float = 1.0, **options):
        super().__init__(model, gains, **options)
        self.scale = float(scale)

    def control(self, ops, g, state, q, v, q_ref, v_ref, a_ref):
        fb = g["kp"] * self.error(q, q_ref, ops) + g["kd"] * (v - v_ref)
        return self.saturate(ops.gravity(q) - self.scale * fb, ops), None, {}


def test_a_plugin_option_of_its_own_reaches_the_native_law():
    a = arm("arm3dof")
    gains = {"kp": [200.0, 400.0, 100.0], "kd": [40.0, 60.0, 20.0]}
    for scale in (1.0, 0.5):
        ref, nat = both(a, lambda scale=scale: ScaledPD(a.dyn, gains, scale=scale))
        assert_moves(ref)
        assert_agree(nat, ref)


# -- 7. ARM3DOF_NATIVE=0 ---------------------------------------------------------------------------
def test_native_off_by_environment(monkeypatch):
    a = arm("arm3dof")
    run(a, make("stsmc", a), "native")  # compiled and loaded: still not used below
    monkeypatch.setenv("ARM3DOF_NATIVE", "0")
    ref = run(a, make("stsmc", a), "numpy")
    auto = run(a, make("stsmc", a), "auto")
    same_bytes(auto, ref)
    with pytest.raises(ConfigError, match="ARM3DOF_NATIVE=0") as info:
        run(a, make("stsmc", a), "native")
    assert "\n" not in str(info.value)
    assert simulate_cost(a.dyn, make("stsmc", a), a.rs.scenario.reference, a.rs.q0, w=0.05,
                         duration=SHORT, friction=a.rs.friction) is None
    monkeypatch.setenv("ARM3DOF_NATIVE", "1")
    back = run(a, make("stsmc", a), "auto")
    assert back.q.tobytes() != ref.q.tobytes()  # native again: it rounds differently
    assert_agree(back, ref)


# -- 8. the build and its cache -------------------------------------------------------------
def test_first_use_compiles_once_then_the_cache_serves(tmp_path, monkeypatch, capfd):
    """With an empty cache and no library loaded, the first 'auto' call compiles (two lines
    on stderr) and runs natively (since HEAD 49f4f2f builds are waited for, also for
    'auto': the path never depends on timing); later calls and a fresh process (a fresh
    Builds) print nothing and give the same bytes."""
    monkeypatch.setenv("ARM3DOF_CACHE", str(tmp_path / "cache"))
    monkeypatch.setattr(loop, "BUILDS", build.Builds())
    a = arm("arm3dof")
    ref = run(a, make("asta", a), "numpy")
    capfd.readouterr()
    first = run(a, make("asta", a), "auto")
    err = capfd.readouterr().err
    assert "arm3dof: compiling the native closed loop for asta on this 3-joint arm" in err
    assert "compiled in" in err
    libs = list((tmp_path / "cache").glob("loop-*.so"))
    assert len(libs) == 1
    assert first.q.tobytes() != ref.q.tobytes()  # the native path ran
    assert_agree(first, ref)
    again = run(a, make("asta", a), "auto")
    native = run(a, make("asta", a), "native")
    assert capfd.readouterr().err == ""
    same_bytes(again, first)
    same_bytes(native, first)
    monkeypatch.setattr(loop, "BUILDS", build.Builds())  # a new process: loads the file
    fresh = run(a, make("asta", a), "auto")
    assert capfd.readouterr().err == ""
    same_bytes(fresh, first)
    assert list((tmp_path / "cache").glob("loop-*.so")) == libs


# -- 9. determinism -------------------------------------------------------------------------
@pytest.mark.parametrize("law", ["stsmc", "istsmc"])
def test_same_inputs_same_bytes(law):
    """The seeded disturbance: the same seed gives the same bytes on the native path, record
    and cost alike; another seed another run."""
    a = arm("arm3dof", "disturbance")
    sc = a.rs.scenario
    x = run(a, make(law, a), "native")
    y = run(a, make(law, a), "native", disturbance=load_scenario("disturbance").disturbance)
    same_bytes(x, y)
    other = run(a, make(law, a), "native",
                disturbance=load_scenario("disturbance", seed=1).disturbance)
    assert other.q.tobytes() != x.q.tobytes()
    costs = [simulate_cost(a.dyn, make(law, a), sc.reference, a.rs.q0, w=0.05,
                           duration=SHORT, friction=a.rs.friction,
                           disturbance=sc.disturbance, backend="native") for _ in range(2)]
    assert costs[0].tobytes() == costs[1].tobytes()
