"""Monte-Carlo sweeps: reproducible draws, the executors agree byte for byte, an interrupted
sweep keeps its chunks and resumes to the same files, and the ``arm3dof sweep`` command."""

from __future__ import annotations

import argparse
import csv
import hashlib
import json
import math

import numpy as np
import pytest

from arm3dof import load_gains, load_scenario
from arm3dof.analysis.metrics import run_metrics
from arm3dof.cli.sweep import add_parser as add_sweep_parser
from arm3dof.cli.tables import sweep_table
from arm3dof.controllers import get_controller
from arm3dof.exceptions import ConfigError, UnknownName
from arm3dof.model.dynamics import Dynamics
from arm3dof.model.mismatch import plant_friction, plant_model
from arm3dof.robots import load_robot
from arm3dof.simulate import simulate
from arm3dof.studies.sweep import (
    COLUMNS,
    Distributions,
    draw_sample,
    draw_samples,
    read_samples,
    run_sweep,
)

CONTROLLERS = ["pid", "smc", "stsmc"]


@pytest.fixture(scope="module")
def arm():
    return load_robot("arm3dof")


@pytest.fixture(scope="module")
def short():
    """The disturbance scenario (pulse at 0.2–0.4 s instead of 2–2.5 s, noise) cut to 2 s."""
    from arm3dof.scenarios import scenario_from_dict

    sc = load_scenario("disturbance")
    data = json.loads(json.dumps(sc.data))
    data["duration"] = 2.0
    data["disturbance"]["pulse"] = [{**data["disturbance"]["pulse"][0], "start": 0.2,
                                     "end": 0.4}]
    return scenario_from_dict(data, "disturbance-short")


@pytest.fixture(scope="module")
def reference(arm, short, tmp_path_factory):
    """An uninterrupted in-process sweep: 10 samples in chunks of 3 (the last one partial)."""
    out = tmp_path_factory.mktemp("sweep") / "inprocess"
    summary = run_sweep(arm, short, CONTROLLERS, 10, 11, out, chunk_size=3)
    return summary


def _same(a: float, b: float) -> bool:
    return a == b or (math.isnan(a) and math.isnan(b))


def _bytes(path):
    return path.read_bytes()


# -- the draws ------------------------------------------------------------------------------
def test_sample_depends_on_seed_and_index_only():
    a = draw_samples(3, 0, 20)
    assert draw_samples(3, 7, 20) == a[7:]
    assert [draw_sample(3, i) for i in (19, 4, 11)] == [a[19], a[4], a[11]]
    assert draw_samples(4, 0, 20) != a
    # the i-th child of SeedSequence(seed).spawn, drawn in the documented order
    child = np.random.SeedSequence(3).spawn(6)[5]
    rng = np.random.Generator(np.random.PCG64(child))
    assert a[5].change.payload == rng.uniform(0.0, 2.0)
    assert a[5].change.mass_scale == rng.uniform(0.8, 1.2)


def test_draws_follow_the_documented_distributions():
    dist = Distributions(payload_max=3.0, mass_scale=(0.9, 1.1), friction_scale=(0.25, 4.0))
    s = draw_samples(0, 0, 4000, dist)
    payload = np.array([x.change.payload for x in s])
    mass = np.array([x.change.mass_scale for x in s])
    fr = np.array([x.change.friction_scale for x in s])
    assert payload.min() >= 0 and payload.max() <= 3.0
    assert abs(payload.mean() - 1.5) < 0.05
    assert mass.min() >= 0.9 and mass.max() <= 1.1 and abs(mass.mean() - 1.0) < 0.005
    assert fr.min() >= 0.25 and fr.max() <= 4.0
    assert abs(np.median(np.log(fr))) < 0.06  # log-uniform: symmetric in log about 1
    assert len({x.noise_seed for x in s}) == 4000
    fixed = draw_samples(0, 0, 3, Distributions(payload_max=0.0, mass_scale=(1.0, 1.0),
                                                friction_scale=(2.0, 2.0)))
    assert all(x.change.payload == 0 and x.change.mass_scale == 1.0
               and x.change.friction_scale == 2.0 for x in fixed)


@pytest.mark.parametrize(("kwargs", "words"), [
    ({"payload_max": -1.0}, "payload_max"),
    ({"payload_max": float("nan")}, "payload_max"),
    ({"mass_scale": (1.2, 0.8)}, "mass_scale range"),
    ({"mass_scale": (0.0, 1.0)}, "mass_scale range"),
    ({"friction_scale": (1.0,)}, "friction_scale range"),
])
def test_bad_distributions(kwargs, words):
    with pytest.raises(ConfigError, match=words):
        Distributions(**kwargs)


