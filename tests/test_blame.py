"""Blame (issue 21): an input whose arithmetic cannot be finite is refused where it is
given, and a run that diverges names the input that made it diverge (a sensor or actuator
that destabilises finite gains, a law whose torque overflows) instead of "try smaller
gains" — see docs/reliability.md, "Blame"."""

from __future__ import annotations

import math

import numpy as np
import pytest

from arm3dof import Dynamics, get_controller, load_gains, load_robot, load_scenario, simulate
from arm3dof.exceptions import ConfigError, Diverged
from arm3dof.model.perturbations import MAX_DISTURBANCE, MAX_FRICTION, Friction, Noise, Pulse
from arm3dof.scenarios import scenario_from_dict
from arm3dof.simulate.actuator import Actuator
from arm3dof.simulate.sensor import MIN_RESOLUTION, Sensor

ARM = load_robot("arm3dof")
DYN = Dynamics(ARM)
STEP = load_scenario("step")
TINY, HUGE = 1e-320, 1e300  # a subnormal and a number whose products overflow


def _run(name: str = "stsmc", duration: float = 3.0, batch: int = 1, **kw):
    gains = {k: np.tile(np.asarray(v, dtype=float), (batch, 1))
             for k, v in load_gains("thesis", name).items()}
    ctrl = get_controller(name)(DYN, gains)
    return simulate(DYN, ctrl, STEP.reference, np.array(STEP.q0), duration=duration,
                    friction=STEP.friction, backend="numpy", **kw)


# -- refused where given: every number whose arithmetic would leave float64 -------------------
@pytest.mark.parametrize(("make", "match"), [
    (lambda: Sensor(resolution=TINY), "resolution"),          # q / res overflows
    (lambda: Sensor(resolution=MIN_RESOLUTION / 2), "resolution"),
    (lambda: Sensor(resolution=math.nan), "resolution"),
    (lambda: Sensor(noise=HUGE), "noise"),
    (lambda: Sensor(noise=-1e-3), "noise"),
    (lambda: Sensor(velocity="levant", lipschitz=1e308), "lipschitz"),  # 1.1 L overflows
    (lambda: Sensor(velocity="levant", lipschitz=TINY), "lipschitz"),
    (lambda: Sensor(seed=-1), "seed"),
    (lambda: Actuator(tau=True), "tau"),
    (lambda: Actuator(rate_limit=math.nan), "rate_limit"),
    (lambda: Friction(eps=math.nan), "eps"),                   # passed ``eps <= 0``
    (lambda: Friction(viscous=math.nan), "viscous"),           # passed ``< 0``
    (lambda: Friction(coulomb=(0.1, math.inf, 0.1)), "coulomb"),
    (lambda: Friction(viscous=10 * MAX_FRICTION), "viscous"),
    (lambda: Pulse(amplitude=HUGE), "pulse amplitude"),
    (lambda: Pulse(amplitude=math.nan), "pulse amplitude"),
    (lambda: Pulse(start=math.inf), "pulse start"),
    (lambda: Noise(amplitude=2 * MAX_DISTURBANCE), "noise amplitude"),
    (lambda: Noise(amplitude=-0.1, kind="gaussian"), "noise amplitude"),
])
def test_inputs_whose_arithmetic_cannot_be_finite_are_refused(make, match):
    with pytest.raises(ConfigError, match=match) as info:
        make()
    assert "\n" not in str(info.value)


@pytest.mark.parametrize(("table", "value", "match"), [
    ("sensor", {"resolution": TINY}, "resolution"),
    ("sensor", {"velocity": "levant", "lipschitz": 1e300}, "lipschitz"),
    ("friction", {"eps": 1e-3, "viscous": 1e300}, "viscous"),
    ("disturbance", {"pulse": {"amplitude": 1e300}}, "amplitude"),
    ("disturbance", {"noise": {"amplitude": 1e300}}, "amplitude"),
])
def test_a_scenario_file_with_such_a_value_is_refused_when_read(table, value, match):
    data = {"initial": {"q": [0.0, 0.0, 0.0]}, "reference": {"kind": "step",
                                                            "target": [0.1, 0.1, 0.1]},
            "duration": 1.0, table: value}
    with pytest.raises(ConfigError, match=match):
        scenario_from_dict(data, "bad")


