"""Property and fuzz tests (hypothesis): gains, initial states, scenario TOML, URDF values.

The contract under test: every entry point either returns a valid, finite result or raises
its documented error (``InvalidGains``, ``Diverged``, ``ConfigError`` and its subclasses),
never anything else. Examples are derandomised and kept few, so each test takes seconds.
"""

from __future__ import annotations

import copy
import math
import tempfile
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import tomli_w
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from arm3dof.controllers import CONTROLLERS, get_controller
from arm3dof.controllers.gains import resolve_gains
from arm3dof.exceptions import ConfigError, Diverged, InvalidGains
from arm3dof.model.dynamics import Dynamics
from arm3dof.model.perturbations import Friction
from arm3dof.presets import get_preset
from arm3dof.robots import bundled_urdf_dir, load_robot
from arm3dof.scenarios import (
    Scenario,
    available_scenarios,
    load_scenario,
    scenario_from_dict,
)
from arm3dof.scenarios.scenario import _builtin_dir
from arm3dof.simulate import simulate
from arm3dof.simulate.references import Step
from arm3dof.util.tomlfile import read_toml

THESIS_BOUNDS = {n: get_preset("thesis").bounds(n) for n in CONTROLLERS
                 if get_preset("thesis").bounds(n) is not None}

FUZZ = settings(max_examples=150, deadline=None, derandomize=True, database=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much,
                                       HealthCheck.function_scoped_fixture])
FEW = settings(FUZZ, max_examples=40)

ARM = load_robot("arm3dof")
DYN = Dynamics(ARM)
PENDULUM = load_robot("double_pendulum")

#: anything a TOML value or a Python caller could hand over (integers: TOML's int64; larger
#: ones are the bug of test_integers_beyond_int64)
NUMBERS = st.one_of(st.floats(allow_nan=True, allow_infinity=True),
                    st.integers(-2**63, 2**63 - 1))
LEAF = st.one_of(st.none(), st.booleans(), NUMBERS, st.text(max_size=6),
                 st.sampled_from(["step", "setpoints", "ramp", "sine", "rect", "half-sine",
                                  "uniform", "gaussian", "smooth", "sign", "auto", "middle",
                                  "neutral", "urdf", "none", "scenario"]))
VALUE = st.recursive(LEAF, lambda c: st.one_of(st.lists(c, max_size=4),
                                               st.dictionaries(st.text(max_size=6), c,
                                                               max_size=3)),
                     max_leaves=8)


def finite(*arrays: np.ndarray) -> bool:
    return all(bool(np.all(np.isfinite(a))) for a in arrays)


# -- gains --------------------------------------------------------------------------------
@FUZZ
@given(name=st.sampled_from(sorted(CONTROLLERS)), data=st.data())
def test_any_gain_values_are_valid_or_invalid_gains(name, data):
    """Scalars, lists of any length, nested lists, NaN, inf, negatives, strings, None, an
    extra or a missing name: a controller with finite, correctly signed (B, n) gains, or
    InvalidGains."""
    cls = CONTROLLERS[name]
    value = st.one_of(NUMBERS, st.lists(NUMBERS, max_size=5),
                      st.lists(st.lists(NUMBERS, min_size=3, max_size=3), min_size=1,
                               max_size=3), LEAF)
    gains: dict[str, Any] = {g: data.draw(value, label=g) for g in cls.gain_names}
    if data.draw(st.booleans(), label="extra"):
        gains[data.draw(st.text(max_size=3), label="extra name")] = 1.0
    if data.draw(st.booleans(), label="drop"):
        gains.pop(data.draw(st.sampled_from(cls.gain_names), label="dropped"))
    try:
        ctrl = cls(DYN, gains)
    except InvalidGains:
        return
    assert set(ctrl.gains) == set(cls.gain_names)
    for g, a in ctrl.gains.items():
        assert a.shape == (ctrl.batch, 3)
        assert finite(a) and np.all(a >= 0)
        if g in cls.strictly_positive:
            assert np.all(a > 0)