# -- one sweep: its files and its numbers ---------------------------------------------------
def test_sweep_writes_every_sample_and_a_consistent_summary(reference):
    out = reference.out_dir
    for name in ("samples.csv", "summary.json", "boxplots.png", "sweep.json"):
        assert (out / name).stat().st_size > 0
    names = sorted(p.name for p in (out / "chunks").iterdir())
    assert [n[:11] for n in names] == [f"chunk-{c:05d}" for c in range(4)]
    key = json.loads((out / "sweep.json").read_text())["digest"]
    for name in names:  # each named after the checksum of the sweep's digest and its bytes
        digest = hashlib.sha256(f"{key}\n".encode() + (out / "chunks" / name).read_bytes()
                                ).hexdigest()[:32]
        assert name == f"{name[:11]}-{digest}.csv"
    rows = list(read_samples(out / "samples.csv"))
    assert len(rows) == 10 * 3
    assert [(r["sample"], r["controller"]) for r in rows] == [
        (i, c) for i in range(10) for c in CONTROLLERS]
    with open(out / "samples.csv") as f:
        assert tuple(next(csv.reader(f))) == COLUMNS
    summary = json.loads((out / "summary.json").read_text())
    assert summary["samples"] == 10 and set(summary["controllers"]) == set(CONTROLLERS)
    for name, stats in summary["controllers"].items():
        mine = [r for r in rows if r["controller"] == name]
        failed = sum(r["failed"] for r in mine)
        assert stats["failed"] == failed and stats["failure_rate"] == failed / 10
        assert stats["diverged"] == sum(r["diverged"] for r in mine)
        cost = np.array([r["cost"] for r in mine])
        cost = cost[np.isfinite(cost)]
        assert stats["cost"]["median"] == pytest.approx(float(np.median(cost)), rel=1e-15)
        assert stats["cost"]["min"] == cost.min() and stats["cost"]["max"] == cost.max()
        for r in mine:
            assert r["failed"] == int(r["diverged"] or not r["settled"])
            assert math.isnan(r["settling_time"]) == (not r["settled"])
    assert json.dumps(reference.stats, sort_keys=True) == json.dumps(summary["controllers"],
                                                                    sort_keys=True)
    assert reference.computed == 4 and reference.computed_samples == 10
    assert "PID" in sweep_table(reference.stats)


def test_sweep_rows_are_the_metrics_of_each_sample_simulated_alone(arm, short, reference):
    rows = {(r["sample"], r["controller"]): r for r in read_samples(
        reference.out_dir / "samples.csv")}
    from dataclasses import replace

    for index in (0, 7):
        s = draw_sample(11, index)
        dist = replace(short.disturbance, noise=replace(short.disturbance.noise,
                                                        seed=s.noise_seed))
        for name in CONTROLLERS:
            ctrl = get_controller(name)(Dynamics(arm), load_gains("thesis", name))
            res = simulate(Dynamics(plant_model(arm, s.change)), ctrl, short.reference,
                           np.array(short.q0), duration=short.duration,
                           friction=plant_friction(short.friction, s.change),
                           disturbance=dist, on_divergence="mark", backend="auto")  # as the sweep
            m = run_metrics(res, w={"pid": 0.1}.get(name, 0.05))
            row = rows[(index, name)]
            assert row["payload"] == s.change.payload
            assert _same(row["cost"], m.cost)
            assert _same(row["iae"], sum(m.iae))
            assert row["diverged"] == int(m.diverged)
            settle = [st.settling_time for st in m.step]
            assert _same(row["settling_time"], float("nan") if any(
                math.isnan(x) for x in settle) else max(settle))
            if not m.diverged:
                assert row["overshoot"] == max(st.overshoot for st in m.step)
                assert row["final_error"] == np.abs(res.e[0, -1]).max()


def test_results_do_not_depend_on_the_chunk_size(arm, short, reference, tmp_path):
    other = run_sweep(arm, short, CONTROLLERS, 10, 11, tmp_path / "c5", chunk_size=5)
    assert _bytes(other.files["samples.csv"]) == _bytes(reference.files["samples.csv"])


