"""The controller core: a law declares its gains, options and theory as data, and every
reader — the CLI flags, validation, certify, the describing function — follows from the
declaration, for built-ins and plug-ins alike; a plug-in's failure is one line naming its
file and class."""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import math
import textwrap
from dataclasses import fields
from pathlib import Path

import numpy as np
import pytest

from arm3dof import load_robot, load_scenario
from arm3dof.cli import main
from arm3dof.controllers import (
    ASTA,
    CONTROLLERS,
    SMC,
    STSMC,
    Controller,
    ControllerOptions,
    OpenLoop,
    Theory,
    get_controller,
    switch,
)
from arm3dof.controllers.gains import load_gains
from arm3dof.controllers.options import (
    add_option_arguments,
    options_from_namespace,
    unused_options,
)
from arm3dof.controllers.registry import register
from arm3dof.exceptions import ConfigError, InvalidGains
from arm3dof.model.dynamics import Dynamics
from arm3dof.studies.certify import certify, plan_certificate
from arm3dof.theory.supertwisting import CONDITIONS, levant_setting

ARM = load_robot("arm3dof")
DYN = Dynamics(ARM)


def _cli(argv: list[str]) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(argv)
    return code, out.getvalue(), err.getvalue()


# -- options: one declaration, every reader ---------------------------------------------------
def test_every_option_field_is_a_flag_with_its_default():
    p = argparse.ArgumentParser()
    add_option_arguments(p, CONTROLLERS)
    flags = {a.dest: a for a in p._actions if a.dest in ControllerOptions.names()}
    assert set(flags) == {f.name for f in fields(ControllerOptions)}
    assert flags["torque_limit"].option_strings == ["--torque-limit"]
    assert flags["anti_windup"].option_strings == ["--no-anti-windup"]
    ns = p.parse_args([])
    assert options_from_namespace(ns) == {f.name: f.default for f in fields(ControllerOptions)}
    ns = p.parse_args(["--law", "FULL", "--switching", "sign", "--eps", "0.3",
                       "--torque-limit", "urdf", "--no-anti-windup"])
    assert options_from_namespace(ns) == {"law": "full", "switching": "sign", "eps": 0.3,
                                          "torque_limit": "urdf", "anti_windup": False}
    # the help names the laws that take each option, from their declarations
    assert "smc, stsmc" in flags["law"].help and "ctc" not in flags["law"].help
    with pytest.raises(SystemExit), contextlib.redirect_stderr(io.StringIO()):
        p.parse_args(["--switching", "tahn"])


def test_unused_options_are_found_from_the_declaration():
    opts = {"law": "full", "switching": "tanh", "eps": None, "torque_limit": None,
            "anti_windup": True}
    assert unused_options(opts, [get_controller("pid")], CONTROLLERS) == [
        ("--law", "smc, stsmc, asta, istsmc")]
    assert unused_options(opts, [SMC], CONTROLLERS) == []


def test_options_become_attributes_and_are_validated_in_one_place():
    gains = load_gains("thesis", STSMC.name)
    ctrl = STSMC(DYN, gains, law="full", switching="sat", eps=0.2, torque_limit=[5, 6, 7])
    assert (ctrl.law, ctrl.switching, ctrl.eps) == ("full", "sat", 0.2)
    np.testing.assert_array_equal(ctrl.torque_limit, [5.0, 6.0, 7.0])
    key = ControllerOptions(torque_limit=[5, 6, 7]).key()
    assert hash(key) == hash(ControllerOptions(torque_limit=(5.0, 6.0, 7.0)).key())
    with pytest.raises(InvalidGains, match="ctc takes no switching option"):
        get_controller("ctc")(DYN, {"kp": 1.0, "kd": 1.0}, switching="sign")
    with pytest.raises(InvalidGains, match="unknown option"):
        STSMC(DYN, gains, gain_scale=2.0)
    with pytest.raises(InvalidGains, match="switching must be one of"):
        STSMC(DYN, gains, switching="cubic")


def test_open_loop_is_an_ordinary_law_without_gains():
    c = OpenLoop(DYN, batch=3)
    assert c.gains == {} and c.batch == 3 and c.torque_limit is None
    u, s = c.compute(np.zeros((3, 3)), np.zeros((3, 3)), np.zeros(3), np.zeros(3),
                     np.zeros(3), False)
    assert s is None and u.shape == (3, 3) and not u.any()