@FEW
@given(name=st.sampled_from(sorted(CONTROLLERS)), data=st.data())
def test_gains_through_run_experiment(name, data):
    """The same through the API a run uses (gains resolved, then the controller built):
    an Experiment with finite results, InvalidGains, or Diverged. (Strings and ragged
    lists are the bug xfailed as test_input_cli_errors.py's gains-not-numeric.)"""
    from arm3dof.studies.experiment import run_experiment

    cls = CONTROLLERS[name]
    value = st.one_of(NUMBERS, st.lists(NUMBERS, max_size=4))
    gains = {g: data.draw(value, label=g) for g in cls.gain_names}
    scenario = load_scenario("step").with_options(duration=0.05)
    with np.errstate(all="ignore"):
        try:
            exp = run_experiment(ARM, scenario, [name], gains={name: gains})
        except (InvalidGains, Diverged):
            return
    res = exp.results[name]
    assert finite(res.q, res.v, res.u)


@FUZZ
@given(name=st.sampled_from(sorted(CONTROLLERS)), bad=st.sampled_from(
    [math.nan, math.inf, -math.inf, -1.0, -1e-300]), joint=st.integers(0, 2),
    which=st.integers(0, 10))
def test_non_finite_or_negative_gain_is_refused(name, bad, joint, which):
    """A NaN, inf or negative entry anywhere gives InvalidGains naming the gain and joint."""
    cls = CONTROLLERS[name]
    gains = {g: [1.0, 1.0, 1.0] for g in cls.gain_names}
    g = cls.gain_names[which % len(cls.gain_names)]
    gains[g][joint] = bad
    with pytest.raises(InvalidGains, match=rf"gain '{g}' of joint {joint + 1}"):
        cls(DYN, gains)


@FUZZ
@given(name=st.sampled_from(sorted(CONTROLLERS)), size=st.integers(0, 30),
       rows=st.integers(1, 3))
def test_gain_vectors_of_the_wrong_size(name, size, rows):
    """PSO vectors of any size: split into gains, or InvalidGains naming the layout."""
    cls = CONTROLLERS[name]
    x = np.ones((rows, size))
    try:
        gains = cls.gains_from_vector(x, 3)
    except InvalidGains as exc:
        assert size != cls.vector_size(3)
        assert "entries" in str(exc)
        return
    assert size == cls.vector_size(3)
    assert all(v.shape[0] == rows for v in gains.values())


def _gain_vectors(name: str, scale: tuple[float, float]):
    """Vectors inside the thesis's PSO bounds, scaled by a factor drawn from ``scale``."""
    lo, hi = (np.asarray(b, dtype=float) for b in THESIS_BOUNDS[name])
    return st.tuples(st.lists(st.floats(0, 1), min_size=lo.size, max_size=lo.size),
                     st.floats(*scale)).map(lambda t: (lo + (hi - lo) * np.array(t[0])) * t[1])


def _simulate_gains(name: str, x: np.ndarray, duration: float = 0.5, batch: bool = False):
    cls = CONTROLLERS[name]
    xs = np.atleast_2d(x)
    try:
        ctrl = cls(DYN, cls.gains_from_vector(xs, 3))
    except InvalidGains:
        # only the strictly positive gains may refuse a zero drawn at a bound
        assert any(np.any(v <= 0) for g, v in cls.gains_from_vector(xs, 3).items()
                   if g in cls.strictly_positive)
        return None
    return simulate(DYN, ctrl, Step((6.0, 2.0, 3.0)), np.array([5.0, 1.0, 1.0]),
                    duration=duration, h=0.01, friction=Friction(), backend="numpy",
                    on_divergence="mark" if batch else "raise")


@FEW
@given(data=st.data(), name=st.sampled_from(sorted(THESIS_BOUNDS)))
def test_gains_within_bounds_give_finite_runs_or_diverge(data, name):
    x = data.draw(_gain_vectors(name, (0.0, 1.0)))
    try:
        res = _simulate_gains(name, x)
    except Diverged as exc:
        assert exc.time > 0
        return
    if res is not None:
        assert finite(res.q, res.v, res.u, res.e)


