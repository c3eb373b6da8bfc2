"""Gains files that make no sense (a boolean gain, an unknown table, a stray key) are
refused in one line, the working directory unchanged; a scenario file that starts with a
UTF-8 byte order mark (Windows editors) is read.

The CLI cases run ``arm3dof.cli.main`` in-process in the ``workdir`` of
``tests/conftest.py`` (``refused`` of ``tests/_cases.py``); the gains cases of the
bad-input table are in ``tests/test_input_cli_errors.py``.
"""

from __future__ import annotations

import pytest

from _cases import refused
from _urdfs import put
from arm3dof.cli import main

GOOD_GAINS = "[stsmc]\nk1 = [15.0, 15.0, 15.0]\nk2 = [0.1, 0.1, 0.1]\nc = [5.0, 5.0, 5.0]\n"
NONSENSE = [
    ("k1 = true", GOOD_GAINS.replace("k1 = [15.0, 15.0, 15.0]", "k1 = true"),
     "stsmc: gain 'k1' is not numeric: True"),
    ("a [stsmcc] table", GOOD_GAINS + "[stsmcc]\nk1 = 1.0\n",
     "unknown table(s) or key(s) ['stsmcc']; a gains file holds one table per controller"),
    ("a stray key", "k1 = 1.0\n" + GOOD_GAINS, "unknown table(s) or key(s) ['k1']"),
]


@pytest.mark.parametrize(("what", "text", "expect"), NONSENSE, ids=[n[0] for n in NONSENSE])
def test_gains_files_that_make_no_sense(what, text, expect, workdir, capfd):
    put(workdir / "in" / "gains.toml", text)
    refused("run in/scenario.toml --out out --gains in/gains.toml", 3, expect, capfd, workdir)


def test_a_byte_order_mark_is_read(workdir, capfd):
    """A UTF-8 BOM (Windows editors) was "Invalid statement (at line 1, column 1)"."""
    assert main(["run", "in/bom.toml", "--out", "out"]) == 0
    assert (workdir / "out" / "manifest.json").is_file()
