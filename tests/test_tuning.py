"""PSO tuning: the tuner improves on its initial swarm, is reproducible bit for bit, resumes
from a checkpoint exactly, evaluates a swarm as one batch equal to the particles alone, and
leaves NumPy's global RNG, the working directory and the root logger alone."""

from __future__ import annotations

import io
import logging

import numpy as np
import pytest

from arm3dof import load_gains, load_robot, load_scenario
from arm3dof.controllers import get_controller
from arm3dof.controllers.gains import default_gains, gains_toml, tuning_bounds
from arm3dof.exceptions import ConfigError
from arm3dof.native.build import compiler
from arm3dof.studies.pso import (
    Objective,
    TuneConfig,
    TuneResult,
    read_checkpoint,
    tune,
)

W = {"pid": 0.1, "smc": 0.05, "stsmc": 0.05}
THESIS_ARM = load_robot("arm3dof")
# The native closed loop compiles in about a second per arm and law; it is only skipped
# where there is no C compiler.
NATIVE = compiler() is not None
BACKENDS = ["numpy", pytest.param("native", marks=pytest.mark.skipif(
    not NATIVE, reason="no C compiler here"))]


@pytest.fixture(scope="module")
def robot():
    return load_robot("arm3dof")


@pytest.fixture(scope="module")
def short():
    return load_scenario("step").with_options(duration=2.0)


def config(name: str = "stsmc", *, swarm: int = 8, iters: int = 3, seed: int = 1,
           **kw) -> TuneConfig:
    lower, upper = tuning_bounds(name, THESIS_ARM)
    return TuneConfig(controller=name, scenario="step", swarm=swarm, iters=iters, seed=seed,
                      lower=tuple(lower), upper=tuple(upper), w=W[name], **kw)


def objective(robot, scenario, name: str = "stsmc") -> Objective:
    return Objective(robot, scenario, name, W[name])


def same(a: TuneResult, b: TuneResult) -> None:
    np.testing.assert_array_equal(a.vector, b.vector)
    np.testing.assert_array_equal(a.history, b.history)
    np.testing.assert_array_equal(a.mean_cost, b.mean_cost)
    assert a.cost == b.cost and a.gains == b.gains




def interrupt_after(k: int):
    def on_iteration(it: int, best: float) -> None:
        if it == k:
            raise KeyboardInterrupt

    return on_iteration


# -- bounds and configuration -------------------------------------------------------------
def test_default_bounds_are_the_thesis_tables():
    lo, hi = tuning_bounds("stsmc", THESIS_ARM)
    np.testing.assert_array_equal(lo, [0, 0, 0, 0.1, 0.1, 0.1, 0, 0, 0])
    np.testing.assert_array_equal(hi, [25, 25, 25, 50, 50, 50, 20, 20, 20])
    lo, hi = tuning_bounds("smc", THESIS_ARM)
    np.testing.assert_array_equal(lo, [0] * 9)
    np.testing.assert_array_equal(hi, [20, 20, 20, 50, 50, 50, 20, 20, 20])
    lo, hi = tuning_bounds("pid", load_robot("arm3dof-rods"))
    np.testing.assert_array_equal(lo, [0.1, 0.1, 0.1])
    np.testing.assert_array_equal(hi, [30, 20, 20])
    assert {n: get_controller(n).iterations for n in ("stsmc", "smc", "pid")} == {
        "stsmc": 40, "smc": 40, "pid": 20}


@pytest.mark.parametrize("name", ["pid", "smc", "stsmc"])
def test_default_bounds_for_another_arm_bracket_its_default_gains(name):
    """Any other arm: per-joint gains (PID too), searched in [0.2, 5] x the defaults."""
    arm = load_robot("double_pendulum")
    q0 = arm.neutral()
    lo, hi = tuning_bounds(name, arm, q0)
    cls = get_controller(name)
    assert lo.size == hi.size == cls.vector_size(arm.nv, per_joint=True) == 3 * arm.nv
    assert np.all(lo > 0) and np.all(hi > lo)
    np.testing.assert_allclose(hi, 25 * lo, rtol=1e-12)
    g = default_gains(name, arm, q0)
    centre = np.concatenate([g[k] for k in cls.gain_names])
    np.testing.assert_allclose(np.sqrt(lo * hi), centre, rtol=1e-12)


def test_tuning_another_arm_gives_per_joint_gains(robot):
    arm = load_robot("double_pendulum")
    sc = load_scenario("step").for_robot(arm).with_options(duration=1.0)
    lo, hi = tuning_bounds("pid", arm, np.array(sc.q0))
    cfg = TuneConfig("pid", "step", 4, 2, 0, tuple(lo), tuple(hi), 0.1)
    res = tune(Objective(arm, sc, "pid", 0.1), cfg)
    assert res.vector.shape == (6,)
    assert {k: len(v) for k, v in res.gains.items()} == {"kp": 2, "ki": 2, "kd": 2}
    assert np.all((res.vector >= lo) & (res.vector <= hi))
    assert res.history[-1] <= res.history[0]


