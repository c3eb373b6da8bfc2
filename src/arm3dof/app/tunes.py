"""PSO tunes started from the app: one at a time, in a background thread, with progress.

A tune is planned (and so checked) by :func:`arm3dof.studies.tuning.plan_tuning` in the
request, then run by :func:`~arm3dof.studies.tuning.run_tuning` into a new tune directory
under the app's ``runs_dir`` (the same files as ``arm3dof tune``, so its ``gains.toml``
becomes a preset). Its progress callback records the best J after every iteration, from
which the ETA is extrapolated; a cancel request is honoured at the next iteration's end
(the tune writes its best gains so far, as on Ctrl-C). A second tune while one runs is
refused with :class:`TuneRunning` (HTTP 409).
"""

from __future__ import annotations

import itertools
import threading
import time
from dataclasses import dataclass, field
from typing import Any

from ..exceptions import Arm3dofError, ConfigError
from .api import AppAPI, finite
from .validate import RUN_KEYS, cli_flags, number, parse_run, positive_int

__all__ = ["TUNE_KEYS", "Tune", "TuneRunning", "Tunes"]

#: The keys of ``POST /api/tune`` besides a run request's (gains is not one).
TUNE_KEYS = {"swarm": "particles (1-200)", "iters": "iterations (1-200)",
             "seed": "seed of the swarm", "w": "torque weight of J"}
MAX_SWARM = 200
MAX_ITERS = 200


class TuneRunning(ConfigError):
    """A tune is already running (answered 409)."""


class Cancelled(KeyboardInterrupt):
    """Raised from the progress callback to stop a tune at an iteration's end."""


@dataclass
class Tune:
    """One tune's state, as ``GET /api/tune/ID`` reports it."""

    id: str
    controller: str
    robot: str
    scenario: str
    iters: int
    swarm: int
    out: str
    state: str = "starting"  # starting, running, done, cancelled, failed
    history: list[float] = field(default_factory=list)
    started: float = field(default_factory=time.perf_counter)
    first: float | None = None  # when the first iteration began (after the compile)
    ended: float | None = None
    gains: dict[str, list[float]] | None = None
    cost: float | None = None
    error: str | None = None
    cancel: threading.Event = field(default_factory=threading.Event, repr=False)

    def report(self) -> dict[str, Any]:
        now = self.ended or time.perf_counter()
        done = len(self.history)
        eta = None
        if self.state == "running" and done and self.first is not None:
            eta = (now - self.first) / done * (self.iters - done)
        return finite({
            "id": self.id, "state": self.state, "controller": self.controller,
            "robot": self.robot, "scenario": self.scenario, "iteration": done,
            "iters": self.iters, "swarm": self.swarm, "history": self.history,
            "best": self.history[-1] if self.history else None,
            "elapsed": now - self.started, "eta": eta, "out": self.out,
            "gains": self.gains, "cost": self.cost, "error": self.error})


class Tunes:
    """The app's tunes: at most one running; finished ones stay listed."""

    def __init__(self, api: AppAPI) -> None:
        self.api = api
        self.tunes: dict[str, Tune] = {}
        self._lock = threading.Lock()
        self._ids = itertools.count(1)

    def running(self) -> Tune | None:
        return next((t for t in self.tunes.values()
                     if t.state in ("starting", "running")), None)

    def start(self, body: Any) -> dict[str, Any]:
        """``POST /api/tune``: check and start a tune; its first report."""
        from ..outputs.rundir import claim_out_dir
        from ..studies.tuning import plan_tuning

        if not isinstance(body, dict):
            raise ConfigError("the request body must be a JSON object")
        extra = {k: body[k] for k in TUNE_KEYS if k in body}
        run_body = {k: v for k, v in body.items() if k not in TUNE_KEYS}
        if "gains" in run_body:
            raise ConfigError("a tune searches the gains: give no gains")
        unknown = sorted(set(run_body) - set(RUN_KEYS))
        if unknown:
            raise ConfigError(f"unknown key(s) {unknown}; allowed: "
                              f"{', '.join([*RUN_KEYS, *TUNE_KEYS])}")
        swarm = positive_int(extra, "swarm", MAX_SWARM) or 50
        iters = positive_int(extra, "iters", MAX_ITERS)
        w = number(extra, "w", high=1e3)
        seed = extra.get("seed", 0)
        if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed < 2**32:
            raise ConfigError(f"seed must be an integer in [0, 2**32), got {seed!r}")
        req = parse_run(run_body, self.api.default_robot, self.api.meta()["controller"])
        with self._lock:
            busy = self.running()
            if busy is not None:
                raise TuneRunning(
                    f"a tune is running ({busy.id}: {busy.controller}, iteration "
                    f"{len(busy.history)} of {busy.iters}); wait for it or cancel it "
                    f"(DELETE /api/tune/{busy.id})")
            robot, setup, cls = self.api.resolved(req)
            plan = plan_tuning(robot, setup, cls, swarm=swarm, iters=iters, seed=seed, w=w,
                               backend=req.backend, **req.options)
            out, lock = claim_out_dir(None, f"tune-{cls.name}-{setup.scenario.name}",
                                      root=self.api.runs_dir)
            tune = Tune(f"t{next(self._ids)}", cls.name, robot.name, setup.scenario.name,
                        plan.config.iters, plan.config.swarm, str(out))
            self.tunes[tune.id] = tune
        command = ["arm3dof", "tune", cls.name, "--scenario", req.scenario, *cli_flags(req),
                   "--swarm", str(swarm), "--seed", str(seed),
                   *(["--iters", str(iters)] if iters else []),
                   *(["--w", f"{w:g}"] if w is not None else [])]
        thread = threading.Thread(target=self._run, args=(tune, plan, out, lock, command),
                                  name=f"arm3dof-tune-{tune.id}", daemon=True)
        thread.start()
        return tune.report()

    def _run(self, tune: Tune, plan: Any, out: Any, lock: Any, command: list[str]) -> None:
        from ..studies.tuning import run_tuning

        def progress(iteration: int, best: float) -> None:
            tune.history.append(float(best))
            if tune.cancel.is_set():
                raise Cancelled()

        try:
            with lock:
                plan.prepare()  # the native loop's compile, before the ETA's clock starts
                tune.first = time.perf_counter()
                tune.state = "running"
                if tune.cancel.is_set():
                    raise Cancelled()
                run = run_tuning(plan, out, on_iteration=progress, command=command)
            tune.gains = {k: list(map(float, v)) for k, v in run.result.gains.items()}
            tune.cost = float(run.result.cost)
            tune.state = "done"
        except KeyboardInterrupt:
            tune.state = "cancelled"
            tune.error = "cancelled" + (f" after {len(tune.history)} iterations"
                                        if tune.history else "")
        except Arm3dofError as exc:
            tune.state, tune.error = "failed", str(exc).splitlines()[0]
        except Exception as exc:  # reported to the page, never a dead thread without word
            tune.state, tune.error = "failed", f"{type(exc).__name__}: {exc}".splitlines()[0]
        finally:
            tune.ended = time.perf_counter()

    def get(self, tune_id: str) -> Tune:
        try:
            return self.tunes[tune_id]
        except KeyError:
            raise ConfigError(f"no tune {tune_id!r}; tunes: "
                              f"{', '.join(self.tunes) or 'none'}") from None

    def cancel(self, tune_id: str) -> dict[str, Any]:
        """``DELETE /api/tune/ID``: ask the tune to stop at its next iteration's end."""
        tune = self.get(tune_id)
        tune.cancel.set()
        return tune.report()
