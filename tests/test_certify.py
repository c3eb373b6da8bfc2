"""The gain certificate: each super-twisting condition against a case worked by hand or an
independent computation, the perturbation estimate, and the ``certify`` command."""

from __future__ import annotations

import contextlib
import io
import json
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from arm3dof import load_robot, load_scenario
from arm3dof.cli import main
from arm3dof.controllers import get_controller
from arm3dof.exceptions import ConfigError
from arm3dof.studies.certify import certify
from arm3dof.theory.supertwisting import (
    half_turn_ratio,
    levant_setting,
    levant_sufficient,
    moreno_osorio,
    seeber_horn,
    worst_perturbation,
)

ARM = load_robot("arm3dof")


# -- the conditions, by hand ------------------------------------------------------------------
def test_levant_setting_and_sufficient_condition_by_hand():
    assert levant_setting(1.5, 1.1) == pytest.approx(1.0)
    assert levant_setting(3.0, 1.1) == pytest.approx(1.0)  # k2 limits it
    # k1 = 10, k2 = 2: 100 (2 − L) = 4 L (2 + L)  ->  L = (−108 + √14864) / 8
    assert levant_sufficient(10.0, 2.0) == pytest.approx((-108 + math.sqrt(14864)) / 8,
                                                         rel=1e-5)
    assert levant_sufficient(1.5, 1.1) < 1.0  # Levant's own setting is not covered by it


def test_moreno_osorio_is_the_h_infinity_bound_of_the_quadratic_function():
    """L_max = min over ω of |κ2 − 2ω² + jκ1ω| (the bounded-real lemma), on a fine grid."""
    w = np.linspace(0, 50, 2_000_001)
    for k1, k2 in [(1.5, 1.1), (1.0, 2.0), (10.0, 2.0), (0.5, 3.0), (3.0, 1.5)]:
        grid = float(np.min(np.hypot(k2 - 2 * w**2, k1 * w)))
        assert moreno_osorio(k1, k2) == pytest.approx(grid, rel=1e-6)
    assert moreno_osorio(1.5, 1.1) < 1.0  # the quadratic function misses Levant's setting


def _worst_case_ratio_by_ode(alpha: float, beta: float) -> float:
    """|z| after one half-turn from (0, 1), integrating the system in (s, z) with the
    pointwise-worst perturbation: an independent check of :func:`half_turn_ratio`."""
    def f(_t, x):
        s, z = x
        zeta1 = math.sqrt(abs(s)) * math.copysign(1.0, s)
        theta = math.atan2(z, abs(zeta1)) if s >= 0 else math.atan2(-z, abs(zeta1))
        u = worst_perturbation(theta, alpha, beta)
        u = 1.0 if u is None else u
        sign = math.copysign(1.0, s)
        return [-alpha * math.sqrt(abs(s)) * sign + z, -beta * sign + u * sign]

    def back(_t, x):
        return x[0]

    back.terminal, back.direction = True, -1
    sol = solve_ivp(f, (0, 500), [1e-12, 1.0], events=back, rtol=1e-10, atol=1e-13,
                    max_step=0.05)
    return -float(sol.y_events[0][0][1])


@pytest.mark.parametrize(("alpha", "beta"), [(1.0, 2.0), (0.5, 3.0), (0.8, 1.5), (0.3, 5.0)])
def test_the_half_turn_ratio_against_an_integration(alpha, beta):
    assert half_turn_ratio(alpha, beta) == pytest.approx(
        _worst_case_ratio_by_ode(alpha, beta), rel=2e-3)


def _sign_perturbation_ratio(alpha, beta):
    """The ratio under ρ̇ = L sgn(z), in closed form (one admissible perturbation)."""
    s = -alpha / 4
    w1 = math.sqrt((beta - 1) / 2 - alpha**2 / 16)
    t1 = (math.pi + math.atan(w1 / s)) / w1
    p = math.exp(s * t1) * math.sin(w1 * t1) / (2 * w1)
    w2 = math.sqrt((beta + 1) / 2 - alpha**2 / 16)
    t2 = math.atan(4 * w2 / alpha) / w2
    return p * (beta + 1) * math.exp(s * t2) * math.sin(w2 * t2) / w2