@pytest.mark.parametrize("kw", [{"swarm": 1}, {"iters": 0}])
def test_config_rejects_tiny_runs(kw):
    with pytest.raises(ConfigError):
        config(**kw)


def test_negative_seed_is_a_config_error():
    with pytest.raises(ConfigError, match="seed"):
        config(seed=-1, iters=1)


def test_config_rejects_bad_bounds():
    with pytest.raises(ConfigError, match="bounds"):
        TuneConfig("pid", "step", 4, 2, 0, (1.0, 0.0, 0.0), (0.0, 1.0, 1.0), 0.1)
    with pytest.raises(ConfigError, match="bounds"):
        TuneConfig("pid", "step", 4, 2, 0, (0.0, 0.0), (1.0, 1.0, 1.0), 0.1)
    with pytest.raises(ConfigError, match="bounds"):
        TuneConfig("pid", "step", 4, 2, 0, (0.0, 0.0, 0.0), (1.0, np.inf, 1.0), 0.1)


def test_digest_ignores_only_the_iteration_count():
    assert config(iters=3).digest() == config(iters=30).digest()
    assert config(seed=1).digest() != config(seed=2).digest()
    assert config(swarm=8).digest() != config(swarm=9).digest()


def test_bounds_must_fit_the_controller(robot, short):
    cfg = config("pid")
    with pytest.raises(ConfigError, match="9 gains"):
        tune(objective(robot, short, "stsmc"), cfg)


# -- the objective ------------------------------------------------------------------------
@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("name", ["pid", "smc", "stsmc"])
def test_swarm_batch_costs_equal_each_particle_alone(robot, short, name, backend):
    """One batched simulation of the swarm == one simulation per particle, bit for bit."""
    lower, upper = tuning_bounds(name, robot)
    x = lower + (upper - lower) * np.random.default_rng(11).random((12, lower.size))
    obj = Objective(robot, short, name, W[name], backend=backend)
    batch = obj(x)
    assert batch.shape == (12,)
    alone = np.array([obj(row[None])[0] for row in x])
    np.testing.assert_array_equal(batch, alone)  # bit-identical, inf for the diverged
    assert np.isfinite(batch).any()
    assert obj.evaluations == 24


def test_objective_gives_diverged_particles_infinite_cost(robot, short):
    g = load_gains("thesis", "pid")
    x = np.array([[g["kp"], g["ki"], g["kd"]], [g["kp"], g["ki"], 2000.0]])
    cost = objective(robot, short, "pid")(x)
    assert np.isfinite(cost[0]) and cost[1] == np.inf


# -- the tuner ----------------------------------------------------------------------------
@pytest.mark.parametrize("name", ["pid", "smc", "stsmc"])
def test_tuner_lowers_the_cost(robot, short, name):
    cfg = config(name)
    obj = objective(robot, short, name)
    res = tune(obj, cfg)
    h = np.asarray(res.history)
    assert res.iterations == len(h) == cfg.iters and res.complete
    assert np.all(np.diff(h) <= 0)  # the global best never gets worse
    assert h[-1] < h[0]
    assert res.cost == h[-1]
    # the mean of the swarm is never below its best
    assert np.all(np.asarray(res.mean_cost) >= h)
    assert res.evaluations == cfg.swarm * cfg.iters
    lo, hi = np.asarray(cfg.lower), np.asarray(cfg.upper)
    assert np.all((res.vector >= lo) & (res.vector <= hi))
    # the reported cost is the cost of the reported gains
    assert objective(robot, short, name)(res.vector[None])[0] == res.cost
    cls = get_controller(name)
    as_dict = {k: v[0].tolist() for k, v in cls.gains_from_vector(res.vector, 3).items()}
    assert res.gains == as_dict


def test_tuner_beats_the_initial_swarm(robot, short, tmp_path):
    """After one iteration the checkpoint holds the initial swarm and its true costs."""
    ckpt = tmp_path / "checkpoint.npz"
    first = tune(objective(robot, short), config(iters=1), checkpoint=ckpt)
    with np.load(ckpt) as ck:
        init_pos, init_cost = np.array(ck["pbest_pos"]), np.array(ck["pbest_cost"])
    assert init_pos.shape == (8, 9)
    np.testing.assert_array_equal(objective(robot, short)(init_pos), init_cost)
    assert first.history == (init_cost.min(),)
    longer = tune(objective(robot, short), config(iters=4))
    assert longer.cost < init_cost.min()


def test_same_seed_same_result_other_seed_differs(robot, short):
    a = tune(objective(robot, short), config(seed=4))
    b = tune(objective(robot, short), config(seed=4))
    same(a, b)
    c = tune(objective(robot, short), config(seed=5))
    assert not np.array_equal(a.vector, c.vector)