# -- theory hooks --------------------------------------------------------------------------
def test_builtins_declare_their_theory_and_the_describing_function_follows():
    assert SMC.theory.reaching == "eta" and SMC.theory.surface == "c"
    assert STSMC.theory.twisting == ("k1", "k2") and ASTA.theory.adaptive
    smc = SMC(DYN, load_gains("thesis", SMC.name))
    g = smc.gains
    for a in (0.01, 0.3, 2.0):  # k + η N_sw(A), by hand with the describing function
        sw = smc.switching_df(a)
        assert smc.harmonic_gain(1, a, 5.0) == pytest.approx(g["k"][0, 1] + g["eta"][0, 1] * sw)
    st = STSMC(DYN, load_gains("thesis", STSMC.name), switching="sign")
    # sign: N_sw(A) = 4/(πA)
    assert st.switching_df(0.5) == pytest.approx(4 / (math.pi * 0.5), rel=1e-4)


def test_a_theory_naming_an_undeclared_gain_is_refused():
    class Bad(Controller):
        name = "bad_theory"
        gain_names = ("k",)
        theory = Theory(twisting=("k", "k2"))

        @classmethod
        def default_gains(cls, design):
            return {"k": design.inertia}

    with pytest.raises(ConfigError, match="'k2' that it does not declare"):
        register(Bad)

    class FullWithoutSurface(Controller):
        name = "no_surface"
        gain_names = ("k",)
        options = frozenset({"law"})

        @classmethod
        def default_gains(cls, design):
            return {"k": design.inertia}

    with pytest.raises(ConfigError, match="declares no sliding surface"):
        register(FullWithoutSurface)


NAMED = textwrap.dedent('''
    import numpy as np
    from arm3dof import Controller
    from arm3dof.controllers import Theory, switch

    class Named(Controller):
        """Super-twisting with its own gain names."""
        name = "named_st"
        gain_names = ("r1", "r2", "lam")
        theory = Theory(surface="lam", twisting=("r1", "r2"),
                        describing=(("r1", "root"), ("r2", "integral")))
        options = frozenset({"law", "torque_limit"})
        state_names = ("w",)

        @classmethod
        def default_gains(cls, design):
            return {"r1": 20 * design.inertia, "r2": 5 * design.inertia,
                    "lam": 5.0 + 0 * design.inertia}

        def control(self, ops, g, state, q, v, q_ref, v_ref, a_ref):
            s = g["lam"] * self.error(q, q_ref, ops) + (v - v_ref)
            sw = switch(s, "tanh", 0.6, ops)
            w = state["w"] - self.h * g["r2"] * sw
            u = self.feedforward(ops, g, q, v, v_ref, a_ref)
            return self.saturate(u - g["r1"] * ops.sqrt(ops.abs(s)) * sw + w, ops), s, {"w": w}

    class Reach(Controller):
        """A reaching law whose switching gain is called r1 (older declaration)."""
        name = "reach_r1"
        gain_names = ("r1", "c")
        has_surface = True
        reaching_gain = "r1"

        @classmethod
        def default_gains(cls, design):
            return {"r1": 2 * design.inertia, "c": 5.0 + 0 * design.inertia}

        def control(self, ops, g, state, q, v, q_ref, v_ref, a_ref):
            s = g["c"] * self.error(q, q_ref, ops) + (v - v_ref)
            u = self.feedforward(ops, g, q, v, v_ref, a_ref) - 10 * s - g["r1"] * ops.tanh(s)
            return self.saturate(u, ops), s, {}

    class NoneGains(Reach):
        name = "none_gains"

        @classmethod
        def default_gains(cls, design):
            return None

    class TwoValues(Reach):
        name = "two_values"

        def control(self, ops, g, state, q, v, q_ref, v_ref, a_ref):
            return g["c"] * q, None

    class WrongShape(Reach):
        name = "wrong_shape"

        def control(self, ops, g, state, q, v, q_ref, v_ref, a_ref):
            return q[:, :1], None, {}

    class Raises(Reach):
        name = "raises"

        def control(self, ops, g, state, q, v, q_ref, v_ref, a_ref):
            raise RuntimeError("kaboom")
''')


@pytest.fixture()
def plugin_file(tmp_path: Path) -> Path:
    path = tmp_path / "named.py"
    path.write_text(NAMED)
    return path


