"""Reading and checking a run directory's JSON files for the report.

:func:`_read_json` reads ``metrics.json`` or ``manifest.json``, :func:`_check_metrics` checks
the shape of the metrics (label -> per-joint metrics of one run) and :class:`_RunInfo` is the
view of the manifest (either shape: run/compare or tune) that the sections and the page use.
"""

from __future__ import annotations

import json
import logging
import os
import stat
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from ..exceptions import ConfigError
from .markup import _g

__all__: list[str] = []

# The package's name, as before the split: the CLI's log lines name the logger.
logger = logging.getLogger(__package__)

#: Keys of a tuning run's metrics.json and how they are labelled.
_TUNE_LABELS = {"tuned": "tuned gains", "thesis_gains": "thesis gains"}

#: A manifest of the previous version (``robot.thesis_arm``, per-controller ``thesis_step``
#: rows): the preset its figures came from, the scenario they belong to, and the metrics of
#: a row's columns, in order.
_LEGACY_PRESET, _LEGACY_SCENARIO = "thesis", "step"
_LEGACY_COLUMNS = ("rise_time", "settling_time", "overshoot", "undershoot")


#: Largest JSON file of a run directory read [bytes] (a manifest is a few kB).
MAX_JSON_BYTES = 20_000_000
#: Deepest nesting of a run directory's JSON (a manifest nests about 5 deep).
MAX_JSON_DEPTH = 64
#: Largest other file embedded (figures, scene.html: a UR5 scene is about 10 MB) [bytes].
MAX_FILE_BYTES = 500_000_000


class _Unreadable(Exception):
    """A file of the run directory that the report does not read (the reason)."""


def _read_contained(run_dir: Path, name: str, limit: int) -> bytes | None:
    """The bytes of ``run_dir/name``: None if absent; refused (:class:`_Unreadable`) if it
    is not a regular file inside the run directory (a symbolic link is never followed,
    out of the directory or not), larger than ``limit``, or unreadable."""
    path = run_dir / name
    flags = os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_NOFOLLOW", 0) | getattr(
        os, "O_CLOEXEC", 0)
    try:
        st = os.lstat(path)
    except FileNotFoundError:
        return None
    except OSError as exc:
        raise _Unreadable(exc.strerror or str(exc)) from None
    if stat.S_ISLNK(st.st_mode):
        raise _Unreadable("it is a symbolic link; a report reads only the run directory's "
                          "own regular files")
    if not stat.S_ISREG(st.st_mode):
        raise _Unreadable("it is not a regular file")
    try:
        fd = os.open(path, flags)
    except OSError as exc:
        raise _Unreadable(exc.strerror or str(exc)) from None
    try:
        st = os.fstat(fd)
        if not stat.S_ISREG(st.st_mode):
            raise _Unreadable("it is not a regular file")
        if st.st_size > limit:
            raise _Unreadable(f"{st.st_size} bytes, more than the {limit} read")
        chunks, size = [], 0
        while size <= limit:
            chunk = os.read(fd, min(1 << 20, limit + 1 - size))
            if not chunk:
                break
            chunks.append(chunk)
            size += len(chunk)
    except OSError as exc:
        raise _Unreadable(exc.strerror or str(exc)) from None
    finally:
        os.close(fd)
    if size > limit:
        raise _Unreadable(f"more than the {limit} bytes read")
    return b"".join(chunks)


def _optional(run_dir: Path, name: str, limit: int = MAX_FILE_BYTES) -> bytes | None:
    """:func:`_read_contained`, with a refused file left out of the report (a warning)."""
    try:
        return _read_contained(run_dir, name, limit)
    except _Unreadable as exc:
        logger.warning("%s: %s; left out of the report", run_dir / name, exc)
        return None


