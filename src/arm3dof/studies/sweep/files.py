"""The sweep's files: chunk CSVs (one per task, written atomically, named
``chunk-NNNNN-<checksum>.csv`` after the SHA-256 of their bytes, so a resume verifies each
one), ``samples.csv`` concatenated from them by streaming, and the metric columns read back
for the summary."""

from __future__ import annotations

import contextlib
import csv
import hashlib
import logging
import os
import re
import shutil
import tempfile
from collections.abc import Callable, Iterable, Iterator, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ...exceptions import ConfigError, OutputError
from ...outputs.atomic import atomic_write_bytes

log = logging.getLogger(__name__)

__all__ = ["COLUMNS", "SUMMARY_METRICS", "chunk_keys", "read_samples", "verified_chunks"]

#: Columns of ``samples.csv`` and of every chunk file (one row per sample and controller).
COLUMNS = (
    "sample", "controller", "payload", "mass_scale", "friction_scale", "noise_seed",
    "diverged", "settled", "failed", "settling_time", "overshoot", "final_error", "iae",
    "cost", "peak_torque",
)
#: Metrics summarised per controller (column -> label with unit).
SUMMARY_METRICS = {"settling_time": "settling time [s]", "overshoot": "overshoot [%]",
                   "cost": "cost J", "final_error": "largest |e(T)| [rad]",
                   "iae": "IAE [rad·s]"}


def _csv_text(rows: Iterable[Sequence[Any]], header: bool = True) -> str:
    import io

    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    if header:
        w.writerow(COLUMNS)
    for row in rows:
        w.writerow([repr(float(x)) if isinstance(x, float) else x for x in row])
    return buf.getvalue()


NEWLINE = b"\n"
_CHUNK_NAME = re.compile(r"^chunk-(\d{5,})-([0-9a-f]{32})\.csv$")


def _digest(data: bytes, key: str = "") -> str:
    """The checksum in a chunk file's name: the first 128 bits of the SHA-256 of the
    sweep's digest (``key``: ``sweep.json``'s ``digest``, then a newline) and the file's
    bytes, so a chunk is checked both whole and as this sweep's (a chunk of a sweep with
    other settings, or one left from before ``sweep.json`` was rewritten, does not match)."""
    return hashlib.sha256((f"{key}\n".encode() if key else b"") + data).hexdigest()[:32]


def _chunk_files(out_dir: Path, chunk: int) -> list[Path]:
    return sorted((out_dir / "chunks").glob(f"chunk-{chunk:05d}*.csv"))


#: The columns a chunk's draws fix (sample, controller and the sample's parameters).
KEY_COLUMNS = 6
_FLAGS = ("diverged", "settled", "failed")


def chunk_keys(samples: Iterable[Any], names: Sequence[str]) -> list[tuple[str, ...]]:
    """The first :data:`KEY_COLUMNS` fields of each row of a chunk, as its file writes them:
    per sample (a :class:`~arm3dof.studies.sweep.draws.Sample`), per controller ``names``."""
    out: list[tuple[str, ...]] = []
    for s in samples:  # as _csv_text writes them: repr of a float (never quoted), str of an int
        c = s.change
        fields = (repr(float(c.payload)), repr(float(c.mass_scale)),
                  repr(float(c.friction_scale)), str(int(s.noise_seed)))
        out.extend((str(int(s.index)), name, *fields) for name in names)
    return out


def _content_problem(data: bytes, keys: Sequence[tuple[str, ...]]) -> str | None:
    """What is wrong with a chunk's content (None: nothing): its columns, its rows' samples,
    controllers and drawn parameters (``keys``, from :func:`chunk_keys`), its flags (0/1)
    and numbers (floats)."""
    import io

    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError:
        return "it is not UTF-8 text"
    reader = csv.reader(io.StringIO(text, newline=""))
    if tuple(next(reader, ())) != COLUMNS:
        return "its columns are not a sweep's"
    flags = [COLUMNS.index(k) for k in _FLAGS]
    numbers = range(COLUMNS.index("settling_time"), len(COLUMNS))
    k = -1
    for k, row in enumerate(reader):
        if k >= len(keys) or len(row) != len(COLUMNS):
            return f"row {k + 1} has {len(row)} fields" if k < len(keys) else "too many rows"
        if tuple(row[:KEY_COLUMNS]) != keys[k]:
            what = ("sample" if row[0] != keys[k][0] else "controller" if row[1] != keys[k][1]
                    else "drawn parameters")
            return (f"row {k + 1} has {what} {','.join(row[:KEY_COLUMNS])[:80]}, not "
                    f"{','.join(keys[k])[:80]} (another seed, distributions or controllers)")
        if any(row[i] not in ("0", "1") for i in flags):
            return f"row {k + 1}: a flag that is not 0 or 1"
        try:
            for i in numbers:
                float(row[i])
        except ValueError:
            return f"row {k + 1}: {COLUMNS[i]} is not a number"
    if k + 1 != len(keys):
        return f"it has {k + 1} rows, not {len(keys)}"
    return None


