"""A tuning study: PSO over a controller's gains on a resolved scenario, written to a
directory that ``--resume`` continues and ``report`` reads.

:func:`plan_tuning` checks everything (controller, bounds, swarm, iterations, weight, robust
plants, the work as a product) before anything is created; :func:`run_tuning` runs the
swarm with checkpoints and writes ``gains.toml``, ``history.csv``, ``metrics.json`` (the
tuned run, and the arm's preset's beside it) and ``manifest.json``::

    from arm3dof import load_robot, load_scenario
    from arm3dof.studies.tuning import plan_tuning, run_tuning
    plan = plan_tuning(load_robot("ur5"), load_scenario("step"), "smc", swarm=10, iters=3)
    run = run_tuning(plan, Path("runs/tune-smc"))
"""

from __future__ import annotations

import dataclasses
import io
import logging
import math
import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..controllers import Controller, get_controller
from ..controllers.gains import gains_toml, resolve_gains, tuning_bounds
from ..exceptions import Arm3dofError, ConfigError, OutputError
from ..identify.controller_model import controller_model
from ..model.mismatch import PlantChange
from ..outputs.atomic import atomic_write_bytes, atomic_write_json, atomic_write_text, write_csv
from ..outputs.lock import locked
from ..outputs.manifest import build_manifest, controller_record
from ..presets import preset_for
from ..robots.robot import Robot
from ..scenarios import ResolvedScenario, Scenario, resolve_scenario
from ..simulate import control_steps
from ..util.tomlfile import read_toml
from .budget import MAX_EVALUATIONS, MAX_WORK, check_work
from .experiment import Experiment, run_experiment
from .objectives import StudyObjective
from .pareto import Front, pareto_front, plot_front, write_front
from .pso import TuneConfig, TuneResult, load_checkpoint, read_checkpoint, tune

log = logging.getLogger(__name__)

__all__ = ["MAX_EVALUATIONS", "MAX_WORK", "TuningPlan", "TuningRun", "plan_tuning",
           "run_tuning"]

#: Most particles of a swarm (each iteration simulates the whole swarm as one batch).
MAX_SWARM = 1_000


@dataclass(frozen=True)
class TuningPlan:
    """A checked tuning run, not yet started.

    Attributes:
        setup: the resolved scenario every particle runs.
        cls: the controller class.
        config: swarm, iterations, seed, bounds, w (what a checkpoint must match).
        plants: robust tuning's sampled plants (empty: the scenario's plant).
        statistic: ``"mean"`` or a quantile of the plants' costs.
        options: controller options (law, switching, eps, torque_limit, anti_windup).
        threads, backend: how the swarm is simulated. model: the controllers' model
            (``--model``) when it is not the robot, else None.

    The configuration's ``objectives`` (J and any of ``tv``, ``peak``) are archived for a
    Pareto front, and ``certified`` keeps the swarm inside the certified super-twisting
    region (:mod:`arm3dof.studies.objectives`).
    """

    setup: ResolvedScenario
    cls: type[Controller]
    config: TuneConfig
    plants: tuple[PlantChange, ...] = ()
    statistic: str | float = "mean"
    options: dict[str, Any] = field(default_factory=dict)
    threads: int | None = None
    backend: str = "auto"
    model: Robot | None = None
    built: StudyObjective | None = field(default=None, repr=False, compare=False)

    @property
    def evaluations(self) -> int:
        """Simulations the run will do."""
        return self.config.swarm * self.config.iters * max(1, len(self.plants))

    @property
    def work(self) -> int:
        """Joint-steps the run will integrate (simulations × periods × substeps × joints)."""
        sc = self.setup.scenario
        return (self.evaluations * control_steps(sc.duration, sc.h) * sc.substeps
                * self.setup.robot.nv)

    def prepare(self) -> None:
        """Load (compiling once per machine, law and arm) the native loop the swarm will run,
        so that a progress estimate started afterwards does not count the compile."""
        self.objective().prepare((np.asarray(self.config.lower)
                                  + np.asarray(self.config.upper)) / 2)

    def objective(self) -> StudyObjective:
        """The swarm cost, built once by :func:`plan_tuning` (a plan made by hand builds a
        new one on each call)."""
        if self.built is not None:
            return self.built
        return StudyObjective(self.setup.robot, self.setup, self.cls, self.config.w,
                              threads=self.threads, backend=self.backend, plants=self.plants,
                              statistic=self.statistic, objectives=self.config.objectives,
                              certified=self.config.certified, model=self.model, **self.options)