def test_a_plugin_is_certified_by_the_gain_names_it_declares(plugin_file):
    sc = load_scenario("step").with_options(duration=0.3)
    st = certify(ARM, sc, get_controller(f"{plugin_file}:Named"), samples=0)
    assert st.kind == "super-twisting" and list(st.joints[0].gains) == ["r1", "r2"]
    j = st.joints[0]
    assert j.verdicts[0].l_max == pytest.approx(
        CONDITIONS[0].l_max(j.b_min * j.gains["r1"], j.b_min * j.gains["r2"]))
    reach = certify(ARM, sc, get_controller(f"{plugin_file}:Reach"), samples=0)
    (v,) = reach.joints[1].verdicts
    assert reach.kind == "reaching" and v.l_max == pytest.approx(
        reach.joints[1].b_min * reach.joints[1].gains["r1"])
    # law "full" uses the surface gain the plug-in declares (lam), not a gain named c
    cls = get_controller(f"{plugin_file}:Named")
    ctrl = cls(DYN, {"r1": 1.0, "r2": 1.0, "lam": 2.0}, law="full")
    q, v, vr, ar = (np.full((1, 3), x) for x in (0.1, 0.5, 0.2, 0.0))
    thesis = cls(DYN, {"r1": 1.0, "r2": 1.0, "lam": 2.0})
    diff = ctrl.feedforward(ctrl.ops, ctrl.gains, q, v, vr, ar) - thesis.feedforward(
        thesis.ops, thesis.gains, q, v, vr, ar)
    np.testing.assert_allclose(diff, -(DYN.mass_matrix(q[0])[0] @ (2.0 * (v - vr))[0])[None],
                               rtol=1e-9, atol=1e-12)
    assert cls(DYN, cls.default_gains(_design())).harmonic_gain(0, 0.5, 3.0) is not None


def _design():
    from arm3dof.controllers.gains import design_for

    return design_for(ARM, ARM.neutral())


def test_asta_is_certified_over_the_range_its_gains_take():
    sc = load_scenario("step").with_options(duration=1.0)
    cert = certify(ARM, sc, ASTA, samples=0)
    assert cert.kind == "super-twisting"
    floor = {k: np.asarray(v, float) for k, v in cert.gains.items()}
    for j, joint in enumerate(cert.joints):
        lo1, hi1 = joint.gain_range["k1"]
        assert lo1 == pytest.approx(floor["k1"][j]) and hi1 > lo1  # it grew during the step
        lo2, hi2 = joint.gain_range["k2"]
        assert hi2 / lo2 == pytest.approx(hi1 / lo1)  # k2 follows k1 in proportion
        assert joint.gains == {"k1": lo1, "k2": lo2}  # checked at the smallest values


def test_levant_setting_holds_at_equality():
    cond = next(c for c in CONDITIONS if c.key == "levant_setting")
    for el in (0.37, 1.0, 12.3, 4.1e3):
        assert cond.holds(el, levant_setting(1.5 * math.sqrt(el), 1.1 * el))
        assert not cond.holds(el * 1.001, levant_setting(1.5 * math.sqrt(el), 1.1 * el))
    others = [c for c in CONDITIONS if c.key != "levant_setting"]
    assert all(not c.holds(c.l_max(2.0, 3.0), c.l_max(2.0, 3.0)) for c in others)


@pytest.mark.parametrize("k1,k2", [(1e160, 1e160), (1e300, 1e300), (1e-300, 1e-300),
                                   (1e300, 1e-300), (1e-300, 1e300)])
def test_the_conditions_are_numbers_for_gains_of_any_size(k1, k2):
    for c in CONDITIONS:
        el = c.l_max(k1, k2)
        assert math.isfinite(el) and 0 <= el <= k2 * (1 + 1e-9)
    # homogeneity: scaling (k1, k2) by (λ, λ²) scales L_max by λ²
    for c in CONDITIONS:
        assert c.l_max(3e100, 9e200) == pytest.approx(1e200 * c.l_max(3.0, 9.0), rel=1e-5)


@pytest.mark.parametrize("value", ["1e160", "1e300", "1e-300"])
def test_certify_with_extreme_gains_is_one_line_or_a_certificate(tmp_path, value):
    gains = tmp_path / "g.toml"
    gains.write_text(f"[stsmc]\nk1 = {value}\nk2 = {value}\nc = 5\n")
    code, out, err = _cli(["certify", "stsmc", "--gains", str(gains), "--samples", "0",
                           "--duration", "0.2", "--out", str(tmp_path / "c")])
    assert "Traceback" not in err
    assert code == 0, err
    assert "certificate of STSMC" in out
    json.loads((tmp_path / "c" / "certificate.json").read_text())


