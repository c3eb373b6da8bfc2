"""A :class:`Preset`: what a publication reports for one arm, and how to recognise the arm.

A preset holds, per controller name, the published gains, the PSO bounds of the gain
vector (and whether that vector shares each gain between the joints), the PSO settings used,
and the reported figures per scenario (e.g. a step's rise and settling time per joint); and,
per scenario, the duration and the words the reported figures apply to. It is data, read
from a TOML file by :func:`load_preset`::

    name = "mylab"
    description = "the published gains of the lab's arm"
    label = "paper"                    # column heading of the reported values
    matches = "mylab.arm:is_our_arm"   # optional: robot -> bool (the default: never)
    fingerprints = ["<sha256>"]        # optional: model digests (fingerprint_digest)

    [scenarios.step]
    duration = 10.0                    # [s] the reported figures' run lasts
    note = "the paper's values (Table 3) for the step ..."

    [controllers.pid]
    gains = { kp = 20.0, ki = 0.1, kd = 4.0 }   # a number (all joints) or one per joint
    bounds = { lower = [0.1, 0.1, 0.1], upper = [30.0, 20.0, 20.0] }
    shared = true                      # the bounds' vector shares each gain between joints
    pso = { swarm = 50, iterations = 20, cost_weight = 0.1 }
    [controllers.pid.reported.step]    # per joint; keys as in metrics.json's "step" entries
    rise_time = [0.22, 0.39, 0.36]     # [s]
    settling_time = [0.35, 3.2, 1.3]   # [s]
    overshoot = [0.13, 29.1, 1.9]      # [%]
    undershoot = [0.0, 3.3, 0.0]       # [%]

A robot *matches* a preset when the ``matches`` hook says so or its model's
:func:`fingerprint_digest` is among ``fingerprints``; a reduced model (locked joints) never
does. ``checks`` names an optional hook ``(robot, sample) -> ClosedFormChecks | None`` that
``arm3dof check`` runs beside its structural checks (:mod:`arm3dof.model.checks`). Hooks are
``"module:attribute"`` strings, imported on first use.
"""

from __future__ import annotations

import hashlib
import importlib
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ..exceptions import ConfigError
from ..util.tomlfile import read_toml

if TYPE_CHECKING:
    from ..robots.robot import Robot

__all__ = ["ControllerPreset", "Preset", "ScenarioPreset", "fingerprint_digest",
           "load_preset", "preset_from_table"]

#: A gain as published: one number for every joint, or one per joint.
Gain = float | tuple[float, ...]


@dataclass(frozen=True)
class ScenarioPreset:
    """A scenario the reported figures belong to.

    Attributes:
        name: the scenario's name (as ``arm3dof run NAME`` knows it).
        duration: how long the reported run lasts [s].
        note: what the reported figures are, in words (a report prints it).
    """

    name: str
    duration: float
    note: str = ""


@dataclass(frozen=True)
class ControllerPreset:
    """What a preset holds for one controller.

    Attributes:
        gains: gain name -> one number or one per joint (units of the law's gains).
        bounds: PSO bounds ``(lower, upper)`` of the law's flat gain vector, or None.
        shared: whether that vector shares each gain between the joints (one entry per gain).
        pso: PSO settings used for those bounds (``swarm``, ``iterations``,
            ``cost_weight``), where published.
        reported: scenario name -> metric name -> one value per joint.
    """

    gains: Mapping[str, Gain] = field(default_factory=dict)
    bounds: tuple[tuple[float, ...], tuple[float, ...]] | None = None
    shared: bool = False
    pso: Mapping[str, float] = field(default_factory=dict)
    reported: Mapping[str, Mapping[str, tuple[float, ...]]] = field(default_factory=dict)


