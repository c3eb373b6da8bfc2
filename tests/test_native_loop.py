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

import numpy as np
import pytest

from _native import (
    BUILTIN,
    KD_FAST,
    KD_SLOW,
    LAWS,
    ROBOTS,
    SHORT,
    TOL,
    Arm,
    _wrapping_step,
    arm,
    assert_agree,
    assert_moves,
    both,
    gains_for,
    make,
    run,
    same_bytes,
)
from arm3dof import load_scenario
from arm3dof.analysis.metrics import cost_j
from arm3dof.controllers import (
    get_controller,
)
from arm3dof.exceptions import Diverged
from arm3dof.model.batch import PlantBatch
from arm3dof.model.dynamics import Dynamics
from arm3dof.model.mismatch import PlantChange, plant_model
from arm3dof.model.perturbations import Friction
from arm3dof.native.build import compiler
from arm3dof.simulate import simulate, simulate_cost

pytestmark = pytest.mark.skipif(compiler() is None, reason="no C compiler here")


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
