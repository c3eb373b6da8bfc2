"""The live viewer listens on loopback only (unless --host widens it, with a warning) and its
server ends with arm3dof: on SIGHUP, SIGTERM, SIGINT, and when arm3dof is killed outright."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import psutil
import pytest

pytestmark = pytest.mark.skipif(sys.platform != "linux", reason="signals and sockets of Linux")


def _start(tmp_path: Path, *extra: str) -> subprocess.Popen[str]:
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    return subprocess.Popen(
        [sys.executable, "-m", "arm3dof", "run", "step", "--duration", "0.5", "--viz", "live",
         "--out", str(tmp_path / "run"), *extra],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))


def _server_of(proc: subprocess.Popen[str], timeout: float = 120.0) -> tuple[psutil.Process,
                                                                            str]:
    """The server process and the line arm3dof printed with its URL."""
    assert proc.stdout is not None
    end = time.monotonic() + timeout
    line = ""
    while time.monotonic() < end:
        line = proc.stdout.readline()
        if "live 3-D scene at" in line or (not line and proc.poll() is not None):
            break
    assert "live 3-D scene at" in line, (line, proc.stderr.read() if proc.stderr else "")
    kids = [p for p in psutil.Process(proc.pid).children(recursive=True)
            if "arm3dof.viz.scene.bridge" in " ".join(p.cmdline())]
    assert len(kids) == 1
    return kids[0], line


def _listening(p: psutil.Process) -> set[str]:
    return {c.laddr.ip for c in p.net_connections(kind="inet")
            if c.status == psutil.CONN_LISTEN}


def _gone(p: psutil.Process, timeout: float = 10.0) -> bool:
    try:
        p.wait(timeout=timeout)
    except psutil.TimeoutExpired:
        return False
    return True


@pytest.mark.parametrize("sig", [signal.SIGHUP, signal.SIGTERM, signal.SIGINT])
def test_loopback_only_and_the_server_ends_with_arm3dof(tmp_path: Path, sig: int):
    proc = _start(tmp_path)
    try:
        server, line = _server_of(proc)
        addrs = _listening(server)
        assert addrs and addrs <= {"127.0.0.1"}, addrs  # no 0.0.0.0, no [::]
        assert "http://127.0.0.1:" in line
        proc.send_signal(sig)
        out, err = proc.communicate(timeout=30)
        assert "live scene stopped" in out and "Traceback" not in err
        assert _gone(server)
    finally:
        proc.kill()
        proc.wait()


def test_killed_arm3dof_takes_its_server_along(tmp_path: Path):
    proc = _start(tmp_path)
    try:
        server, _ = _server_of(proc)
        proc.kill()  # no handler runs: the server notices its pipe from arm3dof close
        proc.wait()
        assert _gone(server)
    finally:
        proc.kill()
        proc.wait()


def test_host_widens_it_with_a_warning(tmp_path: Path):
    proc = _start(tmp_path, "--host", "0.0.0.0")
    try:
        server, _ = _server_of(proc)
        assert "0.0.0.0" in _listening(server)
        proc.send_signal(signal.SIGTERM)
        _, err = proc.communicate(timeout=30)
        assert "arm3dof: warning: the live viewer listens on 0.0.0.0" in err
        assert _gone(server)
    finally:
        proc.kill()
        proc.wait()