@dataclass(frozen=True)
class TuningRun:
    """A finished (or interrupted) tuning run.

    Attributes:
        out: its directory. result: the PSO result (best gains, cost, history).
        tuned: the scenario run with the best gains. published: with the gains of the
            arm's preset for the law (:func:`arm3dof.presets.preset_for`), or None.
        on_bounds: ``(gain, entry index from 0, "lower" | "upper")`` of the best gains that
            sit on a bound of the search box (the optimum may lie outside it);
            :func:`bound_words` names them.
        files: names written in ``out``.
        front: with several objectives, the Pareto front (its knee is gains.toml).
        violation: with ``certified``, how far the written gains are outside the certified
            region (0: inside).
        default_cost: where the arm's preset has no gains for the law, J of the law's
            default gains as the swarm measures it (what the tuned J compares with), or None.
        preset_label: the label of the preset ``published`` ran with ("" without one).
    """

    out: Path
    result: TuneResult
    tuned: Experiment
    published: Experiment | None
    on_bounds: tuple[tuple[str, int, str], ...]
    files: tuple[str, ...]
    front: Front | None = None
    violation: float | None = None
    default_cost: float | None = None
    preset_label: str = ""


def _bounds(spec: Any, cls: type[Controller], setup: ResolvedScenario,
            per_joint: bool) -> tuple[np.ndarray, np.ndarray]:
    if spec is None:
        sc = setup.scenario
        return tuning_bounds(cls, setup.robot, setup.q0, per_joint, h=sc.h, passes=setup.passes)
    if isinstance(spec, str | Path):
        table = read_toml(Path(spec))
        try:
            return (np.asarray(table["lower"], dtype=float),
                    np.asarray(table["upper"], dtype=float))
        except (KeyError, TypeError, ValueError):
            raise ConfigError(f"{spec}: needs lower = [...] and upper = [...]") from None
    try:
        lower, upper = spec
        return np.asarray(lower, dtype=float), np.asarray(upper, dtype=float)
    except (TypeError, ValueError):
        raise ConfigError("bounds must be (lower, upper) or a TOML file") from None


def plan_tuning(
    robot: Robot,
    scenario: Scenario | ResolvedScenario,
    controller: str | type[Controller],
    *,
    swarm: int = 50,
    iters: int | None = None,
    seed: int = 0,
    bounds: Any = None,
    w: float | None = None,
    threads: int | None = None,
    backend: str = "auto",
    plants: Sequence[PlantChange] = (),
    statistic: str | float = "mean",
    plant: PlantChange | dict[str, Any] | None = None,
    objectives: tuple[str, ...] = ("J",),
    certified: bool = False,
    samples: int = 0,
    model: Any = None,
    **options: Any,
) -> TuningPlan:
    """Check a tuning run and build its swarm cost once (nothing is created or simulated).

    The work is bounded as a product before anything is drawn or built: simulations
    (swarm × iterations × plants, :data:`MAX_EVALUATIONS`), joint-steps (× control periods
    × substeps × joints, :data:`MAX_WORK`), plants and recorded values per batch, and the
    archive of a Pareto run.

    Args:
        robot, scenario: the arm and the scenario (resolved here, with ``plant`` overrides).
        controller: controller spec or class.
        swarm: particles. iters: iterations (default: the law's ``iterations``). seed: of
            the swarm.
        bounds: (lower, upper) of the gain vector, a TOML file with ``lower``/``upper``, or
            None: the thesis's on its arm, else ``bound_factors ×`` the law's defaults.
        w: torque weight of J (default: the law's ``cost_weight``).
        plants: robust tuning: sampled plant changes, each particle's cost is the
            ``statistic`` ("mean" or a quantile) of its J over them.
        samples: robust tuning: draw this many plants (:mod:`arm3dof.studies.sweep`'s
            distributions, with ``seed``) once the run's work is checked, instead of
            ``plants``.
        objectives: J and any of ``tv``, ``peak``: a Pareto front of the evaluated points.
        certified: penalise gains outside the certified super-twisting region.
        model: the controllers' model (a URDF path or a robot with ``robot``'s joints,
            :mod:`arm3dof.identify.controller_model`); every plant stays ``robot``'s.
        options: controller options (law, switching, eps, torque_limit, anti_windup).

    Raises:
        ConfigError: any value out of range (the message says the range).
    """
    cls = controller if isinstance(controller, type) else get_controller(controller)
    ctrl_model = controller_model(robot, model)
    setup = resolve_scenario(robot, scenario, plant)
    if setup.scenario.open_loop:
        raise ConfigError(f"scenario {setup.scenario.name!r} is open loop: nothing to tune")
    for what, value, top in (("swarm", swarm, MAX_SWARM), ("iterations", iters, None)):
        if value is None:
            continue
        if isinstance(value, bool) or not isinstance(value, int) or value < 1:
            raise ConfigError(f"{what} must be >= 1 (an integer), got {value!r}")
        if top is not None and value > top:
            raise ConfigError(f"a swarm of {value} particles is too large; at most {top}")
    if w is not None and not (isinstance(w, int | float) and math.isfinite(w) and w >= 0):
        raise ConfigError(f"the torque weight w must be a finite number >= 0, got {w}")
    per_joint = preset_for(robot) is None
    lower, upper = _bounds(bounds, cls, setup, per_joint)
    expected = cls.vector_size(robot.nv, per_joint)
    if lower.shape != (expected,) or upper.shape != (expected,):
        names = ", ".join(f"{g}[{s}]" for g, s in cls.vector_layout(robot.nv, per_joint))
        raise ConfigError(f"bounds have {lower.size} and {upper.size} entries; {cls.name} for "
                          f"{robot.nv} joints has {expected} ({names})")
    if samples and plants:
        raise ConfigError("give robust plants or a number of samples to draw, not both")
    if isinstance(samples, bool) or not isinstance(samples, int) or samples < 0:
        raise ConfigError(f"samples must be an integer >= 0, got {samples!r}")
    k = samples or len(plants)
    config = TuneConfig(
        controller=cls.name,
        scenario=setup.scenario.name + (f" robust:{k}:{statistic}" if k else ""),
        swarm=swarm, iters=cls.iterations if iters is None else iters, seed=seed,
        lower=tuple(map(float, lower)), upper=tuple(map(float, upper)),
        w=float(cls.cost_weight if w is None else w), objectives=tuple(objectives),
        certified=bool(certified),
    )
    check_work(config, setup, k)
    if samples:  # drawn only once the work is bounded (--samples 1e20 drew until memory ran out)
        from .sweep.draws import draw_samples

        plants = tuple(s.change for s in draw_samples(seed, 0, samples))
    plan = TuningPlan(setup, cls, config, tuple(plants), statistic, dict(options), threads,
                      backend, None if ctrl_model is robot else ctrl_model)
    # bad options or statistic fail here, before anything is written; the run uses this one
    return dataclasses.replace(plan, built=plan.objective())


