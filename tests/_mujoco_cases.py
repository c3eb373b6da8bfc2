"""Shared set-up of the MuJoCo-plant tests: one scenario, one controller, on both plants."""

from __future__ import annotations

from dataclasses import replace
from typing import Any

from arm3dof import load_robot, load_scenario
from arm3dof.controllers import get_controller
from arm3dof.controllers.gains import resolve_gains
from arm3dof.controllers.options import options_for
from arm3dof.model.dynamics import Dynamics
from arm3dof.model.perturbations import Friction
from arm3dof.scenarios import resolve_scenario
from arm3dof.simulate import simulate

GIVEN = {"law": "thesis", "switching": "tanh", "eps": None, "torque_limit": None,
         "anti_windup": True}


def setup(robot_name: str, scenario: str = "step", friction: bool | Friction = True,
          plant: dict[str, Any] | None = None, **changes: Any):
    """``(robot, resolved scenario, plant Dynamics, controller factory)``; ``friction``
    True (the scenario's), False (none) or a :class:`Friction` replacing it."""
    robot = load_robot(robot_name)
    sc = load_scenario(scenario)
    if changes:
        sc = replace(sc, **changes)
    res = resolve_scenario(robot, sc, plant)
    if isinstance(friction, Friction):
        res = replace(res, friction=friction)
    elif not friction:
        res = replace(res, friction=None)
    dyn = Dynamics(robot)
    plant_dyn = dyn if res.plant_model is None else Dynamics(res.plant_model)

    def controller(name: str):
        cls = get_controller(name)
        table = resolve_gains(cls, robot, res.q0, None, h=res.scenario.h)
        return cls(dyn, table, **options_for(cls, robot, GIVEN))

    return robot, res, plant_dyn, controller


def run_kwargs(robot, res) -> dict[str, Any]:
    """The keyword arguments both simulators take for ``res``."""
    sc = res.scenario
    return {"duration": sc.duration, "h": sc.h, "substeps": sc.substeps,
            "friction": res.friction, "disturbance": sc.disturbance,
            "wrap": robot.wrap_mask(), "scenario": sc.name,
            "joint_names": tuple(robot.joint_names), "actuator": sc.actuator,
            "sensor": sc.sensor}


def both(robot_name: str, law: str, friction: bool | Friction = True, backend: str = "numpy",
         options: Any = None, **changes: Any):
    """The Pinocchio plant's and the MuJoCo plant's results of one run."""
    from arm3dof.simulate.mujoco import simulate_mujoco

    robot, res, plant, controller = setup(robot_name, friction=friction, **changes)
    kw = run_kwargs(robot, res)
    sc = res.scenario
    pin_res = simulate(plant, controller(law), sc.reference, res.q0, res.v0,
                       backend=backend, **kw)
    mj_res = simulate_mujoco(plant, controller(law), sc.reference, res.q0, res.v0,
                             options=options, **kw)
    return pin_res, mj_res