@pytest.mark.parametrize("k", [1, 2])
def test_resume_after_interruption_is_bit_identical(robot, short, tmp_path, k):
    cfg = config(iters=4)
    full = tune(objective(robot, short), cfg)
    ckpt = tmp_path / "checkpoint.npz"
    with pytest.raises(KeyboardInterrupt):
        tune(objective(robot, short), cfg, checkpoint=ckpt, on_iteration=interrupt_after(k))
    assert ckpt.exists()
    partial = read_checkpoint(ckpt, objective(robot, short), cfg)
    assert partial.iterations == k and not partial.complete
    np.testing.assert_array_equal(partial.history, full.history[:k])
    seen: list[int] = []
    resumed = tune(objective(robot, short), cfg, checkpoint=ckpt, resume=True,
                   on_iteration=lambda it, best: seen.append(it))
    assert seen == list(range(k + 1, cfg.iters + 1))  # only the missing iterations ran
    assert resumed.evaluations == cfg.swarm * (cfg.iters - k)
    same(resumed, full)


def test_resume_can_extend_a_finished_run(robot, short, tmp_path):
    ckpt = tmp_path / "checkpoint.npz"
    tune(objective(robot, short), config(iters=2), checkpoint=ckpt)
    longer = tune(objective(robot, short), config(iters=4), checkpoint=ckpt, resume=True)
    same(longer, tune(objective(robot, short), config(iters=4)))


def test_resume_needs_a_matching_checkpoint(robot, short, tmp_path):
    ckpt = tmp_path / "checkpoint.npz"
    with pytest.raises(ConfigError, match="nothing to resume"):
        tune(objective(robot, short), config(), checkpoint=ckpt, resume=True)
    with pytest.raises(ConfigError, match="nothing to resume"):
        tune(objective(robot, short), config(), resume=True)
    tune(objective(robot, short), config(iters=1), checkpoint=ckpt)
    with pytest.raises(ConfigError, match="different tuning configuration"):
        tune(objective(robot, short), config(seed=2), checkpoint=ckpt, resume=True)


def test_global_rng_is_untouched_and_does_not_matter(robot, short):
    saved = np.random.get_state()  # noqa: NPY002 - the legacy global RNG is the point
    try:
        np.random.seed(123)  # noqa: NPY002
        before = np.random.get_state()  # noqa: NPY002
        a = tune(objective(robot, short), config(iters=2))
        after = np.random.get_state()  # noqa: NPY002
        assert before[0] == after[0]
        np.testing.assert_array_equal(before[1], after[1])
        assert before[2:] == after[2:]
        np.random.seed(321)  # noqa: NPY002 - another global state, the same tuning
        same(a, tune(objective(robot, short), config(iters=2)))
    finally:
        np.random.set_state(saved)  # noqa: NPY002


def test_no_report_log_in_the_working_directory(robot, short, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    tune(objective(robot, short), config(iters=1))
    assert not (tmp_path / "report.log").exists()
    assert list(tmp_path.iterdir()) == []


def test_root_logger_gains_no_handler_and_keeps_its_level(robot, short):
    root = logging.getLogger()
    before, level = list(root.handlers), root.level
    tune(objective(robot, short), config(iters=1))
    assert all(h in before for h in root.handlers)
    assert root.level == level


def test_root_logger_handlers_are_unchanged(robot, short):
    root = logging.getLogger()
    stream = io.StringIO()
    mine = logging.StreamHandler(stream)
    root.addHandler(mine)
    try:
        before = list(root.handlers)
        tune(objective(robot, short), config(iters=1))
        assert root.handlers == before
        logging.getLogger("arm3dof.test").warning("still here")
        assert "still here" in stream.getvalue()
    finally:
        root.removeHandler(mine)


def test_file_handlers_keep_writing_after_tune(robot, short, tmp_path):
    root, named = logging.getLogger(), logging.getLogger("arm3dof.test.user")
    to_root = logging.FileHandler(tmp_path / "root.log", mode="w")
    to_named = logging.FileHandler(tmp_path / "named.log", mode="w")
    root.addHandler(to_root)
    named.addHandler(to_named)
    named.propagate = False
    try:
        tune(objective(robot, short), config(iters=1))
        root.warning("root after tune")
        named.warning("named after tune")
        for h in (to_root, to_named):
            h.flush()
        assert "root after tune" in (tmp_path / "root.log").read_text()
        assert "named after tune" in (tmp_path / "named.log").read_text()
    finally:
        root.removeHandler(to_root)
        named.removeHandler(to_named)
        named.propagate = True
        to_root.close()
        to_named.close()


def test_tuned_gains_toml_round_trips_through_load_gains(robot, short, tmp_path):
    res = tune(objective(robot, short), config(iters=1))
    path = tmp_path / "gains.toml"
    path.write_text(gains_toml("stsmc", res.gains, "tuned\nby a test"), encoding="utf-8")
    assert path.read_text(encoding="utf-8").startswith("# tuned\n# by a test\n[stsmc]\n")
    assert load_gains(path, "stsmc") == res.gains  # exact: floats written with repr
