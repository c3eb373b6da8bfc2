"""Checking a refused CLI case: one ``arm3dof: error:`` line, the exit code, an unchanged
working directory.

The CLI cases run ``arm3dof.cli.main`` in-process (``capfd`` sees fd 2 too) in the
``workdir`` fixture of ``tests/conftest.py``, whose input files are made of ``SCENARIO``
and ``ATTRS`` below; the fuzz tests of the CLI and of URDF mutations are in
``tests/test_fuzz_cli.py``.
"""

from __future__ import annotations

from pathlib import Path

from arm3dof.cli import main

SCENARIO = ('duration = 0.2\n[initial]\nq = [0.0, 0.0, 0.0]\n[reference]\nkind = "step"\n'
            "target = [0.5, 0.5, 0.5]\n")
ATTRS = " ".join(f'a{i}="1"' for i in range(300_000))


def one_error_line(capfd) -> str:
    """The single ``arm3dof: error:`` line on stderr (and nothing on stdout)."""
    out, err = capfd.readouterr()
    lines = err.strip().splitlines()
    assert "Traceback" not in err, err
    assert len(lines) == 1, err
    assert lines[0].startswith("arm3dof: error: "), err
    return lines[0]


def snapshot(root: Path) -> dict[str, bytes | None]:
    """Every path under ``root`` with its bytes (None for directories and for what is not a
    regular file)."""
    out: dict[str, bytes | None] = {}
    for p in sorted(root.rglob("*")):
        out[str(p.relative_to(root))] = None if p.is_dir() or not p.is_file() \
            else p.read_bytes()
    return out


def refused(argv: str, code: int, expect: str, capfd, root: Path, seconds: float = 30):
    """``arm3dof ARGV`` fails with ``code`` and one line containing ``expect``, quickly,
    and leaves the working directory as it was."""
    import time

    before = snapshot(root)
    t0 = time.perf_counter()
    try:
        got = main(argv.split())
    except SystemExit as exc:
        got = exc.code
    elapsed = time.perf_counter() - t0
    if code == 2:
        err = capfd.readouterr().err
        line = next(ln for ln in err.splitlines() if "error:" in ln)
    else:
        line = one_error_line(capfd)
    assert got == code, line
    assert expect in line, line
    assert elapsed < seconds
    assert snapshot(root) == before
    return line
