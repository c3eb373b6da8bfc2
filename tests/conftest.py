"""Shared fixtures: the bundled thesis arms with their closed-form parameters, seeded states."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import pytest

from arm3dof.robots import Robot, load_robot
from arm3dof.thesis.analytic import ArmParams

#: The bundled thesis arms and the parameters of their closed-form model.
THESIS_PARAMS: dict[str, ArmParams] = {
    "arm3dof": ArmParams.point_mass(),
    "arm3dof-rods": ArmParams.rods(),
}


class ThesisArm(NamedTuple):
    """A bundled thesis arm and the analytic parameters that describe it."""

    robot: Robot
    params: ArmParams


class States(NamedTuple):
    """Seeded random states of a 3-joint arm: q [rad], v, w [rad/s], tau [N·m], each (B, 3)."""

    q: np.ndarray
    v: np.ndarray
    w: np.ndarray
    tau: np.ndarray


@pytest.fixture(scope="session", params=sorted(THESIS_PARAMS))
def thesis_arm(request: pytest.FixtureRequest) -> ThesisArm:
    """Each bundled thesis arm (point masses, rods) with its :class:`ArmParams`."""
    return ThesisArm(load_robot(request.param), THESIS_PARAMS[request.param])


@pytest.fixture(scope="session")
def states() -> States:
    """1000 seeded states: q in [-7, 7] rad (the scenarios reach 7 rad), v, w in [-5, 5] rad/s,
    tau in [-20, 20] N·m."""
    rng = np.random.default_rng(20240611)
    n = 1000
    return States(
        q=rng.uniform(-7.0, 7.0, (n, 3)),
        v=rng.uniform(-5.0, 5.0, (n, 3)),
        w=rng.uniform(-5.0, 5.0, (n, 3)),
        tau=rng.uniform(-20.0, 20.0, (n, 3)),
    )


@pytest.fixture
def workdir(tmp_path, monkeypatch):
    """The working directory of the CLI cases, with their input files under ``in/``
    (``tests/_cases.py``; ``tests/test_input_cli_errors.py`` has its own ``workdir``)."""
    from _cases import ATTRS, SCENARIO
    from _urdfs import put, urdf_with

    files = {
        "scenario.toml": SCENARIO,
        "big.toml": SCENARIO + "# " + "x" * 1_100_000 + "\n",
        "nested.toml": "a = " + "[" * 5000 + "]" * 5000 + "\n",
        "attributes.urdf": urdf_with("").replace('<link name="base"/>',
                                                 f'<link name="base" {ATTRS}/>'),
        "bom.toml": "\ufeff" + SCENARIO,
    }
    for name, text in files.items():
        put(tmp_path / "in" / name, text)
    monkeypatch.chdir(tmp_path)
    return tmp_path


@pytest.fixture(autouse=True)
def _registry_as_it_was():
    """Every test leaves the controller registry as it found it: a plug-in file loaded by one
    test (its class registers itself under its name) must not take that name from the next
    test that loads the same class another way (an entry point, another path)."""
    from arm3dof.controllers import CONTROLLERS

    before = dict(CONTROLLERS)
    yield
    CONTROLLERS.clear()
    CONTROLLERS.update(before)
