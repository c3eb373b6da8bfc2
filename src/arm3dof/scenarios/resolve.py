"""A scenario made concrete for the robot it runs on: what is actually simulated.

:func:`resolve_scenario` is the one path from configuration to study. It adapts the
scenario to the robot (the thesis's numbers apply to the thesis arm only — recognised by its
model's content; any other arm gets the scenario's ``[any_arm]`` version: start pose,
target, friction, disturbance), and makes the plant: the scenario's ``[plant]`` table with
any overrides laid over it, as a changed Pinocchio model and friction. ``run_experiment``,
tuning and sweeps all take the :class:`ResolvedScenario`, so the Python API and the CLI
simulate the same thing for the same inputs, and :meth:`ResolvedScenario.describe` says
what that is, for headers, manifests and reports.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, fields
from typing import Any

import numpy as np
import pinocchio as pin

from ..exceptions import ConfigError
from ..model.mismatch import PlantChange, parse_plant_table, plant_friction, plant_model
from ..model.perturbations import Friction
from ..presets import Preset, preset_for
from ..robots.robot import Robot
from ..simulate.actuator import Actuator
from ..simulate.references import Ramp, Setpoints, Sine
from ..simulate.sensor import Sensor
from .scenario import Scenario

__all__ = ["PASS_SAMPLES", "ResolvedScenario", "resolve_scenario"]

#: How many times over a run :attr:`ResolvedScenario.passes` samples the reference.
PASS_SAMPLES = 51
_GOLDEN = (math.sqrt(5.0) - 1.0) / 2.0


@dataclass(frozen=True)
class ResolvedScenario:
    """A scenario for one robot, with its plant.

    Attributes:
        robot: the robot (the controllers' nominal model).
        scenario: the scenario as simulated on it (adapted by its ``[any_arm]`` table on any
            arm but the thesis's).
        plant: how the plant differs from the nominal model (``[plant]`` and overrides).
        plant_model: the plant's Pinocchio model, or None when its masses are nominal.
        friction: the plant's friction (the scenario's, scaled by the plant change), or None.
    """

    robot: Robot
    scenario: Scenario
    plant: PlantChange = field(default_factory=PlantChange)
    plant_model: pin.Model | None = None
    friction: Friction | None = None

    @property
    def adapted(self) -> bool:
        """Whether the scenario is its any-arm version (the robot is not the thesis arm)."""
        return bool(self.scenario.robot)

    @property
    def reported_by(self) -> Preset | None:
        """The preset whose reported figures describe this run (the preset's arm, a scenario
        it reports as written, the nominal plant), or None — for the thesis's step, its
        Tables 5.3–5.15."""
        if self.adapted or not self.plant.is_nominal:
            return None
        preset = preset_for(self.robot)
        return preset if preset is not None and preset.reports(self.scenario.name) else None

    @property
    def q0(self) -> np.ndarray:
        """Initial positions [rad], (n,)."""
        return np.array(self.scenario.q0)

    @property
    def passes(self) -> np.ndarray:
        """The positions the reference passes during the run [rad], (PASS_SAMPLES, n), which
        default gains are designed over (:func:`arm3dof.controllers.gains.design_path`):
        its samples at one time in each of PASS_SAMPLES equal spans of the run, the first at
        0, placed in its span by the golden-ratio sequence — evenly spaced times would all
        fall on the same phase of a periodic reference whose period divides their spacing
        (a 0.2 Hz sine over 250 s was designed as if it never moved)."""
        k = np.arange(PASS_SAMPLES)
        span = float(self.scenario.duration) / PASS_SAMPLES
        t = (k + np.modf(k * _GOLDEN)[0]) * span
        return np.asarray(self.scenario.reference.sample(t)[0], dtype=float)

    @property
    def v0(self) -> np.ndarray:
        """Initial velocities [rad/s], (n,)."""
        return np.array(self.scenario.v0)

    def describe(self) -> str:
        """One line: the reference, friction, disturbance, plant change and duration."""
        sc = self.scenario
        parts = [_reference_words(sc, self.adapted)]
        parts.append("friction on" if self.friction is not None and self.friction.active
                     else "no friction")
        if sc.disturbance is not None and sc.disturbance.active:
            parts.append(_disturbance_words(sc, tuple(self.robot.joint_names)))
        if sc.actuator is not None and sc.actuator.active:
            parts.append(_actuator_words(sc.actuator))
        if sc.sensor is not None and sc.sensor.active:
            parts.append(_sensor_words(sc.sensor))
        if not self.plant.is_nominal:
            parts.append(plant_words(self.plant))
        parts.append(f"{sc.duration:g} s")
        text = ", ".join(parts)
        if self.adapted:
            text += f" (the any-arm version of {sc.name!r} for {self.robot.name})"
        return text


def plant_words(change: PlantChange) -> str:
    """A plant change in words, e.g. ``plant: payload 3 kg, masses × 1.1``."""
    words = []
    if change.payload > 0:
        words.append(f"payload {change.payload:g} kg")
    if change.mass_scale != 1.0:
        words.append(f"masses × {change.mass_scale:g}")
    if change.friction_scale != 1.0:
        words.append(f"friction × {change.friction_scale:g}")
    if change.engine != "pinocchio":
        words.append(change.engine_words())
    return "plant: " + ", ".join(words)


def _vector(x: Sequence[float] | np.ndarray) -> str:
    return "[" + ", ".join(f"{float(v):g}" for v in np.asarray(x).reshape(-1)) + "]"


def _same(x: Sequence[float] | np.ndarray) -> float | None:
    a = np.asarray(x, dtype=float).reshape(-1)
    return float(a[0]) if a.size and np.all(a == a[0]) else None


def _offset_words(q0: np.ndarray, target: Sequence[float]) -> str:
    off = np.asarray(target, dtype=float) - q0
    one = _same(np.round(off, 12))
    return f"{one:+g} rad on every joint" if one is not None else f"{_vector(off)} rad"


def _reference_words(sc: Scenario, adapted: bool) -> str:
    ref, q0 = sc.reference, np.asarray(sc.q0, dtype=float)
    start = sc.start or "the start pose"
    if isinstance(ref, Setpoints):
        if len(ref.times) == 1:
            if adapted:
                return f"step of {_offset_words(q0, ref.targets[0])} from {start}"
            return f"step from {_vector(q0)} rad to {_vector(ref.targets[0])} rad"
        if adapted:
            steps = "; ".join(f"{_offset_words(q0, tg)} at {t:g} s"
                              for t, tg in zip(ref.times, ref.targets, strict=True))
            return f"set points from {start}: {steps}"
        steps = ", ".join(f"{_vector(tg)} rad at {t:g} s"
                          for t, tg in zip(ref.times, ref.targets, strict=True))
        return f"set points from {_vector(q0)} rad: {steps}"
    if isinstance(ref, Ramp):
        slope = _same(ref.slope)
        rate = f"{slope:g} rad/s" if slope is not None else f"{_vector(ref.slope)} rad/s"
        origin = start if adapted else f"{_vector(ref.start)} rad"
        return f"ramp of {rate} from {origin}" + (f" after {ref.t0:g} s" if ref.t0 else "")
    if isinstance(ref, Sine):
        amp, freq = _same(ref.amplitude), _same(ref.frequency)
        a = f"{amp:g}" if amp is not None else _vector(ref.amplitude)
        f = f"{freq:g}" if freq is not None else _vector(ref.frequency)
        centre = start if adapted else f"{_vector(ref.centre)} rad"
        return f"sine of {a} rad at {f} Hz about {centre}"
    return type(ref).__name__.lower()


def _disturbance_words(sc: Scenario, names: tuple[str, ...] = ()) -> str:
    """The disturbance in words; a pulse's joints by name (``names``: the robot's joints)."""
    dist = sc.disturbance
    assert dist is not None
    words = []
    for p in dist.pulses:
        shape = "" if p.shape == "rect" else f" {p.shape}"
        on = [names[j] if 0 <= j < len(names) else str(j) for j in p.joints]
        joints = "" if not p.joints else f" on {'joint' if len(on) == 1 else 'joints'} " \
            f"{', '.join(on)}"
        words.append(f"a {p.amplitude:g} N·m{shape} pulse at {p.start:g}–{p.end:g} s{joints}")
    if dist.noise is not None:
        nz = dist.noise
        words.append(f"{nz.amplitude:g} N·m {nz.kind} noise (seed {nz.seed})")
    return " and ".join(words)


def _actuator_words(act: Actuator) -> str:
    words = []
    if act.tau > 0:
        words.append(f"a {act.tau * 1e3:g} ms lag")
    if math.isfinite(act.rate_limit):
        words.append(f"a {act.rate_limit:g} N·m/s rate limit")
    return "actuator with " + " and ".join(words)


def _sensor_words(sen: Sensor) -> str:
    words = []
    if sen.resolution > 0:
        words.append(f"{sen.resolution:g} rad encoder")
    if sen.noise > 0:
        words.append(f"{sen.noise:g} rad noise (seed {sen.seed})")
    if sen.velocity == "difference":
        words.append("speed by finite difference")
    elif sen.velocity == "levant":
        words.append(f"speed by Levant's differentiator (L = {sen.lipschitz:g} rad/s²)")
    return "sensor: " + ", ".join(words)


def _change(scenario: Scenario, plant: PlantChange | Mapping[str, Any] | None) -> PlantChange:
    """The scenario's ``[plant]`` table with ``plant``'s fields laid over it.

    ``plant`` may be a :class:`PlantChange` (replaces the table), a mapping of some of its
    fields (None values keep the table's), or None.
    """
    base = parse_plant_table(scenario.data.get("plant"))
    if plant is None:
        return base
    if isinstance(plant, PlantChange):
        return plant
    if not isinstance(plant, Mapping):
        raise ConfigError(f"plant must be a PlantChange or a mapping, got {plant!r}")
    known = {f.name for f in fields(PlantChange)}
    unknown = sorted(set(plant) - known)
    if unknown:
        raise ConfigError(f"unknown plant change(s) {unknown}; allowed: {sorted(known)}")
    values = {f.name: getattr(base, f.name) for f in fields(PlantChange)}
    values.update({k: v for k, v in plant.items() if v is not None})
    return PlantChange(**values)


def resolve_scenario(
    robot: Robot,
    scenario: Scenario | ResolvedScenario,
    plant: PlantChange | Mapping[str, Any] | None = None,
) -> ResolvedScenario:
    """``scenario`` for ``robot``: adapted to it, with its plant made.

    Args:
        robot: the robot it runs on.
        scenario: a scenario (or an already resolved one for the same robot, returned as it
            is when ``plant`` is None).
        plant: overrides of the scenario's ``[plant]`` table: a :class:`PlantChange`, or a
            mapping of some of its fields (``payload``, ``payload_inertia``,
            ``mass_scale``, ``friction_scale``); None keeps the table.

    Raises:
        ConfigError: the scenario does not fit the robot, or a bad ``[plant]`` value.
    """
    if isinstance(scenario, ResolvedScenario):
        if scenario.robot is not robot:
            raise ConfigError("this resolved scenario was made for another robot; resolve "
                              "the scenario again")
        if plant is None:
            return scenario
        scenario = scenario.scenario
    sc = scenario.for_robot(robot)
    if sc.n != robot.nv:
        raise ConfigError(f"scenario {sc.name!r} is for {sc.n} joints; robot {robot.name!r} "
                          f"has {robot.nv}")
    change = _change(scenario, plant)
    masses_changed = change.payload > 0 or change.mass_scale != 1.0
    return ResolvedScenario(
        robot=robot, scenario=sc, plant=change,
        plant_model=plant_model(robot, change) if masses_changed else None,
        friction=plant_friction(sc.friction, change),
    )