def test_necessary_and_sufficient_boundary():
    # Seeber & Horn (2017) proved Levant's setting stable; the quadratic function cannot
    assert half_turn_ratio(1.5, 1.1) < 1.0
    assert seeber_horn(1.5, 1.1) > 1.0 > moreno_osorio(1.5, 1.1)
    assert half_turn_ratio(0.5, 3.0) > 1.0  # too little k1 for that k2: unstable
    assert half_turn_ratio(2.0, 0.9) == math.inf  # κ2 <= L: z never turns
    assert half_turn_ratio(10.0, 2.0) == 0.0  # overdamped in both quadrants: no twist
    for alpha, beta in [(1.0, 2.0), (0.5, 3.0), (0.3, 5.0)]:  # no perturbation beats the worst
        assert half_turn_ratio(alpha, beta) >= _sign_perturbation_ratio(alpha, beta) - 1e-9
    rng = np.random.default_rng(1)
    for k1, k2 in rng.uniform(0.1, 10, (40, 2)):
        # the exact region contains every sufficient one
        assert seeber_horn(k1, k2) >= max(moreno_osorio(k1, k2),
                                          levant_sufficient(k1, k2)) * (1 - 1e-5)


# -- the certificate ---------------------------------------------------------------------------
@pytest.fixture(scope="module")
def thesis_certificate():
    sc = load_scenario("step").with_options(duration=2.0)
    return certify(ARM, sc, get_controller("stsmc"), samples=2)


def test_certificate_of_the_thesis_gains(thesis_certificate):
    cert = thesis_certificate
    assert cert.kind == "super-twisting" and cert.runs == 3 and cert.diverged == 0
    assert [j.joint for j in cert.joints] == ARM.joint_names
    for j in cert.joints:
        assert j.bound >= j.bound_q99 > 0 and 0 < j.b_min <= j.b_max
        assert [v.condition for v in j.verdicts] == [
            "seeber_horn", "moreno_osorio", "levant_1993", "levant_setting"]
        for v in j.verdicts:  # the margin is consistent with the verdict
            assert v.inside == (v.margin >= 0 if v.condition == "levant_setting"
                                else v.margin > 0)
            assert v.l_max == pytest.approx(
                {"seeber_horn": seeber_horn, "moreno_osorio": moreno_osorio,
                 "levant_1993": levant_sufficient, "levant_setting": levant_setting}[
                    v.condition](j.b_min * j.gains["k1"], j.b_min * j.gains["k2"]))
    # the thesis's k2 (0.1 N·m/s) is far too small for the perturbations of this step
    assert not any(v.inside for j in cert.joints for v in j.verdicts)


def test_larger_gains_move_a_joint_inside():
    """Joint 3 with gains from Levant's setting for 10 × its estimated bound is inside every
    region — the estimate and the check fit together."""
    sc = load_scenario("step").with_options(duration=2.0)
    base = certify(ARM, sc, get_controller("stsmc"), samples=0)
    j = base.joints[2]
    big = 10 * j.bound
    gains = {"stsmc": {"k1": [4.2638, 15.0, 1.5 * math.sqrt(big) / j.b_min],
                       "k2": [0.1044, 0.1, 1.1 * big / j.b_min], "c": [5.5, 5.5021, 14.7123]}}
    cert = certify(ARM, sc, get_controller("stsmc"), gains, samples=0)
    assert cert.diverged == 0
    joint = cert.joints[2]
    assert joint.bound < big  # the new closed loop's perturbation stays below 10 × the old
    assert all(v.inside and v.margin > 0.3 for v in joint.verdicts)
    assert not any(v.inside for v in cert.joints[0].verdicts)  # joint 1 kept its gains


def test_smc_reaching_condition_and_laws_without_one():
    sc = load_scenario("step").with_options(duration=1.0)
    cert = certify(ARM, sc, get_controller("smc"), samples=0)
    assert cert.kind == "reaching"
    for j in cert.joints:
        (v,) = j.verdicts
        assert v.l_max == pytest.approx(j.b_min * j.gains["eta"])
    with pytest.raises(ConfigError, match="no condition to certify"):
        certify(ARM, sc, get_controller("pid"))


def test_certify_command_writes_a_verdict_and_a_plot_per_joint(tmp_path):
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(["certify", "stsmc", "--samples", "1", "--duration", "1",
                     "--out", str(tmp_path / "c")])
    assert code == 0, err.getvalue()
    text = out.getvalue()
    for name in ARM.joint_names:
        assert name in text
    assert "necessary and sufficient (Seeber & Horn)" in text and "empirical" in text
    files = sorted(p.name for p in (tmp_path / "c").iterdir())
    assert files == ["certificate.json", *(f"certificate_{n}.png" for n in ARM.joint_names),
                     "manifest.json"]
    marker = json.loads((tmp_path / "c" / "manifest.json").read_text())
    assert marker["kind"] == "certify" and "stsmc" in marker["controllers"]
    data = json.loads((tmp_path / "c" / "certificate.json").read_text())
    assert data["controller"] == "stsmc" and len(data["joints"]) == 3
