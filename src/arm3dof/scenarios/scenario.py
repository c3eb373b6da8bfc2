"""Named scenarios, as TOML files shipped with the package, loaded and validated.

A scenario is a TOML file (see ``step.toml`` beside this module for the annotated format):
times, the initial state, the reference, friction, disturbances. Unknown keys are errors,
so a typo never silently falls back to a default. Users can load their own file by path.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from ..exceptions import Arm3dofError, ConfigError, UnknownName
from ..model.perturbations import Disturbance, Friction, Noise, Pulse
from ..presets import preset_for
from ..robots.robot import Robot
from ..simulate.actuator import Actuator
from ..simulate.references import Fourier, Ramp, Reference, Setpoints, Sine, Step
from ..simulate.sensor import Sensor
from ..util.tomlfile import read_toml
from .catalog import available_scenarios, builtin_dir

log = logging.getLogger(__name__)

__all__ = [
    "Scenario",
    "available_scenarios",
    "closed_loop_scenarios",
    "load_scenario",
    "scenario_from_dict",
]

_TOP = {"description", "duration", "h", "substeps", "open_loop", "initial", "reference",
        "friction", "disturbance", "any_arm", "plant", "actuator", "sensor"}
#: How a scenario adapts to an arm other than the thesis's: relative to a start pose.
_ANY_ARM = {"start", "offset", "offsets", "friction", "pulse_amplitude", "noise_amplitude"}
_REFERENCE = {
    "step": {"kind", "target"},
    "setpoints": {"kind", "times", "targets"},
    "ramp": {"kind", "slope", "start", "t0"},
    "sine": {"kind", "amplitude", "frequency", "phase", "centre"},
    "fourier": {"kind", "frequency", "centre", "a", "b"},
}
_SECTIONS = {
    "initial": {"q", "v"},
    "friction": {"viscous", "coulomb", "law", "eps"},
    "disturbance": {"pulse", "noise"},
    "pulse": {"amplitude", "start", "end", "joints", "shape"},
    "noise": {"amplitude", "kind", "joints", "seed"},
    "actuator": {"tau", "rate_limit"},
    "sensor": {"resolution", "noise", "velocity", "lipschitz", "substeps", "seed"},
}


def _keys(table: Any, allowed: set[str], where: str) -> dict[str, Any]:
    if not isinstance(table, dict):
        raise ConfigError(f"{where} must be a table, got {type(table).__name__}")
    unknown = sorted(set(table) - allowed)
    if unknown:
        raise ConfigError(f"{where}: unknown key(s) {unknown}; allowed: {sorted(allowed)}")
    return table


def _short(x: Any, limit: int = 60) -> str:
    text = repr(x)
    return text if len(text) <= limit else text[: limit - 1] + "…"


def _floats(x: Any, where: str, n: int | None = None) -> tuple[float, ...]:
    try:
        arr = np.atleast_1d(np.asarray(x, dtype=float))
    except (TypeError, ValueError, OverflowError):
        raise ConfigError(f"{where} must be a list of numbers, got {_short(x)}") from None
    if arr.ndim != 1 or arr.size == 0 or not np.all(np.isfinite(arr)):
        raise ConfigError(f"{where} must be a non-empty list of finite numbers, got {_short(x)}")
    if n is not None and arr.size not in (1, n):
        raise ConfigError(f"{where} has {arr.size} values; expected 1 or {n} (one per joint)")
    if n is not None and arr.size == 1:
        arr = np.full(n, arr[0])
    return tuple(float(v) for v in arr)


def _joints(x: Any, where: str) -> tuple[int, ...]:
    if not isinstance(x, list) or not all(isinstance(j, int) and not isinstance(j, bool)
                                          for j in x):
        raise ConfigError(f"{where} must be a list of 0-based joint indices, got {x!r}")
    return tuple(x)


def _integer(x: Any, where: str) -> int:
    if isinstance(x, bool) or not isinstance(x, int) or x < 0:
        raise ConfigError(f"{where} must be an integer >= 0, got {x!r}")
    return x


def _number(x: Any, where: str, positive: bool = True) -> float:
    try:
        ok = not isinstance(x, bool) and isinstance(x, int | float) and math.isfinite(float(x))
    except OverflowError:
        ok = False
    if not ok:
        raise ConfigError(f"{where} must be a finite number, got {x!r}")
    if positive and not x > 0:
        raise ConfigError(f"{where} must be > 0, got {x}")
    return float(x)


@dataclass(frozen=True)
class Scenario:
    """A validated scenario.

    Attributes:
        name: scenario name (file stem).
        description: one line for people.
        duration: simulated time [s]; h: control period [s]; substeps: RK4 steps per period.
        q0, v0: initial state [rad], [rad/s].
        reference: the reference trajectory.
        friction: plant friction or None.
        disturbance: plant disturbance or None.
        actuator: the ``[actuator]`` table (lag, rate limit) or None.
        sensor: the ``[sensor]`` table (quantisation, noise, velocity estimate) or None.
        open_loop: True if the scenario applies zero torque (no controller).
        data: the TOML table it came from (for the run manifest).
        seed: seed of the disturbance noise.
    """

    name: str
    description: str
    duration: float
    h: float
    substeps: int
    q0: tuple[float, ...]
    v0: tuple[float, ...]
    reference: Reference
    friction: Friction | None
    disturbance: Disturbance | None
    open_loop: bool
    data: dict[str, Any]
    seed: int = 0
    robot: str = ""  # the robot it was adapted to by for_robot ("" = as written)
    start: str = ""  # how for_robot chose the start configuration ("" = as written)
    actuator: Actuator | None = None
    sensor: Sensor | None = None

    @property
    def n(self) -> int:
        return len(self.q0)

    def for_robot(self, robot: Robot) -> Scenario:
        """The scenario for ``robot``: itself for the thesis arm, else rebuilt from its
        ``[any_arm]`` table relative to a start configuration.

        ``[any_arm]``: ``start`` = ``"auto"`` (default: the SRDF's ``default``, ``ready``
        or ``home`` configuration if the robot has one, else ``"middle"``), ``"middle"``
        (mid-range of the finite joint limits, neutral elsewhere), ``"neutral"``, the name
        of another SRDF configuration, or a list [rad]; ``offset`` (step) or
        ``offsets`` (one per set-point time) [rad], scalar or per joint, added to the start;
        ramps and sines start from / centre on the start with the scenario's slope,
        amplitude and frequency (scalars broadcast); ``friction`` is ``"none"`` (default:
        the thesis's coefficients belong to its 5 kg links), ``"urdf"`` (the URDF's
        ``<dynamics damping friction>``; stiff ones may need more RK4 substeps) or
        ``"scenario"``; ``pulse_amplitude`` and ``noise_amplitude`` [N·m] override the
        disturbance. A reference that leaves the
        joint limits gives a warning.
        """
        preset = preset_for(robot)  # the shipped scenarios are written for the preset's arm
        if (self.robot == robot.name or preset is not None) and robot.nv == self.n:
            return self
        if preset is not None:
            raise ConfigError(f"scenario {self.name!r} is for {self.n} joints; the "
                              f"{preset.label}'s arm {robot.name!r} has {robot.nv}")
        fourier = self.data.get("reference", {}).get("kind") == "fourier"
        if fourier and robot.nv != self.n:  # its coefficients are per joint
            raise ConfigError(f"scenario {self.name!r} is an excitation written for {self.n} "
                              f"joints; {robot.name} has {robot.nv}: write one for it with "
                              f"`arm3dof excite --robot {robot.name}`")
        table = _keys(self.data.get("any_arm", {}), _ANY_ARM, "[any_arm]")
        n = robot.nv
        start, start_label = _start_configuration(robot, table.get("start", "auto"))
        data = {k: v for k, v in self.data.items() if k != "any_arm"}
        data["initial"] = {"q": start.tolist()}
        ref = dict(data.get("reference", {}))
        kind = ref.get("kind")

        def broadcast(key: str, value: Any) -> list[float]:
            return list(_floats(value, f"any_arm.{key}", n))

        if kind == "step":
            ref["target"] = (start + broadcast("offset", table.get("offset", 0.3))).tolist()
        elif kind == "setpoints":
            offsets = table.get("offsets", [0.3 * (i + 1) for i in range(len(ref["times"]))])
            if not isinstance(offsets, list) or len(offsets) != len(ref["times"]):
                raise ConfigError("any_arm.offsets needs one offset per set-point time")
            ref["targets"] = [(start + broadcast("offsets", o)).tolist() for o in offsets]
        elif kind == "ramp":
            ref["slope"] = broadcast("slope", ref["slope"][0] if isinstance(
                ref["slope"], list) else ref["slope"])
            ref.pop("start", None)
        elif kind == "sine":
            for key in ("amplitude", "frequency", "phase"):
                if key in ref:
                    val = ref[key]
                    ref[key] = broadcast(key, val[0] if isinstance(val, list) else val)
            ref.pop("centre", None)
        data["reference"] = ref
        friction = table.get("friction", "none")
        if friction == "none":
            data.pop("friction", None)
        elif friction == "urdf":
            data["friction"] = {"viscous": np.asarray(robot.model.damping).tolist(),
                                "coulomb": np.asarray(robot.model.friction).tolist()}
        elif friction == "scenario" and "friction" in data:
            fr = dict(data["friction"])
            for key in ("viscous", "coulomb"):
                if isinstance(fr.get(key), list):
                    fr[key] = fr[key][0]
            data["friction"] = fr
        elif friction != "scenario":
            raise ConfigError(
                f"any_arm.friction must be 'none', 'urdf' or 'scenario', got {friction!r}"
            )
        if "disturbance" in data:
            dist = {k: v for k, v in data["disturbance"].items()}
            if "pulse" in dist:
                pulses = dist["pulse"] if isinstance(dist["pulse"], list) else [dist["pulse"]]
                amp = table.get("pulse_amplitude")
                dist["pulse"] = [{**p, **({} if amp is None else {"amplitude": amp})}
                                 for p in pulses]
            if "noise" in dist and "noise_amplitude" in table:
                dist["noise"] = {**dist["noise"], "amplitude": table["noise_amplitude"]}
            data["disturbance"] = dist
        out = scenario_from_dict(data, self.name, self.seed)
        # the times as given (with_options), not as written in the table
        out = replace(out, data={**data, "any_arm": table}, robot=robot.name, start=start_label,
                      h=self.h, duration=self.duration, substeps=self.substeps)
        _warn_limits(out, robot)
        return out

    def with_options(
        self, *, h: float | None = None, substeps: int | None = None, seed: int | None = None,
        duration: float | None = None,
    ) -> Scenario:
        """A copy with command-line overrides applied (None keeps the scenario's value)."""
        out = self._with_options(h=h, substeps=substeps, seed=seed, duration=duration)
        _check_times(out)
        return out

    def _with_options(self, *, h: float | None, substeps: int | None, seed: int | None,
                      duration: float | None) -> Scenario:
        out = self
        if h is not None:
            out = replace(out, h=_number(h, "h"))
        if duration is not None:
            out = replace(out, duration=_number(duration, "duration"))
        if substeps is not None:
            if isinstance(substeps, bool) or not isinstance(substeps, int) or substeps < 1:
                raise ConfigError(f"substeps must be an integer >= 1, got {substeps!r}")
            out = replace(out, substeps=substeps)
        if seed is not None:
            noise = out.disturbance.noise if out.disturbance is not None else None
            dist = out.disturbance
            if dist is not None and noise is not None and "seed" not in out.data.get(
                "disturbance", {}
            ).get("noise", {}):
                dist = replace(dist, noise=replace(noise, seed=int(seed)))
            sensor = out.sensor
            if sensor is not None and "seed" not in out.data.get("sensor", {}):
                sensor = replace(sensor, seed=int(seed))
            out = replace(out, seed=_integer(seed, "seed"), disturbance=dist, sensor=sensor)
        return out


def _start_configuration(robot: Robot, spec: Any) -> tuple[np.ndarray, str]:
    """The start configuration named by ``spec`` (see :meth:`Scenario.for_robot`) and how
    it was chosen, in words."""
    named = robot.named_configurations()
    if spec == "auto":
        for name in ("default", "ready", "home"):
            if name in named:
                return named[name], f"the SRDF pose {name!r}"
        spec = "middle"
    if spec == "middle":
        lo, hi = robot.lower, robot.upper
        ok = np.isfinite(lo) & np.isfinite(hi) & (hi > lo)
        mid = 0.5 * (np.where(ok, lo, 0.0) + np.where(ok, hi, 0.0))
        return np.where(ok, mid, robot.neutral()), "the middle of the joint limits"
    if spec == "neutral":
        return robot.neutral(), "the neutral pose"
    if isinstance(spec, str):
        if spec in named:
            return named[spec], f"the SRDF pose {spec!r}"
        raise UnknownName("start configuration", spec,
                          ["auto", "middle", "neutral", *sorted(named)])
    return np.asarray(_floats(spec, "any_arm.start", robot.nv)), "the given start pose"


def _warn_limits(sc: Scenario, robot: Robot) -> None:
    """Log a warning when the reference leaves the robot's (finite) joint limits."""
    from ..simulate import time_grid

    lo, hi = robot.lower, robot.upper
    ok = np.isfinite(lo) & np.isfinite(hi) & (hi > lo)
    if not ok.any():
        return
    q_ref = sc.reference.sample(time_grid(sc.duration, sc.h))[0]
    out = ok & ((q_ref < lo).any(axis=0) | (q_ref > hi).any(axis=0))
    if out.any():
        names = [robot.joint_names[j] for j in np.flatnonzero(out)]
        log.warning("scenario %s: the reference leaves the joint limits of %s", sc.name,
                    ", ".join(names))


def _reference(table: Any, q0: tuple[float, ...]) -> Reference:
    n = len(q0)
    if not isinstance(table, dict) or "kind" not in table:
        raise ConfigError(f"[reference] needs a kind: one of {sorted(_REFERENCE)}")
    kind = table["kind"]
    if not isinstance(kind, str) or kind not in _REFERENCE:
        raise UnknownName("reference kind", str(kind), _REFERENCE)
    _keys(table, _REFERENCE[kind], f"[reference] of kind {kind!r}")
    if kind == "step":
        return Step(_floats(table.get("target"), "reference.target", n))
    if kind == "setpoints":
        times = _floats(table.get("times"), "reference.times")
        targets = table.get("targets")
        if not isinstance(targets, list) or len(targets) != len(times):
            raise ConfigError("reference.targets must be a list with one target per time")
        return Setpoints(times, tuple(_floats(tg, "reference.targets[i]", n) for tg in targets))
    if kind == "ramp":
        start = _floats(table.get("start", q0), "reference.start", n)
        t0 = _number(table.get("t0", 0.0), "reference.t0", positive=False)
        return Ramp(start, _floats(table.get("slope"), "reference.slope", n), t0)
    if kind == "fourier":  # a, b: one list of harmonic amplitudes [rad] per joint
        rows = {}
        for key in ("a", "b"):
            val = table.get(key)
            if not isinstance(val, list) or len(val) != n:
                raise ConfigError(f"reference.{key} must be {n} lists (one per joint) of "
                                  "harmonic amplitudes [rad]")
            rows[key] = tuple(_floats(r, f"reference.{key}[i]") for r in val)
        return Fourier(_floats(table.get("centre", q0), "reference.centre", n),
                       _number(table.get("frequency"), "reference.frequency"),
                       rows["a"], rows["b"])
    centre = _floats(table.get("centre", q0), "reference.centre", n)
    phase = _floats(table.get("phase", 0.0), "reference.phase", n)
    return Sine(centre, _floats(table.get("amplitude"), "reference.amplitude", n),
                _floats(table.get("frequency"), "reference.frequency", n), phase)


def _disturbance(table: Any, seed: int) -> Disturbance:
    _keys(table, _SECTIONS["disturbance"], "[disturbance]")
    pulses = table.get("pulse", [])
    if isinstance(pulses, dict):
        pulses = [pulses]
    if not isinstance(pulses, list):
        raise ConfigError(f"disturbance.pulse must be a table or a list of tables, got {pulses!r}")
    out = []
    for i, p in enumerate(pulses):
        _keys(p, _SECTIONS["pulse"], f"[[disturbance.pulse]] #{i + 1}")
        out.append(Pulse(
            amplitude=_number(p.get("amplitude", 10.0), "pulse.amplitude", positive=False),
            start=_number(p.get("start", 2.0), "pulse.start", positive=False),
            end=_number(p.get("end", 2.5), "pulse.end", positive=False),
            joints=_joints(p.get("joints", []), "pulse.joints"),
            shape=p.get("shape", "rect"),
        ))
    noise = None
    if "noise" in table:
        nz = _keys(table["noise"], _SECTIONS["noise"], "[disturbance.noise]")
        noise = Noise(
            amplitude=_number(nz.get("amplitude", 0.1), "noise.amplitude", positive=False),
            seed=_integer(nz.get("seed", seed), "noise.seed"),
            joints=_joints(nz.get("joints", []), "noise.joints"),
            kind=nz.get("kind", "uniform"),
        )
    return Disturbance(tuple(out), noise)


def scenario_from_dict(data: dict[str, Any], name: str, seed: int = 0) -> Scenario:
    """Validate a scenario table (as read from TOML)."""
    _keys(data, _TOP, f"scenario {name!r}")
    _keys(data.get("any_arm", {}), _ANY_ARM, "[any_arm]")
    if "plant" in data:  # the plant's mismatch (arm3dof.mismatch), validated here
        from ..model.mismatch import parse_plant_table

        parse_plant_table(data["plant"])
    seed = _integer(seed, "seed")
    initial = _keys(data.get("initial", {}), _SECTIONS["initial"], "[initial]")
    if "q" not in initial:
        raise ConfigError(f"scenario {name!r}: [initial] needs q (the initial positions [rad])")
    q0 = _floats(initial["q"], "initial.q")
    v0 = _floats(initial.get("v", 0.0), "initial.v", len(q0))
    substeps = data.get("substeps", 1)
    if isinstance(substeps, bool) or not isinstance(substeps, int) or substeps < 1:
        raise ConfigError(f"substeps must be an integer >= 1, got {substeps!r}")
    friction = None
    if "friction" in data:
        fr = _keys(data["friction"], _SECTIONS["friction"], "[friction]")
        friction = Friction(
            viscous=_floats(fr.get("viscous", 0.0), "friction.viscous", len(q0)),
            coulomb=_floats(fr.get("coulomb", 0.0), "friction.coulomb", len(q0)),
            law=fr.get("law", "sign"),
            eps=_number(fr.get("eps", 1e-3), "friction.eps"),
        )
    disturbance = _disturbance(data["disturbance"], seed) if "disturbance" in data else None
    actuator = sensor = None
    if "actuator" in data:
        act = _keys(data["actuator"], _SECTIONS["actuator"], "[actuator]")
        actuator = Actuator(
            tau=_number(act.get("tau", 0.0), "actuator.tau", positive=False),
            rate_limit=(math.inf if "rate_limit" not in act
                        else _number(act["rate_limit"], "actuator.rate_limit")))
    if "sensor" in data:
        sen = _keys(data["sensor"], _SECTIONS["sensor"], "[sensor]")
        velocity = sen.get("velocity", "true")
        if not isinstance(velocity, str):
            raise ConfigError(f"sensor.velocity must be a string, got {velocity!r}")
        substeps_s = sen.get("substeps", 10)
        if isinstance(substeps_s, bool) or not isinstance(substeps_s, int):
            raise ConfigError(f"sensor.substeps must be an integer, got {substeps_s!r}")
        sensor = Sensor(
            resolution=_number(sen.get("resolution", 0.0), "sensor.resolution", positive=False),
            noise=_number(sen.get("noise", 0.0), "sensor.noise", positive=False),
            velocity=velocity,  # type: ignore[arg-type]
            lipschitz=_number(sen.get("lipschitz", 100.0), "sensor.lipschitz"),
            substeps=substeps_s, seed=_integer(sen.get("seed", seed), "sensor.seed"))
    open_loop = data.get("open_loop", False)
    if not isinstance(open_loop, bool):
        raise ConfigError(f"open_loop must be true or false, got {open_loop!r}")
    sc = Scenario(
        name=name,
        description=str(data.get("description", "")),
        duration=_number(data.get("duration", 10.0), "duration"),
        h=_number(data.get("h", 0.01), "h"),
        substeps=substeps,
        q0=q0,
        v0=v0,
        reference=_reference(data.get("reference"), q0),
        friction=friction,
        disturbance=disturbance,
        open_loop=open_loop,
        data=data,
        seed=seed,
        actuator=actuator,
        sensor=sensor,
    )
    _check_times(sc)
    return sc


def _check_times(sc: Scenario) -> None:
    from ..simulate import check_substeps, control_steps

    steps = control_steps(sc.duration, sc.h)
    check_substeps(sc.substeps, steps)
    if sc.sensor is not None:  # the differentiator's steps of one run, before anything runs
        sc.sensor.check_work(steps)


#: the directory of the shipped scenarios (kept under its old private name for callers)
_builtin_dir = builtin_dir


def load_scenario(name_or_path: str | Path, seed: int = 0) -> Scenario:
    """Load a shipped scenario by name (``step``, ``setpoint``, ...) or a TOML file by path.

    Raises:
        UnknownName: not a shipped scenario and not an existing ``.toml`` file.
        ConfigError: the TOML is malformed, has unknown keys or invalid values.
    """
    p = Path(name_or_path)
    if str(name_or_path) in available_scenarios():
        path = _builtin_dir() / f"{name_or_path}.toml"
    elif p.suffix == ".toml" or p.exists():
        path = p
    else:
        raise UnknownName("scenario", str(name_or_path), available_scenarios())
    return scenario_from_dict(read_toml(path), path.stem, seed)


def closed_loop_scenarios() -> list[str]:
    """The shipped scenarios that drive a controller (not open-loop) — for a command's help.

    A file that cannot be loaded is left out here: it is reported, in one line, by the
    command that names it (:func:`~arm3dof.scenarios.load_scenario`).
    """
    names = []
    for name in available_scenarios():
        try:
            if not load_scenario(name).open_loop:
                names.append(name)
        except Arm3dofError:
            continue
    return names