@dataclass(frozen=True)
class Preset:
    """Published gains, bounds and figures of one arm (see the module docstring).

    Attributes:
        name: the registry name (``arm3dof run --gains NAME`` in time).
        description: one line on where the values come from.
        label: column heading of the reported values beside a run's own.
        controllers: controller name -> :class:`ControllerPreset`.
        scenarios: scenario name -> :class:`ScenarioPreset` (those with reported figures).
        matches_hook: ``"module:function"`` (robot -> bool), or "" (fingerprints only).
        fingerprints: :func:`fingerprint_digest` of the models that match.
        checks_hook: ``"module:function"`` of the closed-form cross-check, or "".
    """

    name: str
    description: str
    label: str
    controllers: Mapping[str, ControllerPreset]
    scenarios: Mapping[str, ScenarioPreset] = field(default_factory=dict)
    matches_hook: str = ""
    fingerprints: frozenset[str] = frozenset()
    checks_hook: str = ""

    def matches(self, robot: Robot) -> bool:
        """Whether ``robot`` is the arm of this preset (never a reduced model)."""
        if robot.locked_joints:
            return False
        if self.fingerprints and fingerprint_digest(robot) in self.fingerprints:
            return True
        return bool(self.matches_hook and _hook(self.matches_hook)(robot))

    def checks(self) -> Callable[..., Any] | None:
        """The closed-form cross-check hook, or None."""
        return _hook(self.checks_hook) if self.checks_hook else None

    def reports(self, scenario: str) -> bool:
        """Whether the preset reports figures for ``scenario`` (a run of it as written, on
        the nominal plant of the preset's arm, is the run they describe)."""
        return scenario in self.scenarios

    def controller(self, name: str) -> ControllerPreset | None:
        """What the preset holds for controller ``name``, or None."""
        return self.controllers.get(name)

    def gains(self, name: str) -> dict[str, float | list[float]] | None:
        """A fresh copy of controller ``name``'s gains, or None."""
        c = self.controllers.get(name)
        if c is None or not c.gains:
            return None
        return {k: (list(v) if isinstance(v, tuple) else v) for k, v in c.gains.items()}

    def bounds(self, name: str) -> tuple[list[float], list[float]] | None:
        """Controller ``name``'s PSO bounds (lower, upper), or None."""
        c = self.controllers.get(name)
        return None if c is None or c.bounds is None else (list(c.bounds[0]),
                                                             list(c.bounds[1]))

    def reported(self, name: str, scenario: str) -> dict[str, Any] | None:
        """Controller ``name``'s reported figures for ``scenario`` as a JSON-ready record
        (``preset``, ``label``, ``scenario``, ``duration``, ``note``, ``metrics``: metric ->
        per-joint values), or None when the preset reports none."""
        c = self.controllers.get(name)
        sc = self.scenarios.get(scenario)
        if c is None or sc is None or scenario not in c.reported:
            return None
        return {"preset": self.name, "label": self.label, "scenario": scenario,
                "duration": sc.duration, "note": sc.note,
                "metrics": {k: list(v) for k, v in c.reported[scenario].items()}}


def fingerprint_digest(robot: Robot) -> str:
    """SHA-256 of the robot's model content (:func:`arm3dof.robots.fingerprint.
    model_fingerprint`: joints, placements, inertias, gravity; not names or files)."""
    from ..robots.fingerprint import model_fingerprint

    return hashlib.sha256(repr(model_fingerprint(robot.model)).encode()).hexdigest()


def _hook(spec: str) -> Callable[..., Any]:
    module, _, attr = spec.partition(":")
    try:
        obj = getattr(importlib.import_module(module), attr)
    except (ImportError, AttributeError) as exc:
        raise ConfigError(f"preset hook {spec!r} cannot be loaded: {exc}") from None
    if not callable(obj):
        raise ConfigError(f"preset hook {spec!r} is not callable")
    return obj  # type: ignore[no-any-return]


# -- reading and checking -----------------------------------------------------------------
def load_preset(path: str | Path) -> Preset:
    """The preset of a TOML file (the module docstring gives its shape).

    Raises:
        ConfigError: unreadable, or a value of the wrong type or range (one line).
    """
    return preset_from_table(read_toml(Path(path)), str(path))


def preset_from_table(data: Mapping[str, Any], where: str = "preset") -> Preset:
    """A :class:`Preset` from the parsed TOML table (checked; ``where`` names it in errors)."""
    _keys(data, {"name", "description", "label", "matches", "fingerprints", "checks",
                 "scenarios", "controllers"}, where)
    name = _text(data.get("name"), f"{where}: name")
    if not name or not name.replace("-", "_").isidentifier():
        raise ConfigError(f"{where}: name must be an identifier such as 'mylab', got {name!r}")
    for key in ("matches", "checks"):
        spec = data.get(key, "")
        if spec and (not isinstance(spec, str) or spec.count(":") != 1):
            raise ConfigError(f"{where}: {key} must be 'module:function', got {spec!r}")
    fps = data.get("fingerprints", [])
    if not isinstance(fps, list) or not all(isinstance(f, str) for f in fps):
        raise ConfigError(f"{where}: fingerprints must be a list of SHA-256 hex strings")
    scenarios = {str(k): _scenario(str(k), v, f"{where}: [scenarios.{k}]")
                 for k, v in _table(data.get("scenarios", {}), f"{where}: scenarios").items()}
    controllers = {str(k): _controller(v, set(scenarios), f"{where}: [controllers.{k}]")
                   for k, v in _table(data.get("controllers", {}),
                                      f"{where}: controllers").items()}
    return Preset(name=name, description=_text(data.get("description", ""), where),
                  label=_text(data.get("label", name), f"{where}: label"),
                  controllers=controllers, scenarios=scenarios,
                  matches_hook=str(data.get("matches", "")), fingerprints=frozenset(fps),
                  checks_hook=str(data.get("checks", "")))