def _depth(value: Any) -> int:
    """The nesting depth of a JSON value (iteratively: a deep one cannot overflow)."""
    deepest, stack = 0, [(value, 1)]
    while stack:
        v, d = stack.pop()
        if isinstance(v, dict | list):
            deepest = max(deepest, d)
            if d <= MAX_JSON_DEPTH:
                stack.extend((c, d + 1) for c in (v.values() if isinstance(v, dict) else v))
    return deepest


def _read_json(run_dir: Path, name: str) -> Any:
    path = run_dir / name
    try:
        data = _read_contained(run_dir, name, MAX_JSON_BYTES)
    except _Unreadable as exc:
        raise ConfigError(f"{path}: cannot read it ({exc})") from None
    if data is None:
        raise ConfigError(
            f"{run_dir} has no {name}; expected a run directory written by `arm3dof run`, "
            "`compare` or `tune` (holding metrics.json and manifest.json)"
        )
    try:
        value = json.loads(data.decode("utf-8"))
    except UnicodeDecodeError:
        raise ConfigError(f"{path}: not UTF-8 text (arm3dof writes JSON as UTF-8)") from None
    except json.JSONDecodeError as exc:
        raise ConfigError(f"{path}: cannot read it as JSON ({exc})") from None
    except RecursionError:
        value = None
    if value is None and data.strip() != b"null" or _depth(value) > MAX_JSON_DEPTH:
        raise ConfigError(f"{path}: nested more than {MAX_JSON_DEPTH} deep (a manifest nests "
                          "about 5 deep)")
    return value


def _check_metrics(path: Path, metrics: Any) -> dict[str, dict[str, Any]]:
    """The runs of a metrics.json: label -> RunMetrics.as_dict(), entries of another shape
    left out (with a warning)."""
    if not isinstance(metrics, Mapping) or not metrics:
        raise ConfigError(
            f"{path}: expected a JSON object mapping controller names or, for a tuning "
            f"run, 'tuned'/'thesis_gains' to their metrics; got "
            f"{type(metrics).__name__ if metrics else 'nothing'}"
        )
    runs: dict[str, dict[str, Any]] = {}
    for label, entry in metrics.items():
        if isinstance(entry, Mapping) and isinstance(entry.get("step"), list):
            runs[str(label)] = dict(entry)
        else:
            logger.warning("%s: entry %r is not a run's metrics; left out of the report",
                           path, label)
    if "tuned" in runs and set(runs) <= set(_TUNE_LABELS):  # a tuning run: tuned first
        runs = {k: runs[k] for k in _TUNE_LABELS if k in runs}
    if not runs:
        raise ConfigError(
            f"{path}: no entry has per-joint step metrics (a 'step' list); expected the "
            "metrics.json of `arm3dof run`, `compare` or `tune`"
        )
    return runs