# -- executors -------------------------------------------------------------------------------
def test_processes_equal_inprocess(arm, short, reference, tmp_path):
    out = run_sweep(arm, short, CONTROLLERS, 10, 11, tmp_path / "p", chunk_size=3,
                    executor="processes", workers=2)
    assert _bytes(out.files["samples.csv"]) == _bytes(reference.files["samples.csv"])
    assert _bytes(out.files["summary.json"]) == _bytes(reference.files["summary.json"])


@pytest.mark.parametrize("processes", [True, False], ids=["worker-processes", "worker-threads"])
def test_dask_local_cluster_equals_inprocess(arm, short, reference, tmp_path, processes):
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=processes,
                                  dashboard_address=None) as cluster:
        out = run_sweep(arm, short, CONTROLLERS, 10, 11, tmp_path / "d", chunk_size=3,
                        executor="dask", dask_address=cluster)
        with distributed.Client(cluster) as client:  # a client passed in stays open
            again = run_sweep(arm, short, CONTROLLERS, 10, 11, tmp_path / "e", chunk_size=3,
                              executor="dask", dask_address=client)
            assert client.status == "running"
    for res in (out, again):
        assert _bytes(res.files["samples.csv"]) == _bytes(reference.files["samples.csv"])
        assert _bytes(res.files["summary.json"]) == _bytes(reference.files["summary.json"])


def test_dask_needs_an_address(arm, short, tmp_path):
    with pytest.raises(ConfigError, match="scheduler address"):
        run_sweep(arm, short, CONTROLLERS, 4, 0, tmp_path / "x", executor="dask")


# -- interruption and resumption -------------------------------------------------------------
def test_interrupted_sweep_keeps_its_chunks_and_resumes_to_the_same_files(
        arm, short, reference, tmp_path):
    out = tmp_path / "interrupted"
    seen = []

    def stop_after_chunk_1(done, total, chunk):
        seen.append(chunk)
        if chunk == 1:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_sweep(arm, short, CONTROLLERS, 10, 11, out, chunk_size=3,
                  progress=stop_after_chunk_1)
    assert seen == [0, 1]
    names = sorted(p.name for p in (out / "chunks").iterdir())
    assert [n[:11] for n in names] == ["chunk-00000", "chunk-00001"]
    assert not (out / "samples.csv").exists()
    for name in names:  # the kept chunks are the finished ones, whole
        assert _bytes(out / "chunks" / name) == _bytes(reference.out_dir / "chunks" / name)

    resumed_progress = []
    res = run_sweep(arm, short, CONTROLLERS, 10, 11, out, chunk_size=3, resume=True,
                    progress=lambda d, t, c: resumed_progress.append((d, t, c)))
    assert resumed_progress == [(3, 4, 2), (4, 4, 3)]
    assert res.computed == 2 and res.computed_samples == 4
    assert _bytes(out / "samples.csv") == _bytes(reference.files["samples.csv"])
    assert _bytes(out / "summary.json") == _bytes(reference.files["summary.json"])
    # resuming a finished sweep only rebuilds the summary
    assert run_sweep(arm, short, CONTROLLERS, 10, 11, out, chunk_size=3,
                     resume=True).computed == 0


def test_resume_refuses_another_configuration(arm, short, reference, tmp_path):
    out = reference.out_dir
    with pytest.raises(ConfigError, match="chunk_size, distributions_doc|chunk_size"):
        run_sweep(arm, short, CONTROLLERS, 10, 11, out, chunk_size=4, resume=True)
    with pytest.raises(ConfigError, match="seed"):
        run_sweep(arm, short, CONTROLLERS, 10, 12, out, chunk_size=3, resume=True)
    with pytest.raises(ConfigError, match="no sweep"):
        run_sweep(arm, short, CONTROLLERS, 10, 11, tmp_path / "none", resume=True)
    with pytest.raises(ConfigError, match="already holds a sweep"):
        run_sweep(arm, short, CONTROLLERS, 10, 11, out, chunk_size=3)


def test_overwrite_replaces_a_sweep(arm, short, tmp_path):
    out = tmp_path / "o"
    run_sweep(arm, short, ["smc"], 4, 0, out, chunk_size=2)
    res = run_sweep(arm, short, ["smc"], 2, 1, out, chunk_size=2, overwrite=True)
    assert len(list((out / "chunks").iterdir())) == 1 and res.samples == 2
    assert len(list(read_samples(out / "samples.csv"))) == 2


