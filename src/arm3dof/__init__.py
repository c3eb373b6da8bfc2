"""arm3dof: model a robot arm from its URDF, drive it with PID, SMC and super-twisting SMC,
inject friction and disturbances, tune the gains by PSO, and see the result.

The public API::

    from arm3dof import load_robot, load_scenario, run_experiment
    exp = run_experiment(load_robot("arm3dof"), load_scenario("step"), ["stsmc"])
"""

__version__ = "0.1.0"

import importlib
from typing import Any

#: public name -> the module that defines it, imported on first use (PEP 562): the
#: command starts (and stops on Ctrl-C) without waiting for NumPy and Pinocchio.
_EXPORTS: dict[str, str] = {
    "Arm3dofError": "exceptions",
    "ConfigError": "exceptions",
    "Controller": "controllers",
    "Disturbance": "perturbations",
    "Diverged": "exceptions",
    "Dynamics": "dynamics",
    "Experiment": "experiment",
    "Friction": "perturbations",
    "InvalidGains": "exceptions",
    "InvalidURDF": "exceptions",
    "Noise": "perturbations",
    "PID": "controllers",
    "PlantChange": "mismatch",
    "Pulse": "perturbations",
    "Ramp": "references",
    "Robot": "robot",
    "RunMetrics": "metrics",
    "SMC": "controllers",
    "STSMC": "controllers",
    "Scenario": "scenarios",
    "Setpoints": "references",
    "SimResult": "simulate",
    "Sine": "references",
    "Step": "references",
    "StepInfo": "metrics",
    "UnknownName": "exceptions",
    "UnknownRobot": "exceptions",
    "UnreachablePoint": "exceptions",
    "UnsupportedModel": "exceptions",
    "available_robots": "robot",
    "available_scenarios": "scenarios",
    "cost_j": "metrics",
    "get_controller": "controllers",
    "load_gains": "scenarios",
    "load_robot": "robot",
    "load_scenario": "scenarios",
    "plant_model": "mismatch",
    "run_experiment": "experiment",
    "run_metrics": "metrics",
    "run_sweep": "sweep",
    "simulate": "simulate",
    "step_info": "metrics",
}


def __getattr__(name: str) -> Any:
    """Import a public name from its module on first use."""
    try:
        module = _EXPORTS[name]
    except KeyError:
        raise AttributeError(f"module 'arm3dof' has no attribute {name!r}") from None
    value = getattr(importlib.import_module(f".{module}", __name__), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_EXPORTS))


__all__ = [
    "PID",
    "SMC",
    "STSMC",
    "Arm3dofError",
    "ConfigError",
    "Controller",
    "Disturbance",
    "Diverged",
    "Dynamics",
    "Experiment",
    "Friction",
    "InvalidGains",
    "InvalidURDF",
    "Noise",
    "PlantChange",
    "Pulse",
    "Ramp",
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
    "available_robots",
    "available_scenarios",
    "cost_j",
    "get_controller",
    "load_gains",
    "load_robot",
    "load_scenario",
    "plant_model",
    "run_experiment",
    "run_metrics",
    "run_sweep",
    "simulate",
    "step_info",
]