class _RunInfo:
    """What the report needs from a manifest (:mod:`arm3dof.outputs.manifest`): robot,
    scenario, controllers (labels, the figures reported for them), and a tuning run's
    configuration. Read defensively: a field of another type is treated as missing."""

    def __init__(self, manifest: Any, runs: Mapping[str, Mapping[str, Any]]) -> None:
        m = manifest if isinstance(manifest, Mapping) else {}
        self.manifest = m
        self.tune = m.get("kind") == "tune" or (
            "tuned" in runs and set(runs) <= set(_TUNE_LABELS))
        config = _mapping(m.get("tune"))
        robot = _mapping(m.get("robot"))
        scenario = _mapping(m.get("scenario"))
        self.robot: str = str(robot.get("name", ""))
        joints = robot.get("joints")
        if not isinstance(joints, list):
            first = next(iter(runs.values()))
            joints = first.get("joint_names") or []
        self.joints: list[str] = [str(j) for j in joints]
        self.scenario: str = str(scenario.get("name") or "")
        self.description: str = str(scenario.get("description") or "")
        self.duration: float | None = _float_or_none(scenario.get("duration"))
        self.h: float | None = _float_or_none(scenario.get("h"))
        self.controller: str = str(config.get("controller") or "")
        self.config: Mapping[str, Any] = config
        self.controllers = {str(k): _mapping(v)
                            for k, v in _mapping(m.get("controllers")).items()}
        self.preset = robot.get("preset")
        self.legacy = "preset" not in robot and robot.get("thesis_arm") is True
        # reported figures belong to a run of their scenario as written (not its any-arm
        # version) on the nominal plant of their preset's arm
        self.as_written = not scenario.get("adapted") and m.get("plant") is None
        self.labels = {k: self._label(k) for k in runs}

    def _controller_label(self, name: str) -> str:
        label = self.controllers.get(name, {}).get("label")
        return str(label) if isinstance(label, str) and label else name.upper()

    def _label(self, key: str) -> str:
        if self.tune and key in _TUNE_LABELS:
            ctrl = self._controller_label(self.controller) if self.controller else "controller"
            return f"{ctrl} · {_TUNE_LABELS[key]}"
        return self._controller_label(key)

    def reported(self, key: str) -> Mapping[str, Any] | None:
        """The figures reported for run ``key`` (a :meth:`arm3dof.presets.Preset.reported`
        record: ``label``, ``note``, ``duration``, ``metrics``: metric -> per joint) when
        they belong beside it, else None."""
        if not self.as_written:
            return None
        entry = self.controllers.get(self.controller if self.tune else key, {})
        record = entry.get("reported")
        if isinstance(record, Mapping):
            ok = (record.get("preset") == self.preset and self.preset is not None
                  and record.get("scenario") == self.scenario
                  and isinstance(record.get("metrics"), Mapping))
            return record if ok else None
        return self._legacy(entry.get("thesis_step"))

    def _legacy(self, rows: Any) -> Mapping[str, Any] | None:
        """The reported record of a previous version's per-controller rows, or None."""
        if not (self.legacy and self.scenario == _LEGACY_SCENARIO and isinstance(rows, list)
                and all(isinstance(r, list) for r in rows)):
            return None
        from ..presets import get_preset

        preset = get_preset(_LEGACY_PRESET)
        sc = preset.scenarios.get(_LEGACY_SCENARIO)
        metrics = {k: [_item_or_none(r, i) for r in rows]
                   for i, k in enumerate(_LEGACY_COLUMNS)}
        return {"preset": preset.name, "label": preset.label, "scenario": self.scenario,
                "duration": None if sc is None else sc.duration,
                "note": "" if sc is None else sc.note, "metrics": metrics}

    def summary(self) -> str:
        parts = []
        if self.scenario:
            sc = f"Scenario {self.scenario}"
            if self.description:
                sc += f" ({self.description})"
            parts.append(sc)
        if self.robot:
            rb = f"robot {self.robot}"
            if self.joints:
                rb += f" ({len(self.joints)} joints: {', '.join(self.joints)})"
            parts.append(rb)
        if self.tune:
            cfg = self.config
            ctrl = self._controller_label(self.controller) if self.controller else "?"
            parts.append(f"PSO tuning of {ctrl}: swarm {cfg.get('swarm', '?')}, "
                         f"{cfg.get('iters', '?')} iterations, seed {cfg.get('seed', '?')}")
        else:
            parts.append("controllers " + ", ".join(self.labels.values()))
        if self.duration is not None and not self.tune:
            sim = f"{_g(self.duration)} s simulated"
            if self.h is not None:
                sim += f" at h = {_g(self.h)} s"
            parts.append(sim)
        return " · ".join(parts) + "."


def _item_or_none(row: list[Any], i: int) -> Any:
    return row[i] if i < len(row) else None


def _mapping(x: Any) -> Mapping[str, Any]:
    return x if isinstance(x, Mapping) else {}


def _float_or_none(x: Any) -> float | None:
    try:
        return float(x) if x is not None else None
    except (TypeError, ValueError):
        return None
