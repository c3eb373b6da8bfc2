"""``run_sweep``: a planned sweep run in its directory, resumed, verified and summarised."""

from __future__ import annotations

import concurrent.futures
import contextlib
import hashlib
import json
import logging
import os
import shutil
import time
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

from ...controllers import Controller
from ...controllers.gains import GainsSpec
from ...exceptions import ConfigError, OutputError
from ...outputs.atomic import atomic_write_json
from ...outputs.lock import locked
from ...robots.robot import Robot
from ...scenarios import ResolvedScenario, Scenario
from .config import differences, read_config
from .draws import Distributions, draw_samples
from .executors import run_dask, run_inprocess, run_processes
from .files import _chunk_bytes, _columns, _concatenate, _store_chunk, chunk_keys, verified_chunks
from .plan import SweepPlan, plan_sweep
from .summary import boxplots, summarise

__all__ = ["SweepSummary", "execute_sweep", "run_sweep"]

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class SweepSummary:
    """What a sweep wrote and found.

    Attributes:
        out_dir: the sweep's directory.
        samples: number of samples; chunks: number of chunks.
        computed: chunks simulated by this call (the others were on disk already);
            computed_samples: the samples in them.
        controllers: controller names.
        stats: per controller: runs, failed, failure_rate, diverged, not_settled and the
            quantiles (n, min, q25, median, q75, max, mean) of settling_time, overshoot,
            cost and iae (as in ``summary.json``).
        files: name -> path of samples.csv, summary.json, boxplots.png, sweep.json.
        elapsed: wall-clock time of this call [s], the summary and box plots included.
        executor: the executor used.
        simulated: wall-clock time from the start of this call to its last chunk written
            [s] (0 when no chunk was computed): what :attr:`throughput` divides by, as the
            command's progress line does.
    """

    out_dir: Path
    samples: int
    chunks: int
    computed: int
    controllers: tuple[str, ...]
    stats: dict[str, Any]
    files: dict[str, Path] = field(default_factory=dict)
    elapsed: float = 0.0
    executor: str = "inprocess"
    computed_samples: int = 0
    simulated: float = 0.0

    @property
    def throughput(self) -> float:
        """Samples simulated per second by this call (all controllers) [1/s]: the samples
        of the chunks it computed over :attr:`simulated` (NaN when it computed none)."""
        return (self.computed_samples / self.simulated if self.computed_samples
                and self.simulated > 0 else float("nan"))


def run_sweep(
    robot: Robot,
    scenario: Scenario | ResolvedScenario,
    controllers: Sequence[str | type[Controller]],
    samples: int,
    seed: int,
    out_dir: str | Path,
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
    resume: bool = False,
    overwrite: bool = False,
    progress: Callable[[int, int, int], None] | None = None,
) -> SweepSummary:
    """Run a Monte-Carlo sweep and write its directory (see the module docstring).

    Args:
        robot: the nominal arm (the controllers' model; the plants are drawn around it).
        scenario: the scenario every sample runs (resolved for the robot; its ``[plant]``
            table is replaced by the draws).
        controllers: controller specs (registered names, ``FILE.py:Class``) or classes.
        samples: number of samples ``N``.
        seed: the sweep's seed (>= 0): sample ``i`` depends on ``(seed, i)`` only.
        out_dir: the sweep's directory: ``sweep.json``, ``chunks/``, ``samples.csv``,
            ``summary.json``, ``boxplots.png``.
        executor: ``"inprocess"``, ``"processes"`` (``workers`` processes) or ``"dask"``.
        workers: processes for ``"processes"`` (default: the CPU count).
        dask_address: the scheduler's address, or a ``distributed.Client`` or cluster
            (``LocalCluster``) to use, for ``"dask"``.
        chunk_size: samples per task (one batch per controller).
        distributions: the parameter distributions (default :class:`Distributions`).
        gains: a preset (``thesis``), a gains TOML, or controller -> gains. Default: the
            thesis's preset on the thesis arm where a law has one, else its defaults.
        controller_options: law, switching, eps, torque_limit, anti_windup (each law keeps
            those it takes).
        model: the controllers' model (a URDF path, e.g. ``arm3dof identify``'s model.urdf;
            the plants are still drawn around ``robot``). sil: an export directory whose C
            runs in place of the one law swept (software in the loop).
        resume: continue the sweep in ``out_dir``: chunks already there are kept.
        overwrite: replace a sweep already in ``out_dir`` (else that is an error).
        progress: called as ``progress(done, total, chunk)`` after each chunk is written
            (``done`` counts the chunks on disk). An exception it raises (e.g.
            ``KeyboardInterrupt``) stops the sweep; the chunks written so far stay.

    Raises:
        ConfigError: bad arguments, an out_dir that holds another sweep, or a resume whose
            configuration differs from the stored one (the message names the keys).
    """
    plan = plan_sweep(robot, scenario, controllers, samples, seed, executor=executor,
                      workers=workers, dask_address=dask_address, chunk_size=chunk_size,
                      distributions=distributions, gains=gains,
                      controller_options=controller_options, model=model, sil=sil)
    return execute_sweep(plan, out_dir, resume=resume, overwrite=overwrite,
                         progress=progress)