def _on_bounds(plan: TuningPlan, vector: np.ndarray) -> tuple[tuple[str, int, str], ...]:
    cfg = plan.config
    lower, upper = np.asarray(cfg.lower), np.asarray(cfg.upper)
    span = np.maximum(upper - lower, 1e-300)
    hits = []
    i = 0
    for g, size in plan.cls.vector_layout(plan.setup.robot.nv, plan.objective().per_joint):
        for j in range(size):
            if upper[i] > lower[i]:
                if (vector[i] - lower[i]) <= 1e-6 * span[i]:
                    hits.append((g, j, "lower"))
                elif (upper[i] - vector[i]) <= 1e-6 * span[i]:
                    hits.append((g, j, "upper"))
            i += 1
    return tuple(hits)


def bound_words(plan: TuningPlan, hits: Sequence[tuple[str, int, str]]) -> list[str]:
    """``TuningRun.on_bounds`` in words: a gain with one entry per joint is named by the
    joint's name (as the metrics tables name joints), ``kp[joint3]``; a gain shared by the
    joints by its name alone; any other layout by its entry's index from 0."""
    robot = plan.setup.robot
    sizes = dict(plan.cls.vector_layout(robot.nv, plan.objective().per_joint))
    names = robot.joint_names
    out = []
    for g, j, side in hits:
        size = sizes.get(g, 0)
        where = (f"{g}[{names[j]}]" if size == robot.nv and j < len(names)
                 else g if size == 1 else f"{g}[{j}]")
        out.append(f"{where} on its {side} bound")
    return out


def check_resume(plan: TuningPlan, out: Path) -> None:
    """Refuse to resume ``out`` unless its checkpoint is whole (its checksum) and was
    started on the same problem as ``plan``: the configuration and everything the costs
    depend on (:meth:`~arm3dof.studies.pso.Objective.identity`: the robot's model bytes,
    scenario, plant, controller, options, arm3dof's version...).

    Raises:
        ConfigError: no readable checkpoint there, a damaged one, or one of another
            problem (the message names what differs).
    """
    ckpt = out / "checkpoint.npz"
    if not ckpt.is_file():
        raise ConfigError(f"--resume {out}: no checkpoint.npz there")
    load_checkpoint(ckpt, plan.config, len(plan.config.lower), plan.objective().identity())


