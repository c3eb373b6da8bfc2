"""arm3dof: model a robot arm from its URDF, drive it with PID, sliding-mode, super-twisting
and other controllers (or your own), inject friction, disturbances and model errors, tune
the gains by PSO, and see the result.

The public API::

    from arm3dof import load_robot, load_scenario, run_experiment
    exp = run_experiment(load_robot("arm3dof"), load_scenario("step"), ["stsmc"])
"""

import os as _os

# Pinocchio's parallel algorithms run on OpenMP, whose threads by default spin while they
# wait; on a machine where another process wants a core that spinning steals the time the
# work needs. Waiting passively costs nothing measurable when the machine is idle. OpenMP
# reads this when it starts, so it is set before Pinocchio is imported (a user's own
# setting is kept).
_os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

from .controllers import (  # noqa: E402
    PID,
    SMC,
    STSMC,
    Controller,
    Design,
    available_controllers,
    get_controller,
    register,
)
from .controllers.gains import load_gains  # noqa: E402
from .exceptions import (  # noqa: E402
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
from .metrics import RunMetrics, StepInfo, cost_j, run_metrics, step_info  # noqa: E402
from .model.dynamics import Dynamics  # noqa: E402
from .model.mismatch import PlantChange, plant_model  # noqa: E402
from .perturbations import Disturbance, Friction, Noise, Pulse  # noqa: E402
from .references import Ramp, Setpoints, Sine, Step  # noqa: E402
from .result import SimResult  # noqa: E402
from .robots import Robot, available_robots, load_robot  # noqa: E402
from .scenarios import (  # noqa: E402
    ResolvedScenario,
    Scenario,
    available_scenarios,
    load_scenario,
    resolve_scenario,
)
from .simulate import simulate  # noqa: E402
from .studies.experiment import Experiment, run_experiment  # noqa: E402
from .studies.sweep import run_sweep  # noqa: E402
from .version import __version__  # noqa: E402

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
