"""The native closed loop with plug-ins and with laws it cannot trace (they fall back to
the NumPy path, which the result and the manifest record), against the NumPy reference."""

from __future__ import annotations

import numpy as np
import pytest

from _native import (
    PD_GRAVITY,
    SHORT,
    Arm,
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
from arm3dof.controllers import (
    SMC,
    Controller,
    get_controller,
)
from arm3dof.exceptions import ConfigError
from arm3dof.native import build, loop
from arm3dof.native.build import compiler
from arm3dof.simulate import simulate_cost

pytestmark = pytest.mark.skipif(compiler() is None, reason="no C compiler here")


# -- 6. plug-ins and laws that cannot be traced ---------------------------------------------------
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
