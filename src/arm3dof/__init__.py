"""arm3dof: model a robot arm from its URDF, drive it with PID, sliding-mode, super-twisting
and other controllers (or your own), inject friction, disturbances and model errors, tune
the gains by PSO, and see the result.

The public API::

    from arm3dof import load_robot, load_scenario, run_experiment
    exp = run_experiment(load_robot("arm3dof"), load_scenario("step"), ["stsmc"])
"""

import os as _os
import sys as _sys
import types as _types
from importlib import import_module as _import_module
from typing import TYPE_CHECKING

# Pinocchio's parallel algorithms run on OpenMP, whose threads by default spin while they
# wait; on a machine where another process wants a core that spinning steals the time the
# work needs. Waiting passively costs nothing measurable when the machine is idle. OpenMP
# reads this when it starts, so it is set before Pinocchio is imported (a user's own
# setting is kept).
_os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

from .exceptions import (  # noqa: E402 - light: the standard library only
    Arm3dofError,
    ConfigError,
    Diverged,
    InvalidGains,
    InvalidURDF,
    OutputError,
    UnknownName,
    UnknownRobot,
    UnreachablePoint,
    UnsupportedModel,
)
from .version import __version__  # noqa: E402

if TYPE_CHECKING:  # what the names below are, for type checkers; imported on first use
    from .analysis.metrics import RunMetrics, StepInfo, cost_j, run_metrics, step_info
    from .controllers import (
        PID,
        SMC,
        STSMC,
        Controller,
        Design,
        available_controllers,
        get_controller,
        register,
    )
    from .controllers.gains import load_gains
    from .model.dynamics import Dynamics
    from .model.mismatch import PlantChange, plant_model
    from .model.perturbations import Disturbance, Friction, Noise, Pulse
    from .robots import Robot, available_robots, load_robot
    from .scenarios import (
        ResolvedScenario,
        Scenario,
        available_scenarios,
        load_scenario,
        resolve_scenario,
    )
    from .simulate import simulate
    from .simulate.references import Ramp, Setpoints, Sine, Step
    from .simulate.result import SimResult
    from .studies.experiment import Experiment, run_experiment
    from .studies.sweep import run_sweep

#: The public names imported on first use (PEP 562): ``import arm3dof`` (and so every
#: ``arm3dof`` command's start-up) loads neither NumPy nor Pinocchio until a name needs them.
#: module (relative) -> the public names it defines
_LAZY_MODULES: dict[str, tuple[str, ...]] = {
    ".controllers": (
        "PID", "SMC", "STSMC", "Controller", "Design", "available_controllers", "get_controller",
        "register",
    ),
    ".controllers.gains": ("load_gains",),
    ".analysis.metrics": ("RunMetrics", "StepInfo", "cost_j", "run_metrics", "step_info"),
    ".model.dynamics": ("Dynamics",),
    ".model.mismatch": ("PlantChange", "plant_model"),
    ".model.perturbations": ("Disturbance", "Friction", "Noise", "Pulse"),
    ".simulate.references": ("Ramp", "Setpoints", "Sine", "Step"),
    ".simulate.result": ("SimResult",),
    ".robots": ("Robot", "available_robots", "load_robot"),
    ".scenarios": (
        "ResolvedScenario", "Scenario", "available_scenarios", "load_scenario",
        "resolve_scenario",
    ),
    ".simulate": ("simulate",),
    ".studies.experiment": ("Experiment", "run_experiment"),
    ".studies.sweep": ("run_sweep",),
}
_LAZY = {name: module for module, names in _LAZY_MODULES.items() for name in names}


def __getattr__(name: str) -> object:
    """A public name, imported from its module the first time it is asked for."""
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(_import_module(module, __name__), name)
    globals()[name] = value  # the next look-up is a plain attribute
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))


class _Namespace(_types.ModuleType):
    """The package's module type: a submodule that shares a public name's spelling
    (``arm3dof.simulate``, the module of :func:`simulate`) does not hide the name when
    the import system binds the loaded submodule on the package."""

    def __setattr__(self, name: str, value: object) -> None:
        if name in _LAZY and isinstance(value, _types.ModuleType) \
                and value.__name__ == f"{__name__}.{name}":
            value = getattr(value, name)
        super().__setattr__(name, value)


_sys.modules[__name__].__class__ = _Namespace

__all__ = [
    "PID",
    "SMC",
    "STSMC",
    "Arm3dofError",
    "ConfigError",
    "Controller",
    "Design",
    "Disturbance",
    "Diverged",
    "Dynamics",
    "Experiment",
    "Friction",
    "InvalidGains",
    "InvalidURDF",
    "Noise",
    "OutputError",
    "PlantChange",
    "Pulse",
    "Ramp",
    "ResolvedScenario",
    "Robot",
    "RunMetrics",
    "Scenario",
    "Setpoints",
    "SimResult",
    "Sine",
    "Step",
    "StepInfo",
    "UnknownName",
    "UnknownRobot",
    "UnreachablePoint",
    "UnsupportedModel",
    "__version__",
    "available_controllers",
    "available_robots",
    "available_scenarios",
    "cost_j",
    "get_controller",
    "load_gains",
    "load_robot",
    "load_scenario",
    "plant_model",
    "register",
    "resolve_scenario",
    "run_experiment",
    "run_metrics",
    "run_sweep",
    "simulate",
    "step_info",
]