@FEW
@given(data=st.data(), name=st.sampled_from(sorted(THESIS_BOUNDS)))
def test_gains_far_outside_bounds_give_finite_runs_or_diverge(data, name):
    x = data.draw(_gain_vectors(name, (1.0, 1e8)))
    try:
        res = _simulate_gains(name, x)
    except Diverged as exc:
        assert exc.time > 0 and "diverged" in str(exc)
        return
    if res is not None:
        assert finite(res.q, res.v, res.u, res.e)


@FEW
@given(data=st.data(), name=st.sampled_from(sorted(THESIS_BOUNDS)))
def test_a_swarm_marks_its_diverged_runs(data, name):
    """A batch (a PSO swarm) never raises: diverged runs are marked, the others finite."""
    x = np.stack([data.draw(_gain_vectors(name, (0.0, 1e6))) for _ in range(4)])
    x = np.maximum(x, 1e-3)  # keep strictly positive gains positive
    res = _simulate_gains(name, x, batch=True)
    assert res is not None
    ok = ~np.asarray(res.diverged)
    assert finite(res.q[ok], res.v[ok], res.u[ok])


# -- initial states -----------------------------------------------------------------------
STATE = st.lists(st.floats(allow_nan=True, allow_infinity=True), min_size=3, max_size=3)
# the thesis's preset where a law has one, else its defaults for the thesis arm
CTRLS = {n: get_controller(n)(DYN, resolve_gains(n, ARM, np.array([5.0, 1.0, 1.0]), None))
         for n in sorted(CONTROLLERS)}


@FUZZ
@given(name=st.sampled_from(sorted(CTRLS)), q0=STATE, v0=STATE, substeps=st.integers(1, 3))
def test_any_initial_state_gives_a_finite_run_or_a_documented_error(name, q0, v0, substeps):
    """Random (also NaN, inf, 1e300) initial states: a finite result, Diverged, or a
    ConfigError that says the state must be finite (and only for a non-finite state)."""
    with np.errstate(all="ignore"):
        try:
            res = simulate(DYN, CTRLS[name], Step((1.0, 1.0, 1.0)), np.array(q0),
                           np.array(v0), duration=0.2, h=0.01, substeps=substeps,
                           backend="numpy")
        except Diverged:
            return
        except ConfigError as exc:
            assert "initial state must be finite" in str(exc)
            assert not finite(np.array(q0), np.array(v0))
            return
    assert finite(np.array(q0), np.array(v0))
    assert finite(res.q, res.v, res.u)


@FEW
@given(dq=st.lists(st.floats(-0.5, 0.5), min_size=3, max_size=3),
       v0=st.lists(st.floats(-1, 1), min_size=3, max_size=3),
       name=st.sampled_from(sorted(CTRLS)))
def test_initial_states_near_the_thesis_start_stay_finite(dq, v0, name):
    """Near the thesis's start [5, 1, 1] rad the gains a run would get never diverge: the
    thesis's where the preset has them, else the law's defaults designed at the run's own
    start and over the step it makes, as every command designs them.

    (Not everywhere: near the upright pose, e.g. q = [0, 1.5, 3], M11 of the point-mass arm
    is ~0.006 kg·m², the fixed PID gains make RK4 at h = 0.01 s unstable, and the run ends
    with Diverged — the documented answer. Nor with defaults designed for another start:
    ASTA's defaults for [5, 1, 1] diverge from [5, 1, 0.5]; tests/test_design_path.py.)
    """
    q0 = np.array([5.0, 1.0, 1.0]) + dq
    ctrl = get_controller(name)(DYN, resolve_gains(name, ARM, q0, None,
                                                   passes=np.array([[6.0, 2.0, 3.0]])))
    res = simulate(DYN, ctrl, Step((6.0, 2.0, 3.0)), q0,
                   np.array(v0), duration=0.5, h=0.01, friction=Friction(), backend="numpy")
    assert finite(res.q, res.v, res.u)