def run_tuning(
    plan: TuningPlan,
    out: Path,
    *,
    resume: bool = False,
    on_iteration: Callable[[int, float], None] | None = None,
    command: Sequence[str] = (),
    report: bool = False,
    plots: bool = False,
) -> TuningRun:
    """Run the planned tuning in ``out`` (see the module docstring).

    ``plots`` also writes ``convergence.png`` and the tuned gains' figure set over the
    thesis gains' (``positions.png``, ...: about 3 s of matplotlib for the thesis arm, which
    is most of a tuning run's time now); ``report`` writes ``report.html`` and implies
    ``plots``.

    A ``KeyboardInterrupt`` writes the best gains so far to ``gains.toml`` (the checkpoint
    of the last complete iteration stays for ``resume``) and is re-raised.

    Raises:
        ConfigError: ``out`` cannot be written, or a resume that does not match.
    """
    out = Path(out)
    with locked(out):  # one writer (re-entrant: the CLI holds it already)
        if resume:
            check_resume(plan, out)
        created = not os.path.lexists(out)
        try:
            out.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise OutputError(f"cannot write the output directory {out}: {exc}") from None
        try:
            return _run_tuning(plan, out, resume, on_iteration, command, report,
                               plots or report)
        except BaseException:
            if created and out.is_dir() and not any(out.iterdir()):
                out.rmdir()  # it failed before writing anything: leave nothing behind
            raise


def _run_tuning(plan: TuningPlan, out: Path, resume: bool,
                on_iteration: Callable[[int, float], None] | None, command: Sequence[str],
                report: bool, plots: bool) -> TuningRun:
    objective = plan.objective()
    cfg, name = plan.config, plan.cls.name
    ckpt = out / "checkpoint.npz"
    archive_path = out / "archive.npy"
    many = len(cfg.objectives) > 1
    objective.archive = ([np.load(archive_path)] if resume and many and archive_path.is_file()
                         else [])

    complete = [len(objective.archive)]  # archived batches of the complete iterations

    def iteration(it: int, best: float) -> None:
        complete[0] = len(objective.archive)
        if on_iteration is not None:
            on_iteration(it, best)

    def save(it: int) -> None:
        if many:  # every evaluated point, saved with the checkpoint of its iteration
            buf = io.BytesIO()
            np.save(buf, np.vstack(objective.archive[:complete[0]]))
            atomic_write_bytes(archive_path, buf.getvalue())

    try:
        result = tune(objective, cfg, checkpoint=ckpt, resume=resume, on_iteration=iteration,
                      on_save=save)
    except KeyboardInterrupt:
        if ckpt.exists():
            partial = read_checkpoint(ckpt, objective, cfg)
            atomic_write_text(out / "gains.toml", gains_toml(
                plan.cls, partial.gains,
                f"best gains so far: interrupted after {partial.iterations} of {cfg.iters} "
                f"iterations, J = {partial.cost:.6g}\nresume with: arm3dof tune {name} "
                f"--resume {out}"))
        raise
    sc = plan.setup.scenario
    comment = (f"{plan.cls.display_name()} gains tuned by PSO on {sc.name}: J = "
               f"{result.cost:.6g} (w = {cfg.w:g}), swarm {cfg.swarm}, {cfg.iters} "
               f"iterations, seed {cfg.seed}")
    front = None
    files = ["gains.toml", "history.csv", *(["convergence.png"] if plots else []),
             "metrics.json", "manifest.json", "checkpoint.npz"]
    if many:
        front, chosen = _write_front(plan, objective, out)
        result = dataclasses.replace(result, gains=chosen, vector=front.points[front.knee])
        knee = ", ".join(f"{n} = {v:.6g}" for n, v in zip(front.names,
                                                          front.values[front.knee],
                                                          strict=True))
        comment = (f"{plan.cls.display_name()} gains: the knee of the Pareto front of "
                   f"{' / '.join(front.names)} ({front.values.shape[0]} non-dominated of "
                   f"{front.evaluated.shape[0]} evaluated; {knee}) on {sc.name}, swarm "
                   f"{cfg.swarm}, {cfg.iters} iterations, seed {cfg.seed}")
        files += ["pareto.csv", "pareto.png", "archive.npy"]
    atomic_write_text(out / "gains.toml", gains_toml(plan.cls, result.gains, comment))
    write_csv(out / "history.csv", ["iteration", "best_cost", "mean_cost"],
              ([i + 1, b, m] for i, (b, m) in enumerate(zip(result.history, result.mean_cost,
                                                             strict=True))))
    if plots:
        from ..viz.plots import plot_convergence, save_figure

        save_figure(plot_convergence(list(result.history), title=f"PSO convergence · "
                                     f"{plan.cls.display_name()} · {sc.name}"),
                    out / "convergence.png")
    opts = {**plan.options, "model": plan.model}
    tuned = run_experiment(plan.setup.robot, plan.setup, [plan.cls],
                           gains={name: result.gains}, on_divergence="mark", **opts)
    rows = {"tuned": tuned.metrics[name].as_dict()}
    published = defaults = None  # the reference runs (defaults: only drawn, --plots)
    preset = preset_for(plan.setup.robot)
    if preset is not None and preset.gains(name) is not None:
        published = run_experiment(plan.setup.robot, plan.setup, [plan.cls],
                                   on_divergence="mark", **opts)
        rows["thesis_gains"] = published.metrics[name].as_dict()  # the key report reads
    default_cost = None
    if published is None:  # no preset here: the law's default gains are what J compares with
        default_cost = _default_cost(plan, objective)
        if plots and default_cost is not None:
            defaults = run_experiment(plan.setup.robot, plan.setup, [plan.cls],
                                      on_divergence="mark", **opts)
    atomic_write_json(out / "metrics.json", rows)
    figures: list[str] = []
    if plots:
        from ..viz.plots import write_figure_set

        label = plan.cls.display_name()
        runs = {f"{label} · tuned": tuned.results[name]}
        if published is not None and preset is not None:
            runs[f"{label} · {preset.label}'s gains"] = published.results[name]
        elif defaults is not None:
            runs[f"{label} · default gains"] = defaults.results[name]
        figures = [p.name for p in write_figure_set(runs, out)]
    res = tuned.results[name]
    reported = None if preset is None else preset.reported(name, sc.name)
    record = controller_record(plan.cls, result.gains, tuned.options["per_controller"][name],
                               reported=reported, backend=res.backend,
                               backend_note=res.backend_note)
    tune_info = {k: (list(v) if isinstance(v, tuple) else v) for k, v in vars(cfg).items()}
    tune_info.update({"statistic": plan.statistic, "robust_samples": len(plan.plants),
                      "best_cost": result.cost, "iterations_done": result.iterations,
                      "default_gains_cost": default_cost})
    atomic_write_json(out / "manifest.json", build_manifest(
        "tune", plan.setup, {name: record},
        options={"threads": plan.threads, "backend": plan.backend, **{
            k: v for k, v in tuned.options.items() if k == "model"}}, command=command,
        extra={"tune": tune_info}, preset=preset))
    files += figures
    violation = None
    if cfg.certified:
        best = objective.run(np.atleast_2d(result.vector))
        violation = float(objective.violation(best, 1)[0])
    if report:
        from ..report import write_report

        write_report(out)
        files.append("report.html")
    return TuningRun(out, result, tuned, published, _on_bounds(plan, result.vector),
                     tuple(files), front, violation, default_cost,
                     preset.label if published is not None and preset is not None else "")


