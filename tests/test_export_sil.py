"""Software in the loop: the exported C in place of the law gives the normal run's
trajectory (every built-in law on the thesis arm, UR5 and Panda, and the example plug-in),
and an export directory for another robot, law or period is refused, naming the difference."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from arm3dof.controllers import get_controller
from arm3dof.controllers.gains import resolve_gains
from arm3dof.export.compile import compile_check
from arm3dof.export.files import write_export
from arm3dof.export.law import ExportError, export_law
from arm3dof.model.dynamics import Dynamics
from arm3dof.robots import load_robot
from arm3dof.scenarios import load_scenario, resolve_scenario
from arm3dof.simulate import simulate

BUILTINS = ("pid", "smc", "stsmc", "ctc", "asta", "istsmc")
PLUGIN = str(Path(__file__).parent.parent / "examples/controllers/pd_gravity.py") + ":PDGravity"
_ROBOTS: dict[str, object] = {}


def robot(name: str):
    if name not in _ROBOTS:
        _ROBOTS[name] = load_robot(name)
    return _ROBOTS[name]


def setup_for(name: str, scenario: str = "step", duration: float = 0.5, **options):
    rob = robot(name)
    return rob, resolve_scenario(rob, load_scenario(scenario).with_options(
        duration=duration, **options), None)


def make(law: str, rob, setup, **opts):
    cls = get_controller(law)
    gains = resolve_gains(cls, rob, setup.q0, None, h=setup.scenario.h)
    return cls(Dynamics(rob), gains, **opts)


def export_to(folder: Path, law: str, rob, setup, **opts) -> Path:
    ctrl = make(law, rob, setup, **opts)
    exported = export_law(ctrl, rob, setup.scenario.h, setup.q0)
    write_export(folder, exported, rob, ctrl, "test")
    return folder


def both(law: str, rob, setup, folder: Path, **opts):
    sc = setup.scenario
    plant = Dynamics(rob) if setup.plant_model is None else Dynamics(setup.plant_model)
    kw = dict(duration=sc.duration, h=sc.h, substeps=sc.substeps, friction=setup.friction,
              disturbance=sc.disturbance, wrap=rob.wrap_mask())
    normal = simulate(plant, make(law, rob, setup, **opts), sc.reference, setup.q0, setup.v0,
                      **kw)
    sil = simulate(plant, make(law, rob, setup, **opts), sc.reference, setup.q0, setup.v0,
                   sil=folder, **kw)
    return normal, sil


CASES = ([("arm3dof", law, 1.0) for law in (*BUILTINS, PLUGIN)]
         + [(arm, law, 0.3) for arm in ("ur5", "panda") for law in BUILTINS]
         + [("kinova", "istsmc", 0.3)])  # continuous joints: the wrapped error


@pytest.mark.parametrize(("arm", "law", "duration"), CASES,
                         ids=[f"{a}-{law.split(':')[-1]}" for a, law, _ in CASES])
def test_sil_equals_normal_run(tmp_path, arm, law, duration):
    rob, setup = setup_for(arm, duration=duration)
    folder = export_to(tmp_path / "ctrl", law, rob, setup)
    compile_check(folder)  # cc -std=c99 -O2 -Wall -Wextra -Werror -pedantic
    normal, sil = both(law, rob, setup, folder)
    assert sil.backend == "sil"
    assert normal.q.shape == sil.q.shape
    assert np.all(np.isfinite(sil.q))
    assert np.abs(sil.q - normal.q).max() <= 1e-9
    assert np.abs(sil.u - normal.u).max() <= 1e-6 * max(1.0, np.abs(normal.u).max())
    moved = np.abs(sil.q[0, -1] - sil.q[0, 0]).max()
    assert moved > 1e-3  # the law drove the arm: the comparison is not of two rests


def test_sil_with_torque_limit_and_disturbance(tmp_path):
    rob, setup = setup_for("arm3dof", "disturbance", duration=1.0)
    opts = {"torque_limit": 20.0}
    folder = export_to(tmp_path / "ctrl", "istsmc", rob, setup, **opts)
    normal, sil = both("istsmc", rob, setup, folder, **opts)
    assert np.abs(sil.u).max() <= 20.0 + 1e-12
    assert np.abs(normal.u).max() == pytest.approx(20.0)  # the limit is active
    assert np.abs(sil.q - normal.q).max() <= 1e-9


def test_sil_refuses_another_law_period_or_robot(tmp_path):
    rob, setup = setup_for("arm3dof", duration=0.2)
    folder = export_to(tmp_path / "ctrl", "stsmc", rob, setup)
    with pytest.raises(ExportError, match="law 'stsmc', this run's is 'pid'"):
        both("pid", rob, setup, folder)
    rob2, setup2 = setup_for("arm3dof", duration=0.2, h=0.005)
    with pytest.raises(ExportError, match="control period of 0.01 s, this run's is 0.005 s"):
        both("stsmc", rob2, setup2, folder)
    with pytest.raises(ExportError, match="switching = 'tanh', this run's is 'sign'"):
        both("stsmc", rob, setup, folder, switching="sign")
    rob3, setup3 = setup_for("ur5", duration=0.2)
    with pytest.raises(ExportError, match="another controller model"):
        both("stsmc", rob3, setup3, folder)


def test_a_law_that_does_not_trace_is_refused(tmp_path):
    from arm3dof.controllers import Controller

    class Branchy(Controller):
        name = "branchy"
        gain_names = ("kp",)

        @classmethod
        def default_gains(cls, design):
            return {"kp": design.inertia}

        def control(self, ops, g, state, q, v, q_ref, v_ref, a_ref):
            if float(q[0, 0]) > 0:  # a branch on a value: not traceable
                return g["kp"] * q, None, {}
            return -g["kp"] * q, None, {}

    rob = robot("arm3dof")
    ctrl = Branchy(Dynamics(rob), {"kp": 1.0})
    with pytest.raises(ExportError, match="cannot export branchy: branchy's law on symbols "
                                          "gives another torque") as info:
        export_law(ctrl, rob, 0.01)
    assert "\n" not in str(info.value)


def test_sil_on_a_batch_of_uncertain_plants(tmp_path):
    """A sweep's batch: one plant per run (payload, masses, friction), gains tiled."""
    from arm3dof.model.batch import PlantBatch
    from arm3dof.model.mismatch import PlantChange, plant_friction, plant_model

    rob, setup = setup_for("arm3dof", duration=0.8)
    sc = setup.scenario
    folder = export_to(tmp_path / "ctrl", "stsmc", rob, setup)
    changes = [PlantChange(payload=p, mass_scale=m, friction_scale=f)
               for p, m, f in ((0.0, 1.0, 1.0), (0.5, 1.2, 0.5), (1.0, 0.8, 2.0))]
    plant = PlantBatch([plant_model(rob, c) for c in changes],
                       [plant_friction(setup.friction, c) for c in changes])
    kw = dict(duration=sc.duration, h=sc.h, substeps=sc.substeps, friction=None,
              disturbance=sc.disturbance, wrap=rob.wrap_mask(), on_divergence="mark")

    def batch_ctrl():
        one = make("stsmc", rob, setup)
        return type(one)(one.model, {g: np.tile(one.gains[g], (3, 1)) for g in one.gain_names})

    normal = simulate(plant, batch_ctrl(), sc.reference, setup.q0, setup.v0, **kw)
    sil = simulate(plant, batch_ctrl(), sc.reference, setup.q0, setup.v0, sil=folder, **kw)
    assert sil.q.shape == (3, sc.reference.sample(np.arange(81) * sc.h)[0].shape[0], 3)
    assert np.abs(sil.q - normal.q).max() <= 1e-9
    assert np.abs(sil.q[1] - sil.q[2]).max() > 1e-3  # the plants differ
