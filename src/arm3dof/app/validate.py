"""The app's request checks: a JSON body becomes the arguments of the Python API, or one
:class:`~arm3dof.exceptions.ConfigError` line saying what is allowed.

Every number is bounded before anything is simulated, so that one request cannot hold the
server for minutes: the simulated time (:data:`MAX_DURATION`), the control periods
(:data:`MAX_PERIODS`) and the RK4 steps per period (:data:`MAX_SUBSTEPS`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from ..exceptions import ConfigError

__all__ = ["MAX_DURATION", "MAX_PERIODS", "MAX_SUBSTEPS", "RunRequest", "number",
           "parse_run", "positive_int"]

#: Longest simulated time a request may ask for [s].
MAX_DURATION = 60.0
#: Most control periods of one run (duration / h).
MAX_PERIODS = 20_000
#: Most RK4 steps per control period.
MAX_SUBSTEPS = 20

#: The keys a run request may carry, with what each is.
RUN_KEYS = {
    "robot": "a robot name", "scenario": "a scenario name", "controller": "a controller name",
    "gains": "'thesis', 'defaults' or a table of gains", "h": "control period [s]",
    "duration": "simulated time [s]", "substeps": "RK4 steps per period", "seed": "noise seed",
    "payload": "payload [kg]", "mass_scale": "link mass factor",
    "friction_scale": "friction factor", "law": "'thesis' or 'full'",
    "switching": "'tanh', 'sign' or 'sat'", "eps": "boundary layer [rad/s]",
    "torque_limit": "[N·m] or 'urdf'", "anti_windup": "true or false",
    "backend": "'auto', 'native' or 'numpy'",
}


@dataclass(frozen=True)
class RunRequest:
    """A checked run request: what :func:`arm3dof.run_experiment` needs.

    ``gains`` is None (the law's usual choice), ``"thesis"``, ``"defaults"`` or a table
    gain name -> list of numbers. ``times`` holds h, duration, substeps given (else the
    scenario's); ``plant`` the plant changes given; ``options`` the controller options.
    """

    robot: str
    scenario: str
    controller: str
    gains: str | dict[str, list[float]] | None
    times: dict[str, Any] = field(default_factory=dict)
    seed: int = 0
    plant: dict[str, float] = field(default_factory=dict)
    options: dict[str, Any] = field(default_factory=dict)
    backend: str = "auto"


def number(body: Mapping[str, Any], key: str, *, low: float = 0.0, high: float = math.inf,
           strict: bool = False) -> float | None:
    """``body[key]`` as a finite float in [low, high] (``(low, high]`` if strict), or None
    when absent or null."""
    value = body.get(key)
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ConfigError(f"{key} must be a number, got {value!r}")
    x = float(value)
    if not math.isfinite(x) or x < low or (strict and x <= low) or x > high:
        side = f"> {low:g}" if strict else f">= {low:g}"
        top = f" and <= {high:g}" if math.isfinite(high) else ""
        raise ConfigError(f"{key} must be a finite number {side}{top}, got {value!r}")
    return x


def positive_int(body: Mapping[str, Any], key: str, high: int) -> int | None:
    """``body[key]`` as an integer in [1, high], or None when absent."""
    value = body.get(key)
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, int) or not 1 <= value <= high:
        raise ConfigError(f"{key} must be an integer in [1, {high}], got {value!r}")
    return value


def _text(body: Mapping[str, Any], key: str, default: str, allowed: tuple[str, ...] | None
          = None) -> str:
    value = body.get(key, default)
    if value is None:
        value = default
    if not isinstance(value, str) or not value.strip():
        raise ConfigError(f"{key} must be a name (a string), got {value!r}")
    if allowed is not None and value not in allowed:
        raise ConfigError(f"{key} must be one of {', '.join(allowed)}, got {value!r}")
    return value.strip()


def _gains(value: Any) -> str | dict[str, list[float]] | None:
    if value is None or value in ("thesis", "defaults"):
        return value
    if isinstance(value, str):
        raise ConfigError(f"gains must be 'thesis', 'defaults' or a table of gains, "
                          f"got {value!r}")
    if not isinstance(value, Mapping) or not value:
        raise ConfigError("gains must be 'thesis', 'defaults' or a table name -> number or "
                          "list of numbers, e.g. {\"k1\": [4.26, 15, 18.8]}")
    out = {}
    for name, entry in value.items():
        items = entry if isinstance(entry, list) else [entry]
        if not items or len(items) > 64:
            raise ConfigError(f"gain {name!r} must have 1 to 64 values, got {len(items)}")
        nums = []
        for x in items:
            if isinstance(x, bool) or not isinstance(x, int | float):
                raise ConfigError(f"gain {name!r} is not numeric: {x!r}")
            nums.append(float(x))
        out[str(name)] = nums
    return out


def parse_run(body: Any, default_robot: str, default_controller: str) -> RunRequest:
    """Check a run request (``POST /api/simulate`` and the others that simulate).

    Raises:
        ConfigError: not an object, an unknown key, or a value out of range.
    """
    if not isinstance(body, Mapping):
        raise ConfigError("the request body must be a JSON object")
    unknown = sorted(set(body) - set(RUN_KEYS))
    if unknown:
        raise ConfigError(f"unknown key(s) {unknown}; allowed: {', '.join(RUN_KEYS)}")
    robot = _text(body, "robot", default_robot)
    scenario = _text(body, "scenario", "step")
    controller = _text(body, "controller", default_controller)
    h = number(body, "h", low=1e-5, high=0.1)
    duration = number(body, "duration", high=MAX_DURATION, strict=True)
    substeps = positive_int(body, "substeps", MAX_SUBSTEPS)
    seed_value = body.get("seed", 0)
    if isinstance(seed_value, bool) or not isinstance(seed_value, int) \
            or not 0 <= seed_value < 2**32:
        raise ConfigError(f"seed must be an integer in [0, 2**32), got {seed_value!r}")
    plant = {k: v for k, v in (
        ("payload", number(body, "payload", high=1e3)),
        ("mass_scale", number(body, "mass_scale", high=100.0, strict=True)),
        ("friction_scale", number(body, "friction_scale", high=100.0))) if v is not None}
    options: dict[str, Any] = {}
    if body.get("law") is not None:
        options["law"] = _text(body, "law", "thesis", ("thesis", "full"))
    if body.get("switching") is not None:
        options["switching"] = _text(body, "switching", "tanh", ("tanh", "sign", "sat"))
    eps = number(body, "eps", high=1e3, strict=True)
    if eps is not None:
        options["eps"] = eps
    limit = body.get("torque_limit")
    if limit == "urdf":
        options["torque_limit"] = "urdf"
    elif limit is not None:
        options["torque_limit"] = number(body, "torque_limit", high=1e6, strict=True)
    if body.get("anti_windup") is not None:
        if not isinstance(body["anti_windup"], bool):
            raise ConfigError(f"anti_windup must be true or false, got {body['anti_windup']!r}")
        options["anti_windup"] = body["anti_windup"]
    backend = _text(body, "backend", "auto", ("auto", "native", "numpy"))
    times = {k: v for k, v in (("h", h), ("duration", duration), ("substeps", substeps))
             if v is not None}
    return RunRequest(robot, scenario, controller, _gains(body.get("gains")), times,
                      seed_value, plant, options, backend)


def check_periods(duration: float, h: float, substeps: int) -> None:
    """Refuse a run longer than the bounds of the module docstring."""
    periods = duration / h
    if duration > MAX_DURATION or periods > MAX_PERIODS:
        raise ConfigError(f"a run of {duration:g} s at h = {h:g} s is {periods:.0f} control "
                          f"periods; the app allows at most {MAX_DURATION:g} s and "
                          f"{MAX_PERIODS} periods (use `arm3dof run` for longer runs)")
    if substeps > MAX_SUBSTEPS:
        raise ConfigError(f"substeps must be at most {MAX_SUBSTEPS}, got {substeps}")


def cli_flags(req: RunRequest) -> list[str]:
    """The ``arm3dof`` options that ask for what ``req`` asks (for a manifest's command)."""
    out = ["--robot", req.robot]
    for key, value in (*req.times.items(), *req.plant.items(), *req.options.items()):
        flag = "--" + key.replace("_", "-")
        if key == "anti_windup":
            out += [] if value else ["--no-anti-windup"]
        else:
            out += [flag, f"{value:g}" if isinstance(value, float) else str(value)]
    if req.seed:
        out += ["--seed", str(req.seed)]
    if req.backend != "auto":
        out += ["--backend", req.backend]
    return out