def _default_cost(plan: TuningPlan, objective: StudyObjective) -> float | None:
    """J of the law's defaults (designed on the model) as the swarm measures it, or None
    (a plug-in whose defaults fail: said once, the tuned gains are written all the same)."""
    setup = plan.setup
    try:
        gains = resolve_gains(plan.cls, setup.robot, setup.q0, None, h=setup.scenario.h,
                              design=plan.model, passes=setup.passes)
        return objective.cost_of(gains)
    except Arm3dofError as exc:
        log.warning("no default-gains J to compare with: %s", exc)
        return None


def _write_front(plan: TuningPlan, objective: StudyObjective,
                 out: Path) -> tuple[Front, dict[str, list[float]]]:
    """pareto.csv and pareto.png of everything evaluated; the knee's gains."""
    from ..viz.plots import save_figure

    front = pareto_front(np.vstack(objective.archive), plan.config.objectives)
    per_joint = preset_for(plan.setup.robot) is None
    layout = plan.cls.vector_layout(plan.setup.robot.nv, per_joint)
    columns = [f"{g}{j + 1}" if size > 1 else g for g, size in layout for j in range(size)]
    write_front(front, out / "pareto.csv", columns)
    save_figure(plot_front(front, f"Pareto front · {plan.cls.display_name()} · "
                                  f"{plan.setup.scenario.name}"), out / "pareto.png")
    gains = plan.cls.gains_from_vector(front.points[front.knee], plan.setup.robot.nv,
                                       per_joint)
    return front, {k: [float(x) for x in v[0]] for k, v in gains.items()}
