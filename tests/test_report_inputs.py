"""What ``report`` reads: only the run directory's own regular files (a symbolic link out
of it is not followed), and a file that is not what it should be (not UTF-8, nested too
deeply) is one line if the report needs it, left out with a warning if not."""

from __future__ import annotations

import pytest

from _cases import one_error_line
from _urdfs import put
from arm3dof.cli import main

NESTED_JSON = "[" * 100_000 + "]" * 100_000


@pytest.mark.parametrize(("name", "data", "expect"), [
    ("manifest.json", b"\xff\xfe not UTF-8", "manifest.json: not UTF-8 text"),
    ("manifest.json", NESTED_JSON.encode(), "manifest.json: nested more than 64 deep"),
    ("metrics.json", ('{"a": ' * 200 + "1" + "}" * 200).encode(),
     "metrics.json: nested more than 64 deep"),
    ("scene.html", b"\xff\xfe not UTF-8", None),
    ("history.csv", b"\xff\xfe not UTF-8", None),
])
def test_report_of_files_that_are_not_what_they_should_be(name, data, expect, tmp_path,
                                                          monkeypatch, capfd, caplog):
    """Non-UTF-8 or deeply nested files given to report were tracebacks: a required file
    is one line; an optional one is left out, with a warning."""
    monkeypatch.chdir(tmp_path)
    assert main(["run", "step", "--duration", "0.1", "--out", "run"]) == 0
    capfd.readouterr()
    (tmp_path / "run" / name).write_bytes(data)
    code = main(["report", "run"])
    if expect is None:
        assert code == 0
        assert "left out of the report" in caplog.text or name == "history.csv"
    else:
        assert code == 3
        assert expect in one_error_line(capfd)


def test_report_never_follows_a_link_out_of_the_run_directory(tmp_path, monkeypatch, caplog):
    """A symbolic link in a run directory (scene.html -> a secret elsewhere) was followed
    and embedded; now only the directory's own regular files are read."""
    monkeypatch.chdir(tmp_path)
    assert main(["run", "step", "--duration", "0.1", "--out", "run"]) == 0
    secret = put(tmp_path / "secret.html", "<p>SECRET</p>")
    (tmp_path / "run" / "scene.html").symlink_to(secret)
    (tmp_path / "run" / "extra.png").symlink_to(tmp_path / "run" / "positions.png")
    with caplog.at_level("WARNING"):
        assert main(["report", "run"]) == 0
    text = (tmp_path / "run" / "report.html").read_text()
    assert "SECRET" not in text and "extra.png" not in text
    assert "it is a symbolic link; a report reads only the run directory's own regular " \
           "files" in caplog.text
    (tmp_path / "run" / "manifest.json").unlink()
    (tmp_path / "run" / "manifest.json").symlink_to(secret)
    assert main(["report", "run"]) == 3
