"""Ctrl-C: exit 130 and one line saying what is kept, never a traceback — while the
command starts (``from arm3dof.cli import main``), during ``tune`` (the best gains so far
and a resumable checkpoint), and to a sweep's whole process group (its workers too).

Known bugs outside ``robot.py`` are ``xfail(strict=True)`` with the fix in the reason.
"""

from __future__ import annotations

import signal
import subprocess
import sys
import time

import pytest

from _output_dirs import assert_complete_tune_dir

PY = sys.executable


_INTERRUPT_AT_IMPORT = """
import os, signal, sys
class Interrupt:
    def find_spec(self, name, path=None, target=None):
        if name == "pinocchio":
            os.kill(os.getpid(), signal.SIGINT)
        return None
sys.meta_path.insert(0, Interrupt())
sys.argv = ["arm3dof", "run", "step"]
from arm3dof.cli import main  # what the console script does
sys.exit(main())
"""


def test_ctrl_c_while_importing(tmp_path):
    """Ctrl-C while the command's libraries load (``arm3dof`` imports them inside ``main``,
    not at ``from arm3dof.cli import main``): the one ``interrupted`` line, exit 130."""
    proc = subprocess.run([PY, "-c", _INTERRUPT_AT_IMPORT], cwd=tmp_path,
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 130
    assert "Traceback" not in proc.stderr
    assert proc.stderr.strip().splitlines() == ["arm3dof: interrupted"]


def terminal_sigint() -> None:
    """A child's SIGINT as a terminal's Ctrl-C finds it: default and unblocked, whatever
    this test process inherited or left (a full run once started the child with SIGINT
    ignored, and the signal never arrived)."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})


def test_ctrl_c_during_tune_keeps_best_gains(tmp_path):
    """SIGINT: exit 130, best-so-far gains.toml, a resumable checkpoint."""
    cmd = [PY, "-m", "arm3dof", "tune", "stsmc", "--swarm", "10", "--iters", "300",
           "--backend", "numpy", "--out", "t"]  # minutes unless interrupted
    proc = subprocess.Popen(cmd, cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, preexec_fn=terminal_sigint)
    deadline = time.monotonic() + 60
    while not (tmp_path / "t" / "checkpoint.npz").exists() and time.monotonic() < deadline:
        time.sleep(0.02)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    if proc.returncode == 0:  # finished before the signal arrived
        pytest.skip("the tuning run finished before SIGINT")
    assert proc.returncode == 130, err
    assert "Traceback" not in err
    assert err.strip().splitlines()[-1].startswith("arm3dof: interrupted; best gains so far")
    assert_complete_tune_dir(tmp_path / "t")
    assert "interrupted after" in (tmp_path / "t" / "gains.toml").read_text()


@pytest.mark.parametrize("when", ["workers starting", "chunks running"])
def test_ctrl_c_to_a_sweep_process_group(when, tmp_path):
    """Ctrl-C in a terminal signals the whole process group: every worker used to print a
    KeyboardInterrupt traceback. The workers ignore SIGINT (from their very start); the
    parent stops them and says once what is kept."""
    import os
    import signal
    import time

    # long enough (64 chunks of 10-s runs) that the signal lands while it works, even on
    # the native loop on a busy machine
    cmd = [PY, "-m", "arm3dof", "sweep", "step", "--samples", "256", "--chunk", "4",
           "--workers", "2", "--duration", "10", "--out", "sw"]

    proc = subprocess.Popen(cmd, cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, start_new_session=True, preexec_fn=terminal_sigint)
    chunks = tmp_path / "sw" / "chunks"
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and proc.poll() is None:
        if when == "workers starting" and (tmp_path / "sw" / "sweep.json").exists():
            time.sleep(0.3)  # the workers are being spawned and import arm3dof
            break
        if when == "chunks running" and chunks.is_dir() and any(chunks.iterdir()):
            break
        time.sleep(0.01)
    os.killpg(proc.pid, signal.SIGINT)
    out, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert "Traceback" not in err and "KeyboardInterrupt" not in err, err
    assert err.strip().splitlines()[-1].startswith("arm3dof: interrupted; ")
    gone = time.monotonic() + 30  # no worker left behind in the group (once reaped)
    while time.monotonic() < gone:
        try:
            os.killpg(proc.pid, 0)
        except ProcessLookupError:
            break
        time.sleep(0.2)
    else:
        raise AssertionError("processes of the sweep are still running")


@pytest.mark.parametrize("sig", ["SIGTERM", "SIGHUP"])
def test_a_terminated_run_ends_as_an_interrupted_one(tmp_path, sig):
    """SIGTERM and SIGHUP end a command as Ctrl-C does (a review left `.D.lock` and a
    staging directory after `kill`): exit 128 + the signal, nothing left behind."""
    num = getattr(signal, sig)
    argv = ["run", "step", "--backend", "numpy", "--substeps", "8", "--duration", "60",
            "--out", "D"]
    proc = subprocess.Popen([sys.executable, "-m", "arm3dof", *argv], cwd=tmp_path,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    time.sleep(2.0)
    proc.send_signal(num)
    _, err = proc.communicate(timeout=60)
    if proc.returncode == 0:
        pytest.skip("the run ended before the signal")
    assert proc.returncode == 128 + num, err
    assert f"arm3dof: terminated ({sig})" in err and "Traceback" not in err
    assert list(tmp_path.iterdir()) == []