def _prepare(plan: SweepPlan, out: Path, resume: bool, overwrite: bool) -> None:
    """Check or start the sweep's directory (``sweep.json``, ``chunks/``)."""
    config = plan.config
    if os.path.lexists(out) and not out.is_dir():
        raise ConfigError(f"{out} is a file, not a directory")
    manifest = out / "sweep.json"
    if resume:
        if not manifest.is_file():
            raise ConfigError(f"cannot resume: no sweep in {out} (no sweep.json)")
        diff = differences(read_config(manifest), config)
        if diff:
            raise ConfigError(f"cannot resume the sweep in {out}: it was started with other "
                              f"{'; '.join(diff)} (see {manifest})")
    else:
        if manifest.exists() or (out / "chunks").exists():
            if not overwrite:
                raise ConfigError(f"{out} already holds a sweep; resume it or overwrite it")
            shutil.rmtree(out / "chunks", ignore_errors=True)
            for name in ("samples.csv", "summary.json", "boxplots.png", "sweep.json"):
                with contextlib.suppress(FileNotFoundError):
                    (out / name).unlink()
        try:
            out.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise OutputError(f"cannot write the output directory {out}: {exc}") from None
        atomic_write_json(manifest, config)
    try:
        (out / "chunks").mkdir(exist_ok=True)
    except OSError as exc:
        raise OutputError(f"cannot write {out / 'chunks'}: {exc.strerror or exc}") from None


def execute_sweep(
    plan: SweepPlan,
    out_dir: str | Path,
    *,
    resume: bool = False,
    overwrite: bool = False,
    progress: Callable[[int, int, int], None] | None = None,
    started: float | None = None,
) -> SweepSummary:
    """Run a planned sweep (:func:`~arm3dof.studies.sweep.plan.plan_sweep`) in ``out_dir``
    (arguments and errors as :func:`run_sweep`), holding the directory's lock.

    On ``resume`` every chunk file on disk is verified (the checksum in its name, its row
    count) and a bad one is computed again; ``samples.csv`` must then hold exactly
    ``samples × controllers`` rows, or the sweep stops with an error.

    ``started`` (a :func:`time.perf_counter` reading, default: now) is where the summary's
    times count from; a caller showing a rate while the sweep runs passes its own origin,
    so that its rate and :attr:`SweepSummary.throughput` are the same figure.
    """
    out = Path(out_dir)
    t_start = time.perf_counter() if started is None else float(started)
    with locked(out):
        return _execute(plan, out, resume, overwrite, progress, t_start)


