"""Planning a sweep: every argument checked and the configuration (``sweep.json``) built
before anything is created or simulated (:func:`plan_sweep`)."""

from __future__ import annotations

import hashlib
import json
import logging
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np

from ...controllers import Controller, get_controller
from ...controllers.gains import GainsSpec, check_coverage, resolve_gains
from ...controllers.options import options_for
from ...exceptions import ConfigError
from ...identify.controller_model import controller_model, model_spec
from ...model.batch import check_plants
from ...model.dynamics import Dynamics
from ...robots.fingerprint import fingerprint_digest
from ...robots.robot import Robot
from ...scenarios import ResolvedScenario, Scenario, resolve_scenario
from ...simulate import check_batch, control_steps
from .chunk import robot_spec, scenario_spec
from .config import FORMAT, config_digest
from .draws import Distributions
from .executors import EXECUTORS
from .plugins import plugin_digests

__all__ = ["MAX_CHUNKS", "MAX_CHUNK_VALUES", "MAX_SAMPLES", "MAX_SWEEP_STEPS", "MAX_WORKERS",
           "SweepPlan", "plan_sweep"]

log = logging.getLogger(__name__)
#: Most samples of a sweep (the summary keeps 42 bytes per sample and controller).
MAX_SAMPLES = 1_000_000
#: Most chunk files of a sweep.
MAX_CHUNKS = 100_000
#: Most local worker processes (each loads NumPy and Pinocchio: about 150 MB).
MAX_WORKERS = 64
#: Most RK4 steps of a whole sweep, summed over its runs (samples × controllers × control
#: steps × substeps): about 2 h in one process with the native loop, at the 0.65 µs per run
#: and step it takes in a batch of 64 (3-joint arm, measured), and about 3 days in NumPy
#: (27–35 µs measured, when a law does not trace or nothing compiles).
MAX_SWEEP_STEPS = 10_000_000_000
#: Most values one chunk records per controller (samples per chunk × (control steps + 1) ×
#: joints): a chunk's simulation holds about 150 bytes per recorded value at its peak
#: (measured: 123–153 B), so about 1.5 GB per chunk in each process running one.
MAX_CHUNK_VALUES = 10_000_000
#: Bytes a chunk holds per recorded value at its peak (measured; for the estimates).
BYTES_PER_VALUE = 150
#: Seconds per run and RK4 step in a batch, native loop and NumPy (measured on the 2-core
#: development machine, 3-joint arm, batches of 64–128; for the estimates).
SECONDS_PER_STEP = 0.65e-6
SECONDS_PER_STEP_NUMPY = 30e-6


