"""The figure set drawn by a child process (arm3dof.viz.plots.worker): the same bytes as
drawn here, nothing left running, and the figures drawn here whenever the child fails."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from arm3dof.model.perturbations import Pulse
from arm3dof.viz.plots import write_figure_set
from arm3dof.viz.plots.worker import FigureWorker, start_worker
from test_plots import make_result, three


def _bytes(paths: list[Path]) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in paths}


def _gone(worker: FigureWorker) -> bool:
    return worker._proc.poll() is not None


@pytest.mark.parametrize("case", ["three", "diverged_with_pulses"])
def test_the_child_writes_the_bytes_this_process_writes(tmp_path: Path, case: str):
    runs = three()
    kwargs = {}
    if case == "diverged_with_pulses":
        runs["PID"] = make_result("PID", diverge_at=2.5)
        kwargs = {"disturbance_window": [Pulse(start=1.0, end=1.5, joints=(1,))]}
    worker = FigureWorker.start()
    assert worker is not None
    (tmp_path / "child").mkdir()
    try:
        assert worker.submit(runs, tmp_path / "child", **kwargs)
        child = worker.result()
    finally:
        worker.close()
    assert child is not None and _gone(worker)
    here = write_figure_set(runs, tmp_path / "here", **kwargs)
    assert [p.name for p in child] == [p.name for p in here]
    assert _bytes(child) == _bytes(here)


def test_a_failing_child_answers_none_and_ends(tmp_path: Path):
    worker = FigureWorker.start()
    assert worker is not None
    try:
        assert worker.submit(three(), tmp_path, zoom="closer")  # a ValueError in the child
        assert worker.result() is None
    finally:
        worker.close()
    assert _gone(worker)
    assert not any(tmp_path.iterdir())


def test_a_child_never_makes_the_directory(tmp_path: Path):
    """A directory gone (the run given up) is not made again by the child."""
    worker = FigureWorker.start()
    assert worker is not None
    try:
        assert worker.submit(three(), tmp_path / "gone")
        assert worker.result() is None
    finally:
        worker.close()
    assert not (tmp_path / "gone").exists()


def test_a_child_closed_before_its_job_draws_nothing(tmp_path: Path):
    worker = FigureWorker.start()
    assert worker is not None
    worker.close()
    assert _gone(worker) and worker.result() is None
    assert not worker.submit(three(), tmp_path) or worker.result() is None
    worker.close()
    assert not any(tmp_path.iterdir())


def test_write_run_draws_here_what_a_gone_child_did_not(tmp_path: Path):
    from arm3dof import load_robot, load_scenario, run_experiment
    from arm3dof.studies.experiment import write_run

    exp = run_experiment(load_robot("arm3dof"), load_scenario("step"), ["pid"])
    worker = FigureWorker.start()
    assert worker is not None
    worker._proc.kill()
    worker._proc.wait()
    files = write_run(exp, tmp_path / "run", figures=worker)
    worker.close()
    names = [p.name for p in files]
    assert names[:3] == ["trajectory.csv", "metrics.json", "manifest.json"]
    assert "overview.png" in names and all(p.is_file() for p in files)
    alive = FigureWorker.start()
    assert alive is not None
    drawn = write_run(exp, tmp_path / "child", figures=alive)
    assert _gone(alive)  # it drew the set and ended
    plain = write_run(exp, tmp_path / "plain")
    for got in (files, drawn):
        assert _bytes([p for p in got if p.suffix == ".png"]) == _bytes(
            [p for p in plain if p.suffix == ".png"])


def test_the_run_command_draws_its_figures_in_a_child(tmp_path: Path):
    """The command's own process imports no matplotlib: the child drew the figures (an
    idle second core assumed, whatever the machine running the tests is doing)."""
    code = ("import os, sys\nfrom arm3dof.cli import main\n"
            "import arm3dof.viz.plots.worker as w\n"
            "w._busy_elsewhere = lambda: 0.0\n"
            "os.sched_getaffinity = lambda pid: {0, 1}\n"
            f"rc = main(['run', 'step', '--out', {str(tmp_path / 'r')!r}])\n"
            "print(rc, 'matplotlib' in sys.modules)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout.splitlines()
    assert out[-1] == "0 False"
    assert (tmp_path / "r" / "overview.png").is_file()


@pytest.mark.parametrize(("cores", "busy", "started"), [
    (2, 0.0, True), (2, 1.0, False), (4, 2.0, True), (4, 3.0, False), (1, 0.0, False)])
def test_a_child_is_started_only_where_a_core_is_idle(monkeypatch, cores, busy, started):
    """Beside a busy process on two cores a child's start-up competes with the command (it
    ended ~0.2 s later than drawing in-process): a child only for an idle core."""
    import arm3dof.viz.plots.worker as worker

    monkeypatch.setattr(worker.os, "sched_getaffinity", lambda pid: set(range(cores)))
    monkeypatch.setattr(worker, "_busy_elsewhere", lambda: busy)
    monkeypatch.setattr(worker.FigureWorker, "start", classmethod(lambda cls: _Fake()))
    assert (start_worker() is not None) == started


class _Fake:
    def close(self) -> None:
        pass


def test_the_busy_count_is_a_number_of_cores():
    from arm3dof.viz.plots.worker import _busy_elsewhere

    busy = _busy_elsewhere()
    assert isinstance(busy, float) and busy >= 0.0


def test_the_child_imports_nothing_from_the_current_directory(tmp_path: Path, monkeypatch):
    """A review: ``python -m`` put the current directory first on the child's path, so a
    ``random.py`` there ran in the child (and a copy of arm3dof drew the figures)."""
    marker = tmp_path / "ran"
    (tmp_path / "random.py").write_text(f"open({str(marker)!r}, 'w').close()\n")
    (tmp_path / "out").mkdir()
    monkeypatch.chdir(tmp_path)
    worker = FigureWorker.start()
    assert worker is not None
    try:
        assert worker.submit(three(), tmp_path / "out")
        assert worker.result() is not None
    finally:
        worker.close()
    assert not marker.exists()


def test_the_child_ends_with_its_parent(tmp_path: Path):
    """A parent killed outright (no handler runs) takes its child along (Linux)."""
    if not sys.platform.startswith("linux"):
        pytest.skip("the parent-death signal is Linux's")
    import os
    import signal
    import time

    parent = subprocess.Popen(
        [sys.executable, "-c", "import sys, time\n"
         "from arm3dof.viz.plots.worker import FigureWorker\n"
         "w = FigureWorker.start(); print(w._proc.pid, flush=True); time.sleep(60)"],
        stdout=subprocess.PIPE, text=True)
    try:
        assert parent.stdout is not None
        child = int(parent.stdout.readline())
        time.sleep(0.5)  # the child is past its start
        parent.send_signal(signal.SIGKILL)
        parent.wait()
        for _ in range(100):
            try:
                os.kill(child, 0)
            except ProcessLookupError:
                break
            try:
                with open(f"/proc/{child}/stat") as f:  # a zombie waiting for init: gone too
                    if f.read().split(") ")[1].startswith("Z"):
                        break
            except FileNotFoundError:  # reaped between the two looks
                break
            time.sleep(0.05)
        else:
            pytest.fail(f"the child {child} still runs 5 s after its parent was killed")
    finally:
        parent.kill()
        parent.wait()