def _keys(table: Mapping[str, Any], allowed: set[str], where: str) -> None:
    unknown = sorted(set(table) - allowed)
    if unknown:
        raise ConfigError(f"{where}: unknown key(s) {unknown}; allowed: {sorted(allowed)}")


def _table(value: Any, where: str) -> Mapping[str, Any]:
    if not isinstance(value, Mapping):
        raise ConfigError(f"{where} must be a table")
    return value


def _text(value: Any, where: str) -> str:
    if not isinstance(value, str):
        raise ConfigError(f"{where} must be a string, got {value!r}")
    return value


def _number(value: Any, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(
            value):
        raise ConfigError(f"{where} must be a finite number, got {value!r}")
    return float(value)


def _numbers(value: Any, where: str) -> tuple[float, ...]:
    if not isinstance(value, list) or not value:
        raise ConfigError(f"{where} must be a non-empty list of numbers, got {value!r}")
    return tuple(_number(v, where) for v in value)


def _scenario(name: str, value: Any, where: str) -> ScenarioPreset:
    t = _table(value, where)
    _keys(t, {"duration", "note"}, where)
    duration = _number(t.get("duration"), f"{where} duration")
    if duration <= 0:
        raise ConfigError(f"{where}: duration must be > 0 s, got {duration}")
    return ScenarioPreset(name, duration, _text(t.get("note", ""), f"{where} note"))


def _controller(value: Any, scenarios: set[str], where: str) -> ControllerPreset:
    t = _table(value, where)
    _keys(t, {"gains", "bounds", "shared", "pso", "reported"}, where)
    gains: dict[str, Gain] = {}
    for g, v in _table(t.get("gains", {}), f"{where} gains").items():
        gains[str(g)] = (_numbers(v, f"{where} gain {g}") if isinstance(v, list)
                         else _number(v, f"{where} gain {g}"))
    bounds = None
    if "bounds" in t:
        b = _table(t["bounds"], f"{where} bounds")
        _keys(b, {"lower", "upper"}, f"{where} bounds")
        lower = _numbers(b.get("lower"), f"{where} bounds lower")
        upper = _numbers(b.get("upper"), f"{where} bounds upper")
        if len(lower) != len(upper) or any(lo > hi for lo, hi in zip(lower, upper,
                                                                    strict=True)):
            raise ConfigError(f"{where}: bounds need lower <= upper, of equal lengths")
        bounds = (lower, upper)
    shared = t.get("shared", False)
    if not isinstance(shared, bool):
        raise ConfigError(f"{where}: shared must be true or false, got {shared!r}")
    pso_table = _table(t.get("pso", {}), f"{where} pso")
    _keys(pso_table, {"swarm", "iterations", "cost_weight"}, f"{where} pso")
    pso = {k: _number(v, f"{where} pso {k}") for k, v in pso_table.items()}
    reported: dict[str, dict[str, tuple[float, ...]]] = {}
    for sc, figures in _table(t.get("reported", {}), f"{where} reported").items():
        if sc not in scenarios:
            raise ConfigError(f"{where}: reported figures for scenario {sc!r}, which has no "
                              f"[scenarios.{sc}] table (its duration and note)")
        rows = _table(figures, f"{where} reported.{sc}")
        reported[str(sc)] = {str(k): _numbers(v, f"{where} reported.{sc}.{k}")
                             for k, v in rows.items()}
        if len({len(v) for v in reported[sc].values()}) > 1:
            raise ConfigError(f"{where}: reported.{sc} figures have different joint counts")
    return ControllerPreset(gains=gains, bounds=bounds, shared=shared, pso=pso,
                            reported=reported)