@dataclass(frozen=True)
class SweepPlan:
    """A checked sweep, not yet started: what :func:`~arm3dof.studies.sweep.run_sweep`
    runs, and ``config``, what ``sweep.json`` records (and a resume must match)."""

    robot: Robot
    setup: ResolvedScenario
    classes: tuple[type[Controller], ...]
    samples: int
    seed: int
    chunk_size: int
    executor: str
    workers: int | None
    dask_address: Any
    distributions: Distributions
    config: dict[str, Any]
    model: Robot | None = None  # the controllers' model when it is not ``robot``
    sil: Path | None = None  # the export directory whose C runs in place of the law

    @property
    def names(self) -> list[str]:
        return [c.name for c in self.classes]

    @property
    def chunks(self) -> int:
        return -(-self.samples // self.chunk_size)


def _positive_int(x: Any, what: str) -> int:
    if isinstance(x, bool) or not isinstance(x, int | np.integer) or x < 1:
        raise ConfigError(f"{what} must be an integer >= 1, got {x!r}")
    return int(x)


def _count(x: float) -> str:
    return f"{x:,.0f}" if x < 1e15 else f"{x:.3g}"


def _duration(seconds: float) -> str:
    for unit, size in (("days", 86400.0), ("h", 3600.0), ("min", 60.0)):
        if seconds >= 2 * size:
            return f"{seconds / size:.0f} {unit}"
    return f"{seconds:.0f} s"


def check_work(samples: int, controllers: int, steps: int, substeps: int, chunk: int,
               joints: int, processes: int = 1) -> None:
    """Refuse a sweep whose whole work or whose chunks' memory is too large, before it
    starts: ``samples × controllers × steps × substeps`` RK4 steps at most
    :data:`MAX_SWEEP_STEPS`, ``chunk × (steps + 1) × joints`` recorded values per chunk at
    most :data:`MAX_CHUNK_VALUES`. The message gives the estimate (time in one process,
    memory per chunk and for ``processes`` chunks at once).

    Raises:
        ConfigError: one line with the product, the bound and the estimate.
    """
    total = int(samples) * int(controllers) * int(steps) * int(substeps)
    if total > MAX_SWEEP_STEPS:
        raise ConfigError(
            f"{samples} samples × {controllers} controllers × {steps} control steps × "
            f"{substeps} substeps is {_count(total)} RK4 steps, about "
            f"{_duration(total * SECONDS_PER_STEP)} in one process with the native loop "
            f"({_duration(total * SECONDS_PER_STEP_NUMPY)} in NumPy); at most "
            f"{_count(MAX_SWEEP_STEPS)} are allowed (fewer samples or controllers, a larger "
            "h or a shorter run)")
    values = int(chunk) * (int(steps) + 1) * int(joints)
    if values > MAX_CHUNK_VALUES:
        gb = values * BYTES_PER_VALUE / 1e9
        also = (f", {gb * processes:.1f} GB for {processes} processes"
                if processes > 1 else "")
        raise ConfigError(
            f"a chunk of {chunk} samples × {steps + 1} time steps × {joints} joints is "
            f"{_count(values)} recorded values, about {gb:.1f} GB while it runs{also}; at "
            f"most {_count(MAX_CHUNK_VALUES)} are allowed per chunk (a smaller --chunk, a "
            "larger h or a shorter run)")


def plan_sweep(
    robot: Robot,
    scenario: Scenario | ResolvedScenario,
    controllers: Sequence[str | type[Controller]],
    samples: int,
    seed: int,
    *,
    executor: Literal["inprocess", "processes", "dask"] = "inprocess",
    workers: int | None = None,
    dask_address: Any = None,
    chunk_size: int = 64,
    distributions: Distributions | None = None,
    gains: GainsSpec = None,
    controller_options: Mapping[str, Any] | None = None,
    model: Any = None,
    sil: str | Path | None = None,
) -> SweepPlan:
    """Check a sweep's arguments (as :func:`~arm3dof.studies.sweep.run_sweep` takes them)
    and build its configuration; nothing is created or simulated.

    ``model`` (a URDF path or a loaded robot with ``robot``'s joints) is the controllers'
    model (:mod:`arm3dof.identify.controller_model`; the plants are still drawn around
    ``robot``); ``sil`` an export directory (``arm3dof export``) whose C runs in place of the
    one law swept, with the directory's gains. Both are recorded in ``sweep.json`` (the
    model's and the exported files' SHA-256), so a resume refuses a changed one.

    Raises:
        ConfigError: any argument out of range (the message says the range).
    """
    from ...version import __version__

    samples = _positive_int(samples, "samples")
    chunk_size = _positive_int(chunk_size, "chunk_size")
    if samples > MAX_SAMPLES:
        raise ConfigError(f"{samples} samples are too many; at most {MAX_SAMPLES}")
    if -(-samples // chunk_size) > MAX_CHUNKS:
        raise ConfigError(f"{samples} samples in chunks of {chunk_size} are "
                          f"{-(-samples // chunk_size)} chunk files; at most {MAX_CHUNKS} "
                          "(a larger chunk size)")
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
        raise ConfigError(f"seed must be an integer >= 0, got {seed!r}")
    if executor not in EXECUTORS:
        raise ConfigError(f"executor must be one of {EXECUTORS}, got {executor!r}")
    if executor == "processes":
        workers = _positive_int(workers if workers is not None else (os.cpu_count() or 1),
                                "workers")
        if workers > MAX_WORKERS:
            raise ConfigError(f"{workers} worker processes are too many; at most "
                              f"{MAX_WORKERS}")
    if executor == "dask" and dask_address is None:
        raise ConfigError("the dask executor needs a scheduler address (--dask ADDRESS)")
    classes = [c if isinstance(c, type) else get_controller(c) for c in controllers]
    names = [c.name for c in classes]
    if not names:
        raise ConfigError("a sweep needs at least one controller")
    if len(set(names)) != len(names):
        raise ConfigError(f"controllers repeated: {names}")
    dist = distributions or Distributions()
    ctrl_model = controller_model(robot, model)
    setup = resolve_scenario(robot, scenario)
    sc = setup.scenario
    if sc.open_loop:
        raise ConfigError(f"scenario {sc.name!r} is open loop: a sweep compares controllers")
    check_plants(min(chunk_size, samples), f"a chunk of {min(chunk_size, samples)} samples")
    steps = control_steps(sc.duration, sc.h)
    check_batch(min(chunk_size, samples), steps, robot.nv, "samples per chunk")
    check_work(samples, len(names), steps, sc.substeps, min(chunk_size, samples), robot.nv,
               workers if executor == "processes" and workers else 1)
    if "plant" in sc.data:
        log.warning("scenario %s: its [plant] table is replaced by the sweep's draws", sc.name)
    check_coverage(classes, robot, gains)
    import pinocchio

    config: dict[str, Any] = {
        "format": FORMAT,
        "arm3dof": __version__,
        "libraries": {"numpy": np.__version__, "pinocchio": pinocchio.__version__},
        "robot": robot_spec(robot),
        "robot_model": fingerprint_digest(robot.model, limits=True),
        "robot_joints": {"names": list(robot.joint_names),
                         "continuous": list(robot.continuous_joints)},
        "scenario": scenario_spec(sc),
        "controllers": names,
        "sources": [c.source for c in classes],
        "plugins": plugin_digests(classes),
        "gains": {c.name: resolve_gains(c, robot, setup.q0, gains, h=sc.h, design=ctrl_model,
                                        passes=setup.passes)
                  for c in classes},
        "options": {c.name: options_for(c, robot, controller_options or {}) for c in classes},
        "w": {c.name: c.cost_weight for c in classes},
        "samples": samples,
        "seed": int(seed),
        "chunk_size": chunk_size,
        "distributions": {"payload_max": dist.payload_max,
                          "mass_scale": list(dist.mass_scale),
                          "friction_scale": list(dist.friction_scale)},
        "distributions_doc": dist.as_dict(),
    }
    if (spec := model_spec(robot, ctrl_model)) is not None:
        config["model"] = spec
    folder = None
    if sil is not None:
        folder = Path(sil).resolve()
        config["sil"], config["gains"] = _sil_entry(folder, classes, config["gains"])
    config = json.loads(json.dumps(config))  # as stored: plain JSON
    config["digest"] = config_digest(config)
    nominal = Dynamics(ctrl_model)
    for cls in classes:  # bad gains or options fail here, before any task is sent
        ctrl = cls(nominal, config["gains"][cls.name], **config["options"][cls.name])
        if folder is not None:
            from ...export.files import check_export

            ctrl.reset(sc.h)
            check_export(folder, ctrl, sc.h)  # another arm, law, options or period: refused
    return SweepPlan(robot, setup, tuple(classes), samples, int(seed), chunk_size, executor,
                     workers, dask_address, dist, config,
                     None if ctrl_model is robot else ctrl_model, folder)


def _sil_entry(folder: Path, classes: Sequence[type[Controller]],
               gains: dict[str, Any]) -> tuple[dict[str, Any], dict[str, Any]]:
    """``sweep.json``'s ``sil`` entry (the directory and the SHA-256 of its C and manifest)
    and the gains, the exported law's being the directory's (what its C runs).

    Raises:
        ExportError: not an export directory. ConfigError: the sweep runs another law.
    """
    from ...export.files import read_manifest

    meta = read_manifest(folder)
    law = meta.get("controller")
    if [c.name for c in classes] != [law]:
        raise ConfigError(f"{folder} holds the exported law {law!r}: a sweep with --sil runs "
                          f"that law alone (--controllers {law})")
    digest = hashlib.sha256()
    for name in ("arm3dof_controller.h", "arm3dof_controller.c", "manifest.json"):
        digest.update((folder / name).read_bytes())
    return ({"dir": str(folder), "sha256": digest.hexdigest()},
            {**gains, str(law): meta["gains"]})
