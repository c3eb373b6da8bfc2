"""A sweep writes each chunk's file on a thread beside the next chunk's simulation: the files
are those of a sweep written in line, and a failed write stops the sweep with its error
while the chunks written before it stay (a resume finishes the sweep)."""

from __future__ import annotations

import pytest

from arm3dof import load_scenario
from arm3dof.exceptions import OutputError
from arm3dof.robots import load_robot
from arm3dof.studies.sweep import files, run, run_sweep


@pytest.fixture(scope="module")
def setup():
    return load_robot("arm3dof"), load_scenario("step").with_options(duration=0.3)


def _chunks(out):
    return {p.name: p.read_bytes() for p in (out / "chunks").iterdir()}


def test_the_files_are_those_written_in_line(setup, tmp_path, monkeypatch):
    robot, sc = setup
    threaded = run_sweep(robot, sc, ["pid", "smc"], 7, 5, tmp_path / "a", chunk_size=2)

    def in_line(out, chunk, path, data):  # the writer's job done at once, on this thread
        return files._store_chunk(out, chunk, path, data)

    class NoThread:
        def __init__(self, _workers):
            pass

        def __enter__(self):
            return self

        def __exit__(self, *exc):
            return False

        def submit(self, fn, *args):
            import concurrent.futures

            f: concurrent.futures.Future = concurrent.futures.Future()
            f.set_result(fn(*args))
            return f

    monkeypatch.setattr(run, "_store_chunk", in_line)
    monkeypatch.setattr(run.concurrent.futures, "ThreadPoolExecutor", NoThread)
    serial = run_sweep(robot, sc, ["pid", "smc"], 7, 5, tmp_path / "b", chunk_size=2)
    assert _chunks(threaded.out_dir) == _chunks(serial.out_dir)
    for name in ("samples.csv", "summary.json"):
        assert (tmp_path / "a" / name).read_bytes() == (tmp_path / "b" / name).read_bytes()


def test_a_failed_write_stops_the_sweep_and_keeps_the_chunks_before(setup, tmp_path,
                                                                     monkeypatch):
    robot, sc = setup
    out = tmp_path / "full"
    real = files._store_chunk

    def disk_full_at_chunk_1(o, chunk, path, data):
        if chunk == 1:
            raise OutputError(f"cannot write {path}: No space left on device")
        return real(o, chunk, path, data)

    monkeypatch.setattr(run, "_store_chunk", disk_full_at_chunk_1)
    with pytest.raises(OutputError, match="No space left"):
        run_sweep(robot, sc, ["pid"], 8, 5, out, chunk_size=2)
    names = sorted(_chunks(out))
    assert names and names[0].startswith("chunk-00000")
    assert not any(n.startswith("chunk-00001") for n in names)
    assert not (out / "samples.csv").exists()
    monkeypatch.setattr(run, "_store_chunk", real)
    done = run_sweep(robot, sc, ["pid"], 8, 5, out, chunk_size=2, resume=True)
    assert done.computed == 4 - len(names)
    assert (out / "samples.csv").exists()