def test_certify_refuses_before_it_announces_the_runs(tmp_path):
    code, _, err = _cli(["certify", "stsmc", "--samples", "2000", "--out", str(tmp_path / "c")])
    assert code != 0 and "samples must be" in err and "certifying" not in err
    code, _, err = _cli(["certify", "pid", "--out", str(tmp_path / "c")])
    assert code != 0 and "no condition to certify" in err and "certifying" not in err
    assert not (tmp_path / "c").exists()
    with pytest.raises(ConfigError, match="no condition to certify"):
        plan_certificate(ARM, load_scenario("step"), get_controller("ctc"))


def test_certify_force_replaces_its_own_output_only(tmp_path):
    out = tmp_path / "c"
    args = ["certify", "smc", "--samples", "0", "--duration", "0.2", "--out", str(out)]
    assert _cli(args)[0] == 0
    assert json.loads((out / "manifest.json").read_text())["kind"] == "certify"
    code, _, err = _cli(args)
    assert code != 0 and "use --force" in err
    assert _cli([*args, "--force"])[0] == 0  # its own marker: replaced
    foreign = tmp_path / "mine"
    foreign.mkdir()
    (foreign / "notes.txt").write_text("keep")
    code, _, err = _cli([*args[:-1], str(foreign), "--force"])
    assert code != 0 and (foreign / "notes.txt").read_text() == "keep"


# -- plug-in errors: one line, file and class ------------------------------------------------
@pytest.mark.parametrize("cls,message", [
    ("NoneGains", "default_gains() must return a dict"),
    ("TwoValues", "control() must return (u, s, state), got 2 values"),
    ("WrongShape", "control() returned u of shape (1, 1); expected (1, 3)"),
    ("Raises", "control() raised RuntimeError: kaboom"),
])
@pytest.mark.parametrize("backend", ["numpy", "auto"])
def test_a_plugins_failure_is_one_line_naming_file_and_class(plugin_file, tmp_path, cls,
                                                             message, backend):
    code, _, err = _cli(["run", "step", "--controller", f"{plugin_file}:{cls}", "--duration",
                         "0.05", "--backend", backend, "--out", str(tmp_path / "r")])
    assert code != 0 and "Traceback" not in err
    (line,) = err.strip().splitlines()
    assert f"{plugin_file.resolve()}:{cls}" in line and message in line


def test_a_plugin_calling_sys_exit_at_import_is_an_error(tmp_path):
    path = tmp_path / "exits.py"
    path.write_text("import sys\nsys.exit(0)\n")
    code, _, err = _cli(["run", "step", "--controller", f"{path}:X", "--duration", "0.05",
                         "--out", str(tmp_path / "r")])
    assert code != 0 and "called sys.exit(0) at import" in err and str(path) in err
    assert not (tmp_path / "r").exists()


def test_a_plugin_without_gains_runs(tmp_path):
    path = tmp_path / "gravity.py"
    path.write_text(textwrap.dedent('''
        from arm3dof import Controller

        class Gravity(Controller):
            name = "gravity_only"
            gain_names = ()

            @classmethod
            def default_gains(cls, design):
                return {}

            def control(self, ops, g, state, q, v, q_ref, v_ref, a_ref):
                return self.saturate(ops.gravity(q), ops), None, {}
    '''))
    code, _, err = _cli(["run", "step", "--controller", f"{path}:Gravity", "--duration",
                         "0.05", "--out", str(tmp_path / "r")])
    assert code == 0, err


def test_switch_is_the_declared_switching_function():
    s = np.array([-2.0, -0.1, 0.0, 0.1, 2.0])
    np.testing.assert_array_equal(switch(s, "sign", 1.0), np.sign(s))
    np.testing.assert_array_equal(switch(s, "sat", 0.5), np.clip(s / 0.5, -1, 1))


def test_gains_toml_quotes_names_toml_cannot_take_bare(tmp_path):
    from arm3dof.controllers.gains import gains_toml, load_gains

    class Quoted(Controller):
        name = "quoted_names"
        gain_names = ("k.1", "k 2", "ω")

        @classmethod
        def default_gains(cls, design):
            return {g: design.inertia for g in cls.gain_names}

    text = gains_toml(Quoted, {"k.1": [1.0, 2.0, 3.0], "k 2": 0.5, "ω": [4.0, 5.0, 6.0]})
    path = tmp_path / "gains.toml"
    path.write_text(text)
    assert load_gains(path, Quoted) == {"k.1": [1.0, 2.0, 3.0], "k 2": [0.5],
                                        "ω": [4.0, 5.0, 6.0]}
