"""Scenarios: named TOML files shipped with the package (or a user's file), listed
(:mod:`.catalog`, light), validated (:mod:`.scenario`), and resolved for the robot they run
on (:mod:`.resolve`). The names of the two heavier modules are imported on first use
(PEP 562), so listing the scenarios loads neither NumPy nor Pinocchio."""

from __future__ import annotations

from importlib import import_module
from typing import TYPE_CHECKING

from .catalog import available_scenarios

if TYPE_CHECKING:
    from .resolve import ResolvedScenario, resolve_scenario
    from .scenario import Scenario, closed_loop_scenarios, load_scenario, scenario_from_dict

_LAZY = {"ResolvedScenario": ".resolve", "resolve_scenario": ".resolve",
         "Scenario": ".scenario", "closed_loop_scenarios": ".scenario",
         "load_scenario": ".scenario", "scenario_from_dict": ".scenario"}

__all__ = [
    "ResolvedScenario",
    "Scenario",
    "available_scenarios",
    "closed_loop_scenarios",
    "load_scenario",
    "resolve_scenario",
    "scenario_from_dict",
]


def __getattr__(name: str) -> object:
    """A name of :mod:`.scenario` or :mod:`.resolve`, imported the first time it is asked."""
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(import_module(module, __name__), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
