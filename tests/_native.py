"""Shared by the native-loop tests: the arms, the laws, running both backends and
comparing them (tests/test_native_loop.py, tests/test_native_plugins.py)."""

from __future__ import annotations

import functools
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from arm3dof import load_robot, load_scenario
from arm3dof.controllers import (
    Controller,
    available_controllers,
    get_controller,
)
from arm3dof.controllers.gains import resolve_gains
from arm3dof.model.dynamics import Dynamics
from arm3dof.scenarios import ResolvedScenario, resolve_scenario
from arm3dof.simulate import simulate
from arm3dof.simulate.references import Step
from arm3dof.simulate.result import SimResult

ROOT = Path(__file__).resolve().parents[1]
PD_GRAVITY = f"{ROOT / 'examples' / 'controllers' / 'pd_gravity.py'}:PDGravity"
ROBOTS = ["arm3dof", "ur5", "panda", "double_pendulum", "kinova"]
BUILTIN = ["pid", "smc", "stsmc", "ctc", "asta", "istsmc"]
#: collected once: the registered laws (a plug-in loaded later is not a built-in)
LAWS = available_controllers()
#: native − NumPy, absolute: rad, rad/s, rad/s (s), N·m. Rounding is ~1e-13 on these runs.
TOL = {"q": 1e-9, "v": 1e-9, "s": 1e-9, "u": 1e-8}
#: and relative, for the samples just before a divergence (torques of 1e6 N·m)
RTOL = 1e-12
#: the thesis arm's step; 2 s holds the whole transient
SHORT = 2.0
#: a PID derivative gain [N·m·s/rad] that blows RK4 up within 0.06 s on the thesis step,
#: and one that does within 0.03 s
KD_SLOW, KD_FAST = 60.0, 2000.0


class Arm(NamedTuple):
    robot: Any
    dyn: Dynamics
    rs: ResolvedScenario
    wrap: np.ndarray | None


@functools.cache
def arm(name: str, scenario: str = "step") -> Arm:
    """A robot, its Dynamics and its resolved scenario (kinova: continuous joints wrap)."""
    robot = load_robot(name)
    wrap = robot.wrap_mask()
    rs = resolve_scenario(robot, load_scenario(scenario))
    assert rs.plant_model is None  # the nominal plant: the controller's model
    return Arm(robot, Dynamics(robot), rs, wrap if wrap.any() else None)


def _wrapping_step(a: Arm) -> Step:
    """Kinova's step with targets π + 0.2 rad and −(2π + 0.3) rad away on its first two
    continuous joints (0.3 rad on the others): wrapped errors of π − 0.2 and 0.3 rad."""
    assert a.wrap is not None
    cont = np.flatnonzero(a.wrap)
    target = a.rs.q0 + 0.3
    target[cont[0]] += np.pi - 0.1  # π + 0.2 in all
    target[cont[1]] -= 2 * np.pi + 0.6  # −(2π + 0.3) in all
    return Step(target)


def gains_for(law: str | type[Controller], a: Arm) -> dict[str, list[float]]:
    """Thesis gains on the thesis arm where the law has them, else its defaults."""
    return resolve_gains(law, a.robot, a.rs.q0, None, h=a.rs.scenario.h)


def make(spec: str | type[Controller], a: Arm, gains: dict | None = None,
         **options: Any) -> Controller:
    """The law ``spec`` on ``a``'s model with ``gains`` (default: :func:`gains_for`)."""
    cls = get_controller(spec) if isinstance(spec, str) else spec
    return cls(a.dyn, gains_for(cls, a) if gains is None else gains, **options)


def run(a: Arm, ctrl: Controller, backend: str, **kw: Any) -> SimResult:
    """``ctrl`` on ``a``'s scenario (keyword overrides win)."""
    sc = a.rs.scenario
    opts: dict[str, Any] = dict(duration=SHORT, h=sc.h, substeps=sc.substeps,
                                friction=a.rs.friction, disturbance=sc.disturbance,
                                wrap=a.wrap, scenario=sc.name, backend=backend)
    opts.update(kw)
    reference = opts.pop("reference", sc.reference)
    q0 = opts.pop("q0", a.rs.q0)
    return simulate(a.dyn, ctrl, reference, q0, a.rs.v0, **opts)


def both(a: Arm, factory: Any, **kw: Any) -> tuple[SimResult, SimResult]:
    """(NumPy, native) runs, each with a fresh controller from ``factory()``."""
    return run(a, factory(), "numpy", **kw), run(a, factory(), "native", **kw)


def assert_agree(native: SimResult, ref: SimResult) -> None:
    """Same divergence marks; q, v, u, s, e within :data:`TOL` (NaN where NaN)."""
    np.testing.assert_array_equal(native.diverged, ref.diverged)
    np.testing.assert_array_equal(native.diverged_at, ref.diverged_at)
    for name, atol in {**TOL, "e": TOL["q"]}.items():
        x, y = getattr(native, name), getattr(ref, name)
        if y is None:
            assert x is None, name
            continue
        np.testing.assert_allclose(x, y, rtol=RTOL, atol=atol, err_msg=name)


def assert_moves(res: SimResult) -> None:
    """The run is a real one: finite, and the arm moved (not a trivially equal pair)."""
    assert not res.diverged.any()
    assert np.all(np.isfinite(res.q)) and np.all(np.isfinite(res.u))
    assert np.abs(res.q - res.q[:, :1]).max() > 1e-3


def same_bytes(x: SimResult, y: SimResult) -> None:
    for name in ("q", "v", "u", "s", "e", "diverged", "diverged_at"):
        a, b = getattr(x, name), getattr(y, name)
        assert (a is None) == (b is None), name
        if a is not None:
            assert a.tobytes() == b.tobytes(), name