# -- scenario TOML ------------------------------------------------------------------------
BASE = {n: read_toml(_builtin_dir() / f"{n}.toml") for n in available_scenarios()}


def _paths(d: Any, pre: tuple = ()) -> list[tuple]:
    out: list[tuple] = []
    if isinstance(d, dict):
        for k, v in d.items():
            out += [(*pre, k), *_paths(v, (*pre, k))]
    elif isinstance(d, list):
        for i, v in enumerate(d):
            out += [(*pre, i), *_paths(v, (*pre, i))]
    return out


def _exercise(sc: Scenario) -> None:
    """Use a validated scenario the way a run does (may raise ConfigError only)."""
    t = np.linspace(0.0, 1.0, 11)
    for x in sc.reference.sample(t):
        assert np.asarray(x).shape == (t.size, sc.n)
    if sc.disturbance is not None:
        assert np.asarray(sc.disturbance.sample(t, sc.n)).shape == (t.size, sc.n)
    sc.for_robot(PENDULUM)


@FUZZ
@given(name=st.sampled_from(sorted(BASE)), data=st.data(), value=VALUE,
       delete=st.booleans())
def test_mutated_scenarios_load_or_raise_config_error(name, data, value, delete):
    """A shipped scenario with one entry replaced (or deleted), anywhere in its tree:
    a Scenario, or ConfigError."""
    d = copy.deepcopy(BASE[name])
    path = data.draw(st.sampled_from(_paths(d)), label="path")
    # the known bug, xfailed in test_pulse_must_be_a_table
    assume(not (path == ("disturbance", "pulse") and not isinstance(value, list | dict)))
    parent = d
    for k in path[:-1]:
        parent = parent[k]
    if delete:
        del parent[path[-1]]
    else:
        parent[path[-1]] = value
    try:
        _exercise(scenario_from_dict(d, name))
    except ConfigError:
        pass


def test_pulse_must_be_a_table():
    d = copy.deepcopy(BASE["disturbance"])
    d["disturbance"]["pulse"] = 1.5
    with pytest.raises(ConfigError):
        scenario_from_dict(d, "disturbance")


SCENARIO_DICTS = st.fixed_dictionaries({}, optional={
    "description": st.one_of(st.text(max_size=10), NUMBERS),
    "duration": st.one_of(st.floats(-1, 3), NUMBERS, st.text(max_size=3)),
    "h": st.one_of(st.sampled_from([0.01, 0.02, 0.005, 0.03, 0.0, -0.01]), NUMBERS),
    "substeps": st.one_of(st.integers(-1, 4), st.booleans(), st.floats()),
    "open_loop": st.one_of(st.booleans(), st.integers(0, 1)),
    "initial": st.fixed_dictionaries({}, optional={
        "q": st.one_of(st.lists(st.floats(-7, 7), min_size=1, max_size=4), VALUE),
        "v": st.one_of(st.floats(-1, 1), st.lists(st.floats(-1, 1), max_size=4), VALUE)}),
    "reference": st.one_of(
        st.fixed_dictionaries({"kind": st.just("step")}, optional={
            "target": st.lists(st.floats(-7, 7), min_size=1, max_size=4)}),
        st.fixed_dictionaries({"kind": st.just("setpoints")}, optional={
            "times": st.lists(st.floats(0, 2), max_size=3),
            "targets": st.lists(st.lists(st.floats(-7, 7), min_size=3, max_size=3),
                                max_size=3)}),
        st.fixed_dictionaries({"kind": st.just("ramp")}, optional={
            "slope": st.floats(-1, 1), "t0": NUMBERS, "start": VALUE}),
        st.fixed_dictionaries({"kind": st.just("sine")}, optional={
            "amplitude": st.floats(0, 1), "frequency": st.floats(0, 2), "phase": VALUE}),
        st.dictionaries(st.sampled_from(["kind", "target", "slope"]), VALUE, max_size=3)),
    "friction": st.dictionaries(st.sampled_from(["viscous", "coulomb", "law", "eps", "mu"]),
                                st.one_of(st.floats(-1, 1), VALUE), max_size=3),
    "disturbance": st.fixed_dictionaries({}, optional={
        "pulse": st.lists(st.dictionaries(
            st.sampled_from(["amplitude", "start", "end", "joints", "shape"]),
            st.one_of(st.floats(-10, 10), st.lists(st.integers(-2, 5), max_size=3),
                      st.sampled_from(["rect", "half-sine", "tri"])), max_size=5),
            max_size=2),
        "noise": st.dictionaries(st.sampled_from(["amplitude", "kind", "joints", "seed"]),
                                 st.one_of(st.floats(-1, 1), st.integers(-5, 5),
                                           st.sampled_from(["uniform", "gaussian", "pink"]),
                                           st.lists(st.integers(-2, 5), max_size=3)),
                                 max_size=4)}),
    "any_arm": st.dictionaries(st.sampled_from(["start", "offset", "friction",
                                                "pulse_amplitude", "noise_amplitude"]),
                               VALUE, max_size=3),
    "bogus": VALUE,
})


