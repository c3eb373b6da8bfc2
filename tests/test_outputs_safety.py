"""Outputs are never overwritten or lost: an output never replaces a link, device, FIFO,
``.``, ``..`` or an ancestor of the working directory, ``--force`` replaces only what
arm3dof wrote, a second writer to the same ``--out`` is refused, and a full disk, a
read-only directory or a tuning run that fails leave one line and no half-written or empty
output directory.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from _cases import one_error_line, snapshot
from _urdfs import put
from arm3dof.cli import main
from arm3dof.exceptions import ConfigError

PY = sys.executable


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into a read-only directory")
def test_out_in_read_only_directory(tmp_path, monkeypatch, capfd):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "ro").mkdir(mode=0o555)
    assert main(["run", "step", "--duration", "0.1", "--out", "ro/out"]) == 3


def _special(root: Path, kind: str) -> Path:
    import os

    p = root / kind
    if kind == "fifo":
        os.mkfifo(p)
    elif kind == "link-to-dir":
        (root / "somedir").mkdir()
        (root / "somedir" / "keep.txt").write_text("keep")
        p.symlink_to(root / "somedir")
    elif kind == "link-to-file":
        put(root / "target.txt", "keep")
        p.symlink_to(root / "target.txt")
    elif kind == "dangling":
        p.symlink_to(root / "nowhere")
    elif kind == "device":
        if os.geteuid() != 0:
            pytest.skip("making a device node needs root")
        os.mknod(p, 0o600 | 0o020000, os.makedev(1, 3))  # a private /dev/null
    return p


@pytest.mark.parametrize("kind", ["fifo", "link-to-dir", "link-to-file", "dangling", "device"])
def test_report_out_never_replaces_a_special_file(kind, tmp_path, monkeypatch, capfd):
    """``report --out /dev/null`` replaced the device (as root) by a regular file; a FIFO
    or a link likewise. Refused, untouched."""
    import os

    monkeypatch.chdir(tmp_path)
    assert main(["run", "step", "--duration", "0.1", "--out", "run"]) == 0
    capfd.readouterr()
    target = _special(tmp_path, kind)
    before = os.lstat(target)
    assert main(["report", "run", "--out", kind]) == 3
    line = one_error_line(capfd)
    assert "an output only ever replaces a regular file" in line
    after = os.lstat(target)
    assert (after.st_mode, after.st_ino) == (before.st_mode, before.st_ino)


@pytest.mark.parametrize(("make", "out", "expect"), [
    ("dangling", "dangling", "is a symbolic link"),
    ("link-to-dir", "link-to-dir", "is a symbolic link"),
    ("fifo", "fifo", "is a FIFO"),
    (None, ".", "ends in '.' or '..'"),
    (None, "..", "ends in '.' or '..'"),
    (None, "sub/..", "ends in '.' or '..'"),
    (None, "/", "ends in '.' or '..' (or is a root)"),
    ("cwd-parent", "PARENT", "is the working directory or one of its parents"),
])
@pytest.mark.parametrize("command", ["run step --duration 0.1", "sweep step --samples 2 "
                                     "--chunk 2 --duration 0.1",
                                     "tune stsmc --backend numpy --swarm 2 --iters 1 "
                                     "--duration 0.1"])
def test_out_that_may_not_be_written(make, out, expect, command, tmp_path, monkeypatch,
                                     capfd):
    """--out LINK (dangling or to a directory), a FIFO, '.', '..' (with --force, '..' used
    to copy the parent into itself until ENAMETOOLONG) or an ancestor of the working
    directory: refused before anything is simulated or created."""
    work = tmp_path / "a" / "b"
    work.mkdir(parents=True)
    monkeypatch.chdir(work)
    if make == "cwd-parent":
        out = str(tmp_path / "a")
    elif make is not None:
        _special(work, make)
    before = snapshot(tmp_path)
    assert main([*command.split(), "--out", out, "--force"]) == 3
    assert expect in one_error_line(capfd)
    assert snapshot(tmp_path) == before


def test_force_replaces_only_what_arm3dof_wrote(tmp_path, monkeypatch, capfd):
    monkeypatch.chdir(tmp_path)
    put(tmp_path / "mine" / "thesis.tex", "my thesis")
    assert main(["run", "step", "--duration", "0.1", "--out", "mine", "--force"]) == 3
    assert "was not written by arm3dof" in one_error_line(capfd)
    assert (tmp_path / "mine" / "thesis.tex").read_text() == "my thesis"


def test_a_second_writer_to_the_same_out_is_refused(tmp_path, monkeypatch, capfd):
    """Two runs started together with the same --out both said "wrote"; the second now
    gets a clear error, before it simulates."""
    from arm3dof.outputs.lock import OutputLock

    monkeypatch.chdir(tmp_path)
    held = OutputLock(tmp_path / "out")
    import multiprocessing

    ctx = multiprocessing.get_context("spawn")
    ready, release = ctx.Event(), ctx.Event()
    holder = ctx.Process(target=_hold_lock, args=(str(tmp_path / "out"), ready, release))
    holder.start()
    try:
        assert ready.wait(60)
        for argv in (["run", "step", "--duration", "0.1", "--out", "out"],
                     ["sweep", "step", "--samples", "2", "--duration", "0.1", "--out", "out"],
                     ["tune", "stsmc", "--backend", "numpy", "--swarm", "2", "--iters", "1",
                      "--duration", "0.1", "--out", "out"]):
            assert main(argv) == 3
            assert "another arm3dof process is writing out" in one_error_line(capfd)
        assert not (tmp_path / "out").exists()
    finally:
        release.set()
        holder.join(60)
    assert not held.held
    assert main(["run", "step", "--duration", "0.1", "--out", "out"]) == 0
    assert not (tmp_path / ".out.lock").exists()  # released and removed


def _hold_lock(out: str, ready, release) -> None:
    from arm3dof.outputs.lock import OutputLock

    with OutputLock(Path(out)):
        ready.set()
        release.wait(60)


def test_two_runs_started_together_one_wins(tmp_path):
    """The race of the issue, for real: two processes, the same --out."""
    cmd = [PY, "-m", "arm3dof", "run", "step", "--duration", "2", "--out", "out"]
    procs = [subprocess.Popen(cmd, cwd=tmp_path, stdout=subprocess.PIPE,
                              stderr=subprocess.PIPE, text=True) for _ in range(2)]
    results = [(p.wait(timeout=180), p.stderr.read()) for p in procs]  # type: ignore[union-attr]
    codes = sorted(code for code, _ in results)
    assert codes == [0, 3], results  # never two "wrote"
    loser = next(err for code, err in results if code == 3)
    assert "another arm3dof process is writing out" in loser or \
        "exists and is not empty" in loser  # (if one finished before the other claimed)
    assert (tmp_path / "out" / "manifest.json").is_file()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]


def test_disk_full_is_one_line(tmp_path, monkeypatch, capfd):
    """6. ENOSPC while writing (here: fsync failing as on a full disk) is one line, and the
    staging directory is gone."""
    import errno
    import os

    monkeypatch.chdir(tmp_path)

    def full(fd):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(os, "fsync", full)
    assert main(["run", "step", "--duration", "0.1", "--out", "out"]) == 3
    assert "No space left on device" in one_error_line(capfd)
    assert sorted(p.name for p in tmp_path.iterdir()) == []


def test_a_tuning_run_that_fails_leaves_no_empty_out(tmp_path, monkeypatch, capfd):
    """Several tune errors used to leave an empty --out: a failure before the first
    checkpoint removes the directory the run created."""
    from arm3dof.studies import objectives

    monkeypatch.chdir(tmp_path)

    def fail(*args, **kwargs):
        raise ConfigError("the objective failed")

    monkeypatch.setattr(objectives.StudyObjective, "__call__", fail)
    assert main(["tune", "stsmc", "--backend", "numpy", "--swarm", "2", "--iters", "1",
                 "--duration", "0.1", "--out", "t"]) == 3
    assert "the objective failed" in capfd.readouterr().err
    assert sorted(p.name for p in tmp_path.iterdir()) == []
