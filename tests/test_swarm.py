"""The swarm's PSO step is pyswarms 1.3's GlobalBestPSO, bit for bit, on a generator of its
own: pyswarms' public backend operators, fed the same draws, give the same arrays; tuning
never imports pyswarms, touches NumPy's global RNG or the root logger."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from arm3dof.studies.pso import PSO_OPTIONS
from arm3dof.studies.swarm import initial_swarm, restored_swarm


@pytest.fixture
def pyswarms_backend(tmp_path, monkeypatch):
    """pyswarms' operators, imported with logging kept as it is (its Reporter reconfigures
    the root logger and writes report.log in the working directory: here a temporary one)."""
    import logging.config

    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(logging.config, "dictConfig", lambda *a, **k: None)
    pytest.importorskip("pyswarms")
    from pyswarms.backend import operators
    from pyswarms.backend.handlers import BoundaryHandler, VelocityHandler
    from pyswarms.backend.swarms import Swarm
    from pyswarms.backend.topology import Star

    return operators, BoundaryHandler, VelocityHandler, Swarm, Star


def _costs(rng: np.random.Generator, p: int, it: int) -> np.ndarray:
    """Costs with ties, infinities (diverged) and NaN, different at each iteration."""
    c = rng.choice([0.5, 1.0, 2.0, 3.0, np.inf], size=p) + rng.random(p) * (it % 2)
    c[it % p] = np.nan
    return c


@pytest.mark.parametrize("seed", [0, 7])
def test_each_step_equals_pyswarms_operators(pyswarms_backend, seed):
    operators, BoundaryHandler, VelocityHandler, PsSwarm, Star = pyswarms_backend
    lower, upper = np.array([0.1, 1.0, -2.0, 5.0]), np.array([2.0, 9.0, 2.0, 5.0])
    p = 9
    ours = initial_swarm(seed, p, lower, upper)
    theirs = PsSwarm(position=ours.position.copy(), velocity=ours.velocity.copy(),
                     options=dict(PSO_OPTIONS))
    theirs.pbest_cost = np.full(p, np.inf)
    theirs.best_cost = np.inf
    top, bh, vh = Star(), BoundaryHandler("nearest"), VelocityHandler("unmodified")
    costs = np.random.default_rng(seed + 100)
    saved = np.random.get_state()  # noqa: NPY002 - pyswarms' operators draw from it
    try:
        for it in range(12):
            cost = _costs(costs, p, it)
            np.random.set_state(ours.rng.get_state())  # noqa: NPY002 - the same draws
            ours.step(cost, lower, upper, dict(PSO_OPTIONS))
            theirs.current_cost = cost
            theirs.pbest_pos, theirs.pbest_cost = operators.compute_pbest(theirs)
            theirs.best_pos, theirs.best_cost = top.compute_gbest(theirs)
            if np.size(theirs.best_pos) == 0:
                theirs.best_pos = theirs.pbest_pos[int(np.argmin(theirs.pbest_cost))].copy()
            theirs.velocity = top.compute_velocity(theirs, None, vh, (lower, upper))
            theirs.position = top.compute_position(theirs, (lower, upper), bh)
            for name in ("position", "velocity", "pbest_pos", "pbest_cost", "best_pos"):
                np.testing.assert_array_equal(getattr(ours, name), getattr(theirs, name),
                                              err_msg=f"{name} at iteration {it}")
            assert ours.best_cost == theirs.best_cost
            assert np.all((ours.position >= lower) & (ours.position <= upper))
            # the swarm's generator advanced exactly as the global one did
            assert ours.rng.get_state()[2] == np.random.get_state()[2]  # noqa: NPY002
    finally:
        np.random.set_state(saved)  # noqa: NPY002


def test_initial_swarm_is_what_pyswarms_built(pyswarms_backend):
    """GlobalBestPSO drew its velocity twice (``reset`` in both constructors): the swarm's
    initial velocity is the second draw of RandomState(seed), its positions the seed's
    PCG64 uniform box."""
    _, _, _, _, _ = pyswarms_backend
    import pyswarms as ps

    lower, upper = np.array([0.0, 1.0, 2.0]), np.array([1.0, 3.0, 8.0])
    ours = initial_swarm(3, 5, lower, upper)
    saved = np.random.get_state()  # noqa: NPY002
    try:
        np.random.seed(3)  # noqa: NPY002 - what the old code swapped in
        opt = ps.single.GlobalBestPSO(n_particles=5, dimensions=3, options=dict(PSO_OPTIONS),
                                      bounds=(lower, upper), bh_strategy="nearest",
                                      init_pos=ours.position.copy())
        opt.rep.logger.disabled = True
        np.testing.assert_array_equal(opt.swarm.velocity, ours.velocity)
        assert np.random.get_state()[2] == ours.rng.get_state()[2]  # noqa: NPY002
    finally:
        np.random.set_state(saved)  # noqa: NPY002
    gen = np.random.Generator(np.random.PCG64(3))
    np.testing.assert_array_equal(ours.position, lower + (upper - lower) * gen.random((5, 3)))


def test_a_restored_swarm_continues_the_same_stream():
    lower, upper = np.zeros(3), np.ones(3)
    a = initial_swarm(1, 4, lower, upper)
    a.step(np.array([1.0, 2.0, 0.5, np.inf]), lower, upper, dict(PSO_OPTIONS))
    _, keys, pos, gauss, cached = a.rng_state()
    b = restored_swarm({"position": a.position, "velocity": a.velocity,
                        "pbest_pos": a.pbest_pos, "pbest_cost": a.pbest_cost,
                        "best_pos": a.best_pos, "best_cost": np.asarray(a.best_cost),
                        "rng_keys": keys, "rng_pos": np.asarray(pos),
                        "rng_gauss": np.asarray(gauss), "rng_cached": np.asarray(cached)})
    cost = np.array([0.2, 3.0, 0.1, 0.4])
    a.step(cost, lower, upper, dict(PSO_OPTIONS))
    b.step(cost, lower, upper, dict(PSO_OPTIONS))
    np.testing.assert_array_equal(a.position, b.position)
    np.testing.assert_array_equal(a.velocity, b.velocity)


def test_all_diverged_swarm_follows_its_first_particle():
    lower, upper = np.zeros(2), np.ones(2)
    s = initial_swarm(0, 3, lower, upper)
    first = s.position[0].copy()
    s.step(np.full(3, np.inf), lower, upper, dict(PSO_OPTIONS))
    assert s.best_cost == np.inf
    np.testing.assert_array_equal(s.best_pos, first)


def test_a_tuning_command_imports_no_pyswarms_nor_scipy(tmp_path):
    """Tuning runs without pyswarms (and so without SciPy, tqdm, yaml), leaves the root
    logger alone and writes no report.log."""
    code = (
        "import logging, sys, numpy as np\n"
        "from arm3dof import load_robot, load_scenario\n"
        "from arm3dof.studies.tuning import plan_tuning, run_tuning\n"
        "root = logging.getLogger(); before = (list(root.handlers), root.level)\n"
        "state = np.random.get_state()\n"
        "plan = plan_tuning(load_robot('arm3dof'), load_scenario('step').with_options("
        "duration=0.2), 'pid', swarm=4, iters=2, backend='numpy')\n"
        "run_tuning(plan, __import__('pathlib').Path('out'))\n"
        "assert (list(root.handlers), root.level) == before\n"
        "after = np.random.get_state()\n"
        "assert after[2] == state[2] and (after[1] == state[1]).all()\n"
        "bad = sorted(m for m in sys.modules if m.split('.')[0] in "
        "('pyswarms', 'scipy', 'tqdm', 'yaml'))\n"
        "print(bad)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True,
                         text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "[]"
    assert not (tmp_path / "report.log").exists()
