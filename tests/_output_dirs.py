"""What a complete output directory of ``tune``, ``sweep`` and ``run`` holds: every visible
file a known output and complete (JSON parses, CSV rows whole, PNGs end in IEND, the
checkpoint consistent); hidden files are only interrupted atomic writes (``.*.tmp``)."""

from __future__ import annotations

import csv
import json
import sys
from pathlib import Path

import numpy as np

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib


TUNE_FILES = {"checkpoint.npz", "gains.toml", "history.csv", "convergence.png",
              "metrics.json", "manifest.json",
              # the tuned gains' response over the thesis gains'
              "positions.png", "velocities.png", "torques.png", "errors.png", "sliding.png",
              "overview.png"}


def _png_complete(data: bytes) -> bool:
    return data.startswith(b"\x89PNG\r\n\x1a\n") and data[-8:-4] == b"IEND"


def assert_complete_tune_dir(d: Path) -> None:
    """Every visible file is a known output and complete; hidden ones are temp files."""
    for p in d.iterdir():
        if p.name.startswith("."):
            assert p.name.endswith(".tmp"), p  # an interrupted atomic write, never an output
            continue
        assert p.name in TUNE_FILES, p
        data = p.read_bytes()
        if p.suffix == ".json":
            json.loads(data)
        elif p.suffix == ".npz":
            with np.load(p) as ck:
                assert int(ck["iteration"]) >= 1
                assert ck["position"].shape == ck["velocity"].shape
                assert len(ck["history"]) == int(ck["iteration"])
        elif p.suffix == ".toml":
            gains = tomllib.loads(data.decode())["stsmc"]
            assert set(gains) == {"k1", "k2", "c"}
        elif p.suffix == ".csv":
            rows = list(csv.reader(data.decode().splitlines()))
            assert rows[0] == ["iteration", "best_cost", "mean_cost"]
            assert all(len(r) == 3 for r in rows[1:])
            assert [int(r[0]) for r in rows[1:]] == list(range(1, len(rows)))
        elif p.suffix == ".png":
            assert _png_complete(data), p


SWEEP_FILES = {"sweep.json", "chunks", "samples.csv", "summary.json", "boxplots.png"}


def assert_complete_sweep_dir(d: Path, chunk: int, controllers: int = 3) -> None:
    """Visible files are complete: JSON parses, each chunk file has all its rows."""
    for p in d.iterdir():
        if p.name.startswith("."):
            assert p.name.endswith(".tmp"), p
            continue
        assert p.name in SWEEP_FILES, p
        if p.suffix == ".json":
            json.loads(p.read_bytes())
        elif p.suffix == ".png":
            assert _png_complete(p.read_bytes()), p
    for c in sorted((d / "chunks").glob("*")) if (d / "chunks").exists() else []:
        if c.name.startswith("."):
            assert c.name.endswith(".tmp"), c
            continue
        rows = list(csv.reader(c.read_text().splitlines()))
        assert len(rows) == 1 + chunk * controllers, c
        assert all(len(r) == len(rows[0]) for r in rows), c


RUN_FILES = {"trajectory.csv", "metrics.json", "manifest.json", "positions.png",
             "torques.png", "velocities.png", "errors.png", "sliding.png", "overview.png"}


def assert_complete_run_dir(d: Path, rows: int) -> None:
    assert {p.name for p in d.iterdir()} == RUN_FILES, d
    for name in ("metrics.json", "manifest.json"):
        json.loads((d / name).read_bytes())
    lines = (d / "trajectory.csv").read_text().splitlines()
    assert len(lines) == rows + 1 and lines[-1].count(",") == lines[0].count(",")
    for p in d.glob("*.png"):
        assert _png_complete(p.read_bytes()), p