@pytest.mark.parametrize(("kwargs", "error", "words"), [
    ({"samples": 0}, ConfigError, "samples must be an integer >= 1"),
    ({"chunk_size": 0}, ConfigError, "chunk_size"),
    ({"seed": -1}, ConfigError, "seed"),
    ({"controllers": ["lqr"]}, UnknownName, "unknown controller 'lqr'"),
    ({"controllers": ["smc", "smc"]}, ConfigError, "repeated"),
    ({"executor": "mpi"}, ConfigError, "executor must be one of"),
    ({"gains": {"smc": {"eta": 1.0}}}, ConfigError, "missing"),
])
def test_bad_arguments(arm, short, tmp_path, kwargs, error, words):
    args = {"controllers": ["smc"], "samples": 4, "seed": 0, **kwargs}
    with pytest.raises(error, match=words):
        run_sweep(arm, short, args.pop("controllers"), args.pop("samples"), args.pop("seed"),
                  tmp_path / "bad", **args)


def test_open_loop_scenario_is_refused(arm, tmp_path):
    with pytest.raises(ConfigError, match="open loop"):
        run_sweep(arm, load_scenario("openloop"), ["smc"], 2, 0, tmp_path / "ol")


# -- the command -----------------------------------------------------------------------------
def _cli(argv):
    parser = argparse.ArgumentParser(prog="arm3dof")
    sub = parser.add_subparsers(dest="command", required=True)
    add_sweep_parser(sub)
    args = parser.parse_args(argv)
    return args.func(args)


def test_sweep_command(tmp_path, capsys):
    out = tmp_path / "cli"
    argv = ["sweep", "step", "--samples", "4", "--chunk", "2", "--duration", "0.5",
            "--controllers", "smc,stsmc", "--seed", "3", "--payload-max", "1"]
    assert _cli([*argv, "--out", str(out)]) == 0
    text = capsys.readouterr()
    assert "SMC" in text.out and "STSMC" in text.out and "PID" not in text.out
    assert "samples/s" in text.err and "2/2 chunks" in text.err
    summary = json.loads((out / "summary.json").read_text())
    assert summary["distributions"]["payload"]["high"] == 1.0
    assert all(r["payload"] <= 1.0 for r in read_samples(out / "samples.csv"))
    assert _cli([*argv, "--resume", str(out)]) == 0  # nothing left to do
    with pytest.raises(ConfigError, match="not empty"):
        _cli([*argv, "--out", str(out)])
    assert _cli([*argv, "--out", str(out), "--force"]) == 0
    with pytest.raises(ConfigError, match="no sweep"):
        _cli([*argv, "--resume", str(tmp_path)])


def test_sweep_command_usage_errors(capsys):
    for bad in (["--controllers", "pid,lqr"], ["--samples", "0"], ["--workers", "2",
                "--dask", "tcp://x:1"], ["--mass-range", "1.2,0.8"]):
        with pytest.raises(SystemExit) as exc:
            _cli(["sweep", "step", *bad])
        assert exc.value.code == 2
    assert "lqr" in capsys.readouterr().err


def test_sweep_command_interrupted(tmp_path, capsys, monkeypatch):
    import arm3dof.studies.sweep as sweep_module

    real = sweep_module.execute_sweep

    def interrupted(*args, progress=None, **kwargs):
        def stop(done, total, chunk):
            progress(done, total, chunk)
            raise KeyboardInterrupt

        return real(*args, progress=stop, **kwargs)

    monkeypatch.setattr(sweep_module, "execute_sweep", interrupted)
    out = tmp_path / "int"
    code = _cli(["sweep", "step", "--samples", "4", "--chunk", "2", "--duration", "0.3",
                 "--controllers", "smc", "--out", str(out)])
    assert code == 130
    err = capsys.readouterr().err
    assert "1 of 2 chunks are kept" in err and f"--resume {out}" in err


def test_resume_takes_every_setting_from_the_directory(tmp_path):
    """`sweep --resume DIR` needs no other option: the stored settings finish the sweep,
    byte-identical to the uninterrupted one."""
    whole, part = tmp_path / "whole", tmp_path / "part"
    argv = ["sweep", "step", "--samples", "6", "--chunk", "2", "--duration", "0.4",
            "--controllers", "smc", "--seed", "5", "--payload-max", "1"]
    assert _cli([*argv, "--out", str(whole)]) == 0
    assert _cli([*argv, "--out", str(part)]) == 0
    next((part / "chunks").glob("chunk-00001-*.csv")).unlink()
    (part / "samples.csv").unlink()
    assert _cli(["sweep", "step", "--resume", str(part)]) == 0
    assert (part / "samples.csv").read_bytes() == (whole / "samples.csv").read_bytes()