@pytest.mark.parametrize("tau", [0.0, TINY, 1e-9, 0.02, 1e6, 1e300])
@pytest.mark.parametrize("rate", [TINY, 1e-6, 50.0, 1e300, 1.7e308, math.inf])
def test_every_accepted_actuator_gives_a_finite_torque(tau, rate):
    """The actuator's bounds are only its sign: every accepted pair keeps the closed form
    finite for finite torques (a subnormal tau or rate overflows t/tau or |d|/R to inf,
    which exp and min absorb)."""
    act = Actuator(tau=tau, rate_limit=rate)
    tau0 = np.array([[0.0, 1e3, -5.0]])
    u = np.array([[1e3, -1e3, 5.0]])
    for t in (0.0, 1e-300, 0.0025, 0.01, 1e3):
        out = act.response(tau0, u, t)
        assert np.all(np.isfinite(out)), (tau, rate, t, out)
        lo, hi = np.minimum(tau0, u), np.maximum(tau0, u)
        assert np.all((out >= lo - 1e-9) & (out <= hi + 1e-9))  # never past the command


def test_a_coarse_or_noisy_accepted_sensor_measures_finite_values():
    big = np.full((1, 3), 1e3)  # a position far out (the speed bound is 1000 rad/s)
    for sen in (Sensor(resolution=MIN_RESOLUTION), Sensor(resolution=2 * math.pi, noise=6.0),
                Sensor(velocity="levant", lipschitz=1e12, substeps=1000),
                Sensor(velocity="difference", resolution=MIN_RESOLUTION)):
        st = sen.start(big, np.zeros((1, 3)), 1e-4)
        for k in range(3):
            qm, vm = st.measure(big + k, np.zeros((1, 3)))
            assert np.all(np.isfinite(qm)) and np.all(np.isfinite(vm)), sen


# -- blame on divergence ------------------------------------------------------------------
@pytest.mark.parametrize(("kw", "what"), [
    ({"actuator": Actuator(tau=0.2)}, "the actuator (lag tau = 0.2 s)"),
    ({"sensor": Sensor(velocity="levant", lipschitz=1e6)}, "the sensor (Levant"),
])
def test_a_sensor_or_actuator_that_destabilises_finite_gains_is_named(kw, what):
    """The thesis's STSMC gains are stable on the step (they settle); a 200 ms lag or an
    over-aggressive differentiator makes them diverge: the message names it, not the gains."""
    _run(duration=3.0)  # the same gains alone stay bounded
    with pytest.raises(Diverged) as info:
        _run(duration=3.0, **kw)
    msg = str(info.value)
    assert what in msg and "destabilises the loop" in msg, msg
    assert "try smaller gains, a smaller control period" not in msg
    assert "\n" not in msg
    # the same cause in a marked result (what the CLI reports)
    res = _run(duration=3.0, on_divergence="mark", **kw)
    assert res.diverged[0] and what in res.divergence_cause
    assert res.run(0).divergence_cause == res.divergence_cause


def test_the_sensor_and_the_actuator_together_are_named_when_neither_alone_suffices():
    both = {"actuator": Actuator(tau=0.2), "sensor": Sensor(velocity="levant", lipschitz=1e6)}
    with pytest.raises(Diverged, match="destabilises the loop"):
        _run(duration=3.0, **both)


def test_a_law_whose_torque_overflows_is_named():
    """Gains of 1e300 give a non-finite torque from a finite state: the law is named."""
    gains = {k: np.full((1, 3), 1e300) for k in ("k1", "k2", "c")}
    ctrl = get_controller("stsmc")(DYN, gains)
    with pytest.raises(Diverged, match="computed a non-finite torque from a finite measured "
                                       "state") as info:
        simulate(DYN, ctrl, STEP.reference, np.array(STEP.q0), duration=1.0,
                 backend="numpy")
    assert "smaller gains" in str(info.value)


def test_gains_that_are_simply_too_large_keep_the_general_advice():
    """Finite torques, no sensor or actuator: nothing to blame but the gains and the step."""
    gains = {"k1": np.full((1, 3), 1e4), "k2": np.full((1, 3), 1e4), "c": np.full((1, 3), 50.0)}
    ctrl = get_controller("stsmc")(DYN, gains)
    with pytest.raises(Diverged, match="try smaller gains, a smaller control period"):
        simulate(DYN, ctrl, STEP.reference, np.array(STEP.q0), duration=1.0, backend="numpy")


def test_a_batch_is_not_simulated_again_to_blame():
    """A batch marks its diverged runs; only the cheap checks run (no re-simulation)."""
    res = _run(duration=3.0, batch=2, actuator=Actuator(tau=0.2))
    assert res.diverged.all() and res.divergence_cause == ""