@FUZZ
@given(d=SCENARIO_DICTS, seed=st.one_of(st.integers(-3, 2**40), st.booleans()))
def test_generated_scenario_dicts(d, seed):
    """Scenario tables built from scratch (right and wrong keys, types and values)."""
    try:
        sc = scenario_from_dict(d, "fuzz", seed)
    except ConfigError:
        return
    assert sc.duration > 0 and sc.h > 0 and sc.substeps >= 1  # (sc.n >= 1: the bug below)
    assert finite(np.array(sc.q0), np.array(sc.v0))
    try:
        _exercise(sc)
    except ConfigError:
        pass


def test_empty_initial_q_is_refused():
    with pytest.raises(ConfigError):
        scenario_from_dict({"initial": {"q": []}, "reference": {"kind": "step",
                                                                "target": [0.0]}}, "empty")


def _toml_safe(d: Any) -> Any:
    """Drop what TOML cannot hold (None) so tomli_w can write the table."""
    if isinstance(d, dict):
        return {k: _toml_safe(v) for k, v in d.items() if v is not None}
    if isinstance(d, list):
        return [_toml_safe(v) for v in d if v is not None]
    return d


@FEW
@given(d=SCENARIO_DICTS)
def test_scenario_files_round_trip(d):
    """Through a TOML file: load_scenario gives what scenario_from_dict gives, or the same
    ConfigError."""
    d = _toml_safe(d)
    try:
        text = tomli_w.dumps(d)
    except (TypeError, ValueError):  # e.g. mixed-type arrays TOML 1.0 has no form for
        assume(False)
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "fuzz.toml"
        path.write_text(text, encoding="utf-8")
        try:
            expected = scenario_from_dict(read_toml(path), "fuzz")
        except ConfigError as exc:
            with pytest.raises(ConfigError) as info:
                load_scenario(path)
            assert str(info.value) == str(exc)
            return
        got = load_scenario(path)
        assert (got.q0, got.v0, got.duration, got.h, got.reference) == (
            expected.q0, expected.v0, expected.duration, expected.h, expected.reference)


@FUZZ
@given(text=st.one_of(
    st.text(max_size=200),
    st.lists(st.sampled_from(["[initial]", "q = [1, 2, 3]", "[reference]", 'kind = "step"',
                              "target = [1, 2, 3]", "duration = 1", "h = 0.0", "[[x]]",
                              "[disturbance]", "pulse = 3", "[friction]", "= 1", "q = [",
                              'kind = "sine"', "amplitude = 0.1", "frequency = nan",
                              "substeps = 2", "duration = inf"]), max_size=10)
    .map("\n".join)))