def verified_chunks(out_dir: Path, chunks: int, rows: Sequence[int],
                    expected: Callable[[int], Sequence[tuple[str, ...]]] | None = None,
                    key: str = "") -> dict[int, Path]:
    """The chunk files on disk that are what the sweep wrote: the checksum in the name
    matches the bytes and the sweep's ``key`` (:func:`_digest`), the file holds the
    chunk's ``rows[c]`` rows and (with ``expected``, ``c`` -> :func:`chunk_keys` of the
    chunk) its content is the chunk's: the columns, each row's sample index, controller
    and drawn parameters, flags 0/1 and numbers. Any other
    chunk file (damaged, truncated, of another sweep or seed, without a checksum) is
    removed with a one-line warning saying why, so that its chunk is recomputed."""
    out: dict[int, Path] = {}
    for c in range(chunks):
        for path in _chunk_files(out_dir, c):
            m = _CHUNK_NAME.match(path.name)
            why = None
            try:
                data = path.read_bytes() if not path.is_symlink() else b""
            except OSError as exc:
                data, why = b"", exc.strerror or str(exc)
            if why is None and (m is None or int(m.group(1)) != c):
                why = "its name has no checksum"
            elif why is None and _digest(data, key) != m.group(2):  # type: ignore[union-attr]
                why = ("its bytes do not match the checksum in its name, or it was written "
                       "by a sweep with other settings")
            elif why is None and data.count(b"\n") != rows[c] + 1:
                why = f"it has {data.count(NEWLINE) - 1} rows, not {rows[c]}"
            elif why is None and c not in out and expected is not None:
                why = _content_problem(data, expected(c))
            if why is None and c not in out:
                out[c] = path
                continue
            log.warning("sweep: %s is not a chunk this sweep wrote (%s); it is removed and "
                        "the chunk computed again", path, why or "a second copy")
            with contextlib.suppress(OSError):
                path.unlink()
    kept = set(out.values())
    for path in sorted((out_dir / "chunks").glob("chunk-*.csv")):
        if path not in kept:  # beyond the sweep's chunks (another chunk size, another sweep)
            log.warning("sweep: %s is not a chunk this sweep wrote (its number is beyond "
                        "the sweep's %d chunks); it is removed", path, chunks)
            with contextlib.suppress(OSError):
                path.unlink()
    return out


def read_samples(path: str | Path) -> Iterator[dict[str, Any]]:
    """Rows of a ``samples.csv`` (or a chunk file) as dicts, streamed, values typed."""
    ints = {"sample", "noise_seed", "diverged", "settled", "failed"}
    with open(path, newline="") as f:
        reader = csv.reader(f)
        header = next(reader)
        if tuple(header) != COLUMNS:
            raise ConfigError(f"{path}: not a sweep file (columns {header})")
        for row in reader:
            yield {k: (v if k == "controller" else int(v) if k in ints else float(v))
                   for k, v in zip(COLUMNS, row, strict=True)}


def _concatenate(out_dir: Path, chunks: Sequence[Path]) -> Path:
    """``samples.csv`` from the chunk files (in order), streamed, written atomically."""
    dest = out_dir / "samples.csv"
    fd, tmp = tempfile.mkstemp(dir=out_dir, prefix=".samples.csv.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w", newline="") as out:
            out.write(_csv_text([], header=True))
            for path in chunks:
                with open(path, newline="") as f:
                    f.readline()
                    shutil.copyfileobj(f, out, 1 << 20)
            out.flush()
            os.fsync(out.fileno())
        mask = os.umask(0)
        os.umask(mask)
        os.chmod(tmp, 0o666 & ~mask)
        os.replace(tmp, dest)
    except BaseException as exc:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        if isinstance(exc, OSError):
            raise OutputError(f"cannot write {dest}: {exc.strerror or exc}") from None
        raise
    return dest



def _columns(chunks: Sequence[Path],
             controllers: Sequence[str]) -> dict[str, dict[str, np.ndarray]]:
    """Per controller: the summarised metric columns and the flags, from the chunk files."""
    parts: dict[str, dict[str, list[np.ndarray]]] = {
        c: {k: [] for k in (*SUMMARY_METRICS, "diverged", "failed")} for c in controllers}
    idx = {k: COLUMNS.index(k) for k in (*SUMMARY_METRICS, "diverged", "failed")}
    ci = COLUMNS.index("controller")
    for path in chunks:
        with open(path, newline="") as f:
            reader = csv.reader(f)
            next(reader)
            rows: dict[str, list[list[str]]] = {name: [] for name in controllers}
            for row in reader:
                rows[row[ci]].append(row)
        for name, rs in rows.items():
            for k, i in idx.items():
                dtype = np.int8 if k in ("diverged", "failed") else np.float64
                parts[name][k].append(np.array([r[i] for r in rs], dtype=float).astype(dtype))
    return {name: {k: np.concatenate(v) if v else np.empty(0) for k, v in cols.items()}
            for name, cols in parts.items()}



def _chunk_bytes(out: Path, chunk: int, rows: list[list[Any]],
                 key: str = "") -> tuple[Path, bytes]:
    """A chunk's file and bytes: its ``rows`` as CSV, the checksum of the sweep's ``key`` and
    those bytes in its name (:func:`_digest`); :func:`_store_chunk` writes them."""
    data = _csv_text(rows).encode("utf-8")
    return out / "chunks" / f"chunk-{chunk:05d}-{_digest(data, key)}.csv", data


def _store_chunk(out: Path, chunk: int, path: Path, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically (temp file, fsync, rename), then remove any
    other file of that chunk (a damaged one being replaced)."""
    atomic_write_bytes(path, data)
    for other in _chunk_files(out, chunk):
        if other != path:
            with contextlib.suppress(OSError):
                other.unlink()
    return path
