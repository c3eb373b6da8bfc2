"""Killed and resumed: ``tune``, ``sweep`` and ``run`` subprocesses are SIGKILLed at seeded
random times; every file left is complete, staging and temp files are hidden, and
``--resume`` finishes with exactly the outputs of an uninterrupted run. A resumed sweep or
tuning run verifies what it finds on disk (damaged chunks are computed again, a damaged or
foreign checkpoint is one line and left untouched).
"""

from __future__ import annotations

import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from _cases import one_error_line, snapshot
from _output_dirs import (
    TUNE_FILES,
    assert_complete_run_dir,
    assert_complete_sweep_dir,
    assert_complete_tune_dir,
)
from arm3dof.cli import main

PY = sys.executable


# -- kill tests ---------------------------------------------------------------------------
def _kill_when(cmd: list[str], cwd: Path, ready, jitter: float, timeout: float = 120) -> \
        int | None:
    """Start ``cmd``; once ``ready()`` is true wait ``jitter`` s and SIGKILL it.

    Returns its return code, or None if it was killed.
    """
    proc = subprocess.Popen(cmd, cwd=cwd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + timeout
    try:
        while not ready():
            if proc.poll() is not None:
                return proc.returncode
            if time.monotonic() > deadline:
                raise AssertionError(f"{cmd} did not get ready in {timeout} s")
            time.sleep(0.005)
        try:
            return proc.wait(timeout=jitter)
        except subprocess.TimeoutExpired:
            proc.send_signal(signal.SIGKILL)
            proc.wait()
            return None
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()


def _kill_after(cmd: list[str], cwd: Path, delay: float) -> int | None:
    """Start ``cmd``, SIGKILL it after ``delay`` s; its return code (None if killed)."""
    return _kill_when(cmd, cwd, lambda: True, delay)


def _iteration(ckpt: Path) -> int:
    """The iteration recorded in a checkpoint (0 if there is none yet)."""
    try:
        with np.load(ckpt) as ck:
            return int(ck["iteration"])
    except (FileNotFoundError, OSError, ValueError, KeyError):
        return 0


def test_killed_tune_leaves_complete_files_and_resumes(tmp_path):
    """SIGKILL at seeded random points (during start-up, in the middle of the iterations,
    while the final outputs are written): every file left is complete, and ``--resume``
    ends with the gains, history and metrics of an uninterrupted run, byte for byte."""
    iters = 30
    args = ["tune", "stsmc", "--swarm", "10", "--iters", str(iters), "--backend", "numpy",
            "--plots"]
    base = [PY, "-m", "arm3dof", *args]
    ref = subprocess.run([*base, "--out", "ref"], cwd=tmp_path, capture_output=True,
                         timeout=300)
    assert ref.returncode == 0, ref.stderr
    rng = random.Random(20240611)
    out = tmp_path / "killed"
    ckpt = out / "checkpoint.npz"
    # kill points: a time after start; after iteration k (+ up to one iteration's time);
    # after the last iteration (+ up to the time the outputs take)
    points = [(lambda: True, rng.uniform(0.2, 1.5)),
              *[((lambda k=k: _iteration(ckpt) >= k), rng.uniform(0.0, 0.15))
                for k in sorted(rng.sample(range(2, iters), 3))],
              (lambda: _iteration(ckpt) >= iters, rng.uniform(0.0, 1.0))]
    kills = 0
    for ready, jitter in points:
        if ckpt.exists():
            cmd = [*base, "--resume", str(out)]
        else:  # killed before the first checkpoint: nothing there to resume, or lose
            assert not [p for p in out.glob("*") if not p.name.startswith(".")]
            cmd = [*base, "--out", str(out)]
        code = _kill_when(cmd, tmp_path, ready, jitter)
        kills += code is None
        assert code in (None, 0)
        if out.exists():
            assert_complete_tune_dir(out)
    assert kills >= 3
    cmd = [*base, "--resume", str(out)] if ckpt.exists() else \
        [*base, "--out", str(out), "--force"]
    done = subprocess.run(cmd, cwd=tmp_path, capture_output=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert_complete_tune_dir(out)
    assert {p.name for p in out.iterdir() if not p.name.startswith(".")} == TUNE_FILES
    for f in ("gains.toml", "history.csv", "metrics.json"):
        assert (out / f).read_bytes() == (tmp_path / "ref" / f).read_bytes(), f


def test_killed_sweep_leaves_complete_chunks_and_resumes(tmp_path):
    """SIGKILL a sweep at seeded random points (between and inside chunks, while the
    results are assembled); ``--resume`` then gives the bytes of an uninterrupted sweep."""
    chunk, samples = 16, 256
    base = [PY, "-m", "arm3dof", "sweep", "step", "--samples", str(samples), "--chunk",
            str(chunk), "--duration", "2"]
    ref = subprocess.run([*base, "--out", "ref"], cwd=tmp_path, capture_output=True,
                         timeout=300)
    assert ref.returncode == 0, ref.stderr
    out = tmp_path / "killed"
    n_chunks = samples // chunk

    def done() -> int:
        d = out / "chunks"
        return len([c for c in d.glob("chunk-*.csv")]) if d.exists() else 0

    rng = random.Random(99)
    points = [(lambda: True, rng.uniform(0.2, 1.2)),
              *[((lambda k=k: done() >= k), rng.uniform(0.0, 0.1))
                for k in sorted(rng.sample(range(1, n_chunks), 3))],
              (lambda: done() >= n_chunks, rng.uniform(0.0, 0.4))]
    kills = 0
    for ready, jitter in points:
        cmd = [*base, "--resume", str(out)] if (out / "sweep.json").exists() else \
            [*base, "--out", str(out), "--force"]
        code = _kill_when(cmd, tmp_path, ready, jitter)
        kills += code is None
        assert code in (None, 0)
        if out.exists():
            assert_complete_sweep_dir(out, chunk)
    assert kills >= 3
    cmd = [*base, "--resume", str(out)] if (out / "sweep.json").exists() else \
        [*base, "--out", str(out), "--force"]
    fin = subprocess.run(cmd, cwd=tmp_path, capture_output=True, timeout=300)
    assert fin.returncode == 0, fin.stderr
    assert_complete_sweep_dir(out, chunk)
    for f in ("samples.csv", "summary.json"):
        assert (out / f).read_bytes() == (tmp_path / "ref" / f).read_bytes(), f


def test_killed_run_leaves_nothing_or_a_complete_run(tmp_path):
    """SIGKILL ``run`` at seeded random times: ``runs/`` holds only complete run
    directories (staging directories are hidden, '.'-prefixed)."""
    rng = random.Random(7)
    completed = 0
    for _ in range(4):
        code = _kill_after([PY, "-m", "arm3dof", "run", "step", "--duration", "2"], tmp_path,
                           rng.uniform(0.3, 2.5))
        completed += code == 0
        runs = tmp_path / "runs"
        if runs.exists():
            for p in runs.iterdir():
                if p.name.startswith("."):
                    continue  # an interrupted staging directory
                assert_complete_run_dir(p, rows=201)
    done = subprocess.run([PY, "-m", "arm3dof", "run", "step", "--duration", "2"],
                          cwd=tmp_path, capture_output=True, timeout=120)
    assert done.returncode == 0, done.stderr
    visible = [p for p in (tmp_path / "runs").iterdir() if not p.name.startswith(".")]
    # a run killed after its directory was committed (while the process exits) leaves a
    # complete one too: every run that finished is there, and nothing incomplete is
    assert completed + 1 <= len(visible) <= 4 + 1
    for p in visible:
        assert_complete_run_dir(p, rows=201)


_KILL_IN_COMMIT = """
import os, pathlib, sys
calls = [0]
original = pathlib.Path.replace
def replace(self, target):
    result = original(self, target)
    calls[0] += 1
    if calls[0] == 2:  # _Staging.commit moves file by file: die after the second one
        os._exit(9)
    return result
pathlib.Path.replace = replace
from arm3dof.cli import main
sys.exit(main(sys.argv[1:]))
"""


def test_killed_forced_rerun_is_old_or_new(tmp_path):
    run = [PY, "-c", _KILL_IN_COMMIT, "run", "disturbance", "--duration", "1", "--out", "o"]
    first = subprocess.run([*run, "--seed", "1"], cwd=tmp_path, capture_output=True)
    assert first.returncode == 0, first.stderr  # a fresh --out: one rename, no kill
    old = snapshot(tmp_path / "o")
    second = subprocess.run([*run, "--seed", "2", "--force"], cwd=tmp_path,
                            capture_output=True)
    assert second.returncode == 9
    now = snapshot(tmp_path / "o")
    assert now == old or now["metrics.json"] != old["metrics.json"] and all(
        now[k] != old[k] for k in ("trajectory.csv", "manifest.json"))


# -- a resume verifies what it finds ---------------------------------------------------------
def test_resume_with_another_configuration(tmp_path, monkeypatch, capfd):
    """A checkpoint of another configuration is refused, and the checkpoint is untouched."""
    monkeypatch.chdir(tmp_path)
    assert main(["tune", "stsmc", "--backend", "numpy", "--swarm", "2", "--iters", "1",
                 "--duration", "0.1", "--out", "t"]) == 0
    capfd.readouterr()
    before = snapshot(tmp_path)
    code = main(["tune", "stsmc", "--backend", "numpy", "--swarm", "3", "--iters", "1",
                 "--duration", "0.1", "--resume", "t"])
    err = capfd.readouterr().err
    assert code == 3
    assert "Traceback" not in err
    assert err.strip().splitlines()[-1].endswith("belongs to a different tuning configuration")
    assert snapshot(tmp_path) == before


def test_resume_with_another_configuration_is_one_line(tmp_path, monkeypatch, capfd):
    monkeypatch.chdir(tmp_path)
    assert main(["tune", "stsmc", "--backend", "numpy", "--swarm", "2", "--iters", "1",
                 "--duration", "0.1", "--out", "t"]) == 0
    capfd.readouterr()
    main(["tune", "stsmc", "--backend", "numpy", "--swarm", "3", "--iters", "1",
          "--duration", "0.1", "--resume", "t"])
    assert len(capfd.readouterr().err.strip().splitlines()) == 1


SWEEP = "sweep step --samples 12 --chunk 4 --duration 0.3 --controllers smc,stsmc"


@pytest.mark.parametrize("damage", ["truncate", "garbage", "flip", "unnamed", "remove-row"])
def test_a_damaged_chunk_is_recomputed_on_resume(damage, tmp_path, monkeypatch, capfd,
                                                 caplog):
    """A corrupt chunk used to be skipped on --resume: exit 0, the summary said 1,500
    samples, samples.csv had 1,450. Every chunk is verified (the checksum in its name, its
    rows); a bad one is computed again, and the files equal an undamaged sweep's."""
    import json

    monkeypatch.chdir(tmp_path)
    assert main([*SWEEP.split(), "--out", "ref"]) == 0
    assert main([*SWEEP.split(), "--out", "sw"]) == 0
    capfd.readouterr()
    chunk = sorted((tmp_path / "sw" / "chunks").iterdir())[1]
    data = chunk.read_bytes()
    if damage == "truncate":
        chunk.write_bytes(data[: len(data) // 2])
    elif damage == "garbage":
        chunk.write_bytes(b"garbage\n")
    elif damage == "flip":
        chunk.write_bytes(data[:40] + bytes([data[40] ^ 1]) + data[41:])
    elif damage == "unnamed":
        chunk.rename(chunk.with_name("chunk-00001.csv"))
    else:
        lines = data.splitlines(keepends=True)
        chunk.write_bytes(b"".join(lines[:-1]))
    (tmp_path / "sw" / "samples.csv").unlink()
    with caplog.at_level("WARNING"):
        assert main([*SWEEP.split(), "--resume", "sw"]) == 0
    assert "is not a chunk this sweep wrote" in caplog.text
    assert "computed again" in caplog.text
    for name in ("samples.csv", "summary.json"):
        assert (tmp_path / "sw" / name).read_bytes() == (tmp_path / "ref" / name).read_bytes()
    rows = (tmp_path / "sw" / "samples.csv").read_text().splitlines()
    assert len(rows) == 1 + 12 * 2
    assert json.loads((tmp_path / "sw" / "summary.json").read_text())["samples"] == 12


TUNE = "tune stsmc --backend numpy --swarm 3 --iters 2 --duration 0.2"


@pytest.mark.parametrize("damage", ["truncate", "garbage", "flip", "empty", "old-format",
                                    "shape"])
def test_a_damaged_checkpoint_is_one_line(damage, tmp_path, monkeypatch, capfd):
    """A truncated or garbage checkpoint.npz was a traceback; a flipped bit went unnoticed.
    Now the arrays carry a checksum and their shapes are checked: one line, untouched."""
    import io
    import zipfile

    monkeypatch.chdir(tmp_path)
    assert main([*TUNE.split(), "--out", "t"]) == 0
    capfd.readouterr()
    ckpt = tmp_path / "t" / "checkpoint.npz"
    data = ckpt.read_bytes()
    if damage == "truncate":
        ckpt.write_bytes(data[: len(data) // 2])
    elif damage == "garbage":
        ckpt.write_bytes(b"PK\x03\x04 not a zip at all")
    elif damage == "empty":
        ckpt.write_bytes(b"")
    else:
        with np.load(io.BytesIO(data)) as ck:
            arrays = {k: np.array(ck[k]) for k in ck.files}
        if damage == "flip":
            arrays["pbest_cost"][0] = np.nextafter(arrays["pbest_cost"][0], np.inf)
        elif damage == "old-format":
            del arrays["checksum"]
        else:  # consistent checksum, wrong shape: a checkpoint of another swarm size
            from arm3dof.studies.pso import _arrays_checksum

            arrays["position"] = arrays["position"][:2]
            arrays["checksum"] = np.asarray(_arrays_checksum(arrays))
        buf = io.BytesIO()
        np.savez(buf, **arrays)
        ckpt.write_bytes(buf.getvalue())
        assert zipfile.is_zipfile(ckpt)
    before = snapshot(tmp_path)
    assert main([*TUNE.replace("--iters 2", "--iters 3").split(), "--resume", "t"]) == 3
    line = one_error_line(capfd)
    assert line.startswith("arm3dof: error: --resume t: checkpoint.npz ")
    assert {"truncate": "is not readable", "garbage": "is not readable",
            "empty": "is not readable", "flip": "is damaged (its checksum does not match)",
            "old-format": "lacks checksum", "shape": "does not fit this run"}[damage] in line
    assert snapshot(tmp_path) == before