def test_scenario_text(text):
    """Arbitrary UTF-8 text as a scenario file: a Scenario or ConfigError."""
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "fuzz.toml"
        path.write_text(text, encoding="utf-8")
        try:
            sc = load_scenario(path)
        except ConfigError:
            return
    try:
        _exercise(sc)
    except ConfigError:
        pass


@pytest.mark.parametrize("table", [
    {"duration": 2**64},
    {"initial": {"q": [10**400, 0, 0]}},
])
def test_integers_beyond_int64(table):
    d = copy.deepcopy(BASE["step"])
    for k, v in table.items():
        d[k] = {**d[k], **v} if isinstance(v, dict) else v
    with pytest.raises(ConfigError):
        scenario_from_dict(d, "step")


def test_scenario_bytes_not_utf8(tmp_path):
    path = tmp_path / "latin1.toml"
    path.write_bytes("description = 'caf\xe9'\n".encode("latin-1"))
    with pytest.raises(ConfigError):
        load_scenario(path)


ODD = [0.0, -0.01, -1.0, math.nan, math.inf, -math.inf, True, "0.01", 10**400 // 10**399]


@FUZZ
@given(h=st.one_of(st.none(), st.sampled_from([0.01, 0.02, 0.03, 0.001, *ODD]),
                   st.floats(1e-3, 20)),
       duration=st.one_of(st.none(), st.sampled_from([0.1, 1.0, 0.25, *ODD]),
                          st.floats(-10, 100)),
       substeps=st.one_of(st.none(), st.integers(-2, 5), st.booleans(), st.just(1.5)))
def test_time_options(h, duration, substeps):
    """--h/--duration/--substeps of any value: a scenario whose time grid exists, or
    ConfigError (zero, negative, NaN, not a whole number of periods).

    (h is kept >= 1 ms: a tiny h is the MemoryError bug of test_input_cli_errors.py's
    test_huge_step_count.)"""
    from arm3dof.simulate import time_grid

    try:
        sc = BASE_STEP.with_options(h=h, duration=duration, substeps=substeps)
        t = time_grid(sc.duration, sc.h)
    except ConfigError:
        return
    assert sc.h > 0 and sc.duration > 0 and sc.substeps >= 1
    assert t[0] == 0 and abs(t[-1] - sc.duration) <= 1e-9 * max(1.0, sc.duration)


BASE_STEP = load_scenario("step")


# -- URDF values --------------------------------------------------------------------------
URDF_TEXT = (bundled_urdf_dir() / "arm3dof_rods.urdf").read_text()


@FUZZ
@given(data=st.data(), value=st.one_of(
    st.text(max_size=8), NUMBERS.map(repr),
    st.lists(NUMBERS.map(repr), max_size=4).map(" ".join),
    st.sampled_from(["0 0 0", "nan", "-1", "1e400", "package://../x", "/etc/passwd",
                     "floating", "continuous", "prismatic", "fixed", "base_link"])))
def test_mutated_urdf_loads_or_raises_config_error(data, value, capfd):
    """The rods arm with one attribute replaced: a Robot, or a ConfigError (InvalidURDF,
    UnsupportedModel); nothing printed by native code."""
    import xml.etree.ElementTree as ET

    from arm3dof.exceptions import Arm3dofError

    root = ET.fromstring(URDF_TEXT)
    slots = [(el, k) for el in root.iter() for k in el.attrib]
    el, key = data.draw(st.sampled_from(slots), label="attribute")
    el.set(key, value)
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "arm.urdf"
        path.write_text(ET.tostring(root, encoding="unicode"))
        try:
            r = load_robot(urdf=path)
        except Arm3dofError as exc:
            assert isinstance(exc, ConfigError)
            assert "\n" not in str(exc)
        else:
            assert r.nv >= 1 and r.nq == r.nv
            m = Dynamics(r).mass_matrix(np.zeros(r.nq) + 0.3)[0]
            assert finite(m)
    assert capfd.readouterr().err == ""