def _execute(plan: SweepPlan, out: Path, resume: bool, overwrite: bool,
             progress: Callable[[int, int, int], None] | None,
             t_start: float) -> SweepSummary:
    _prepare(plan, out, resume, overwrite)
    config, names, samples, size = plan.config, plan.names, plan.samples, plan.chunk_size
    n_chunks = plan.chunks
    rows = [(min(samples, (c + 1) * size) - c * size) * len(names) for c in range(n_chunks)]
    dist = plan.distributions

    def expected(c: int) -> list[tuple[str, ...]]:
        return chunk_keys(draw_samples(plan.seed, c * size, min(samples, (c + 1) * size),
                                       dist), names)

    paths = verified_chunks(out, n_chunks, rows, expected, key=config["digest"])
    todo = [c for c in range(n_chunks) if c not in paths]
    token = hashlib.sha256(json.dumps(config, sort_keys=True).encode()).hexdigest()[:16]
    base = {k: config[k] for k in ("robot", "robot_model", "scenario", "gains", "options",
                                   "w", "seed", "distributions")}
    base["controllers"] = config["sources"]  # the specs a worker loads the classes by
    base.update({k: config[k] for k in ("model", "sil") if k in config})

    def tasks() -> Iterator[dict[str, Any]]:
        for c in todo:
            yield {**base, "chunk": c, "start": c * size,
                   "stop": min(samples, (c + 1) * size), "token": token}

    if plan.executor == "inprocess":
        stream = run_inprocess(tasks())
    elif plan.executor == "processes":
        stream = run_processes(tasks(), int(plan.workers))  # type: ignore[arg-type]
    else:
        stream = run_dask(tasks(), plan.dask_address)
    done = n_chunks - len(todo)
    computed = computed_samples = 0
    simulated = 0.0
    log.info("sweep: %d samples in %d chunks (%d on disk) with %s", samples, n_chunks, done,
             plan.executor)
    # a chunk's file is written (fsynced, renamed) on one thread beside the next chunk's
    # simulation, so the disk's wait is not the sweep's; a failed write is raised at the
    # next chunk or at the end, and an interrupted sweep still waits for the files it has
    writes: list[concurrent.futures.Future[Path]] = []
    with contextlib.closing(stream), concurrent.futures.ThreadPoolExecutor(1) as writer:
        for chunk, chunk_rows in stream:
            if len(chunk_rows) != rows[chunk]:
                raise ConfigError(f"sweep: chunk {chunk} came back with {len(chunk_rows)} "
                                  f"rows, not {rows[chunk]}")
            for w in writes:
                if w.done():
                    w.result()  # a failed write stops the sweep here
            path, data = _chunk_bytes(out, chunk, chunk_rows, key=config["digest"])
            writes.append(writer.submit(_store_chunk, out, chunk, path, data))
            paths[chunk] = path
            done += 1
            computed += 1
            computed_samples += len(chunk_rows) // len(names)
            simulated = time.perf_counter() - t_start
            if progress is not None:
                progress(done, n_chunks, chunk)
    for w in writes:
        w.result()

    ordered = [paths[c] for c in range(n_chunks)]
    files = {"sweep.json": out / "sweep.json", "samples.csv": _concatenate(out, ordered)}
    with open(files["samples.csv"], "rb") as f:
        written = sum(1 for _ in f) - 1
    if written != samples * len(names):
        raise ConfigError(f"sweep: samples.csv has {written} rows, not {samples} samples × "
                          f"{len(names)} controllers; resume again to recompute")
    columns = _columns(ordered, names)
    summary = summarise(columns, samples, config)
    files["summary.json"] = atomic_write_json(out / "summary.json", summary)
    sc, dist, robot = plan.setup.scenario, plan.distributions, plan.robot
    title = (f"{sc.name} · {robot.name} · {samples} samples (seed {plan.seed}) · payload "
             f"U[0, {dist.payload_max:g}] kg, mass ×U[{dist.mass_scale[0]:g}, "
             f"{dist.mass_scale[1]:g}], friction ×logU[{dist.friction_scale[0]:g}, "
             f"{dist.friction_scale[1]:g}]")
    files["boxplots.png"] = boxplots(columns, out / "boxplots.png", title)
    return SweepSummary(out_dir=out, samples=samples, chunks=n_chunks, computed=computed,
                        controllers=tuple(names), stats=summary["controllers"], files=files,
                        elapsed=time.perf_counter() - t_start, executor=plan.executor,
                        computed_samples=computed_samples, simulated=simulated)
