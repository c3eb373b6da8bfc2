"""The app's JSON API over the library's public functions (documented in README "App").

:class:`AppAPI` answers the requests the page (or any client) makes; each method takes the
decoded JSON body and returns a JSON-ready dict, or raises an
:class:`~arm3dof.exceptions.Arm3dofError` whose one-line text the server sends back as a
4xx answer. ``simulate`` runs :func:`arm3dof.run_experiment` exactly as ``arm3dof run``
does (same plant, gains, options and backend), so its cost J is the CLI's.

- ``meta()``: robots, scenarios, controllers (gain names and docs), bounds of a request;
- ``setup(body)``: for a robot, scenario and controller, every gain's slider range per
  joint (the law's PSO bounds, :func:`~arm3dof.controllers.gains.tuning_bounds`) and the
  presets (the thesis's where it applies, the defaults, each tune directory's gains);
- ``simulate(body)``: ``{"controller", "cost", "metrics", "t", "q", "v", "u", "q_ref", ...}``;
- downloads and the certificate are in :mod:`.downloads` and :mod:`.certificate`.
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from ..controllers import CONTROLLERS, DEFAULT_CONTROLLER, Controller, get_controller
from ..exceptions import ConfigError
from ..robots import Robot, available_robots, load_robot
from ..scenarios import ResolvedScenario, available_scenarios, load_scenario, resolve_scenario
from .validate import MAX_DURATION, MAX_PERIODS, MAX_SUBSTEPS, RunRequest, check_periods, parse_run

__all__ = ["AppAPI", "finite"]

#: How long a request waits for a free simulation slot before it is answered 503 [s].
SLOT_WAIT = 10.0


def finite(x: Any) -> Any:
    """``x`` (nested lists, dicts, arrays, floats) with NaN and ±inf as None (JSON null)."""
    if isinstance(x, np.ndarray):
        if x.dtype.kind == "f" and np.isfinite(x).all():
            return x.tolist()  # the common case, without a Python pass over every number
        x = x.tolist()
    if isinstance(x, float | np.floating):
        return float(x) if math.isfinite(x) else None
    if isinstance(x, Mapping):
        return {str(k): finite(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [finite(v) for v in x]
    if isinstance(x, np.integer | np.bool_):
        return x.item()
    return x


class Busy(ConfigError):
    """Every simulation slot is taken (answered 503)."""


class AppAPI:
    """The state behind the API: the robots loaded so far, and the simulation slots.

    Args:
        robot: the robot the page opens with (a catalogue name, or one loaded from
            ``--urdf``, which then is the only non-catalogue robot requests may name).
        runs_dir: where tune directories are written and looked for (``runs/`` by default,
            as the CLI).
        slots: simulations run at the same time (others wait up to :data:`SLOT_WAIT`).
    """

    def __init__(self, robot: Robot | str = "arm3dof", runs_dir: Path = Path("runs"),
                 slots: int = 2) -> None:
        self.robots: dict[str, Robot] = {}
        self._robots_lock = threading.Lock()
        if isinstance(robot, str):
            robot = load_robot(robot)
        self.robots[robot.name] = robot
        self.default_robot = robot.name
        self.runs_dir = Path(runs_dir)
        self._slots = threading.BoundedSemaphore(slots)

    # -- look-ups ---------------------------------------------------------------------------
    def robot(self, name: str) -> Robot:
        """A robot by name: the one given at start-up or a catalogue one (loaded once)."""
        with self._robots_lock:
            if name in self.robots:
                return self.robots[name]
            lookup = {n.lower(): n for n in available_robots()}
            key = lookup.get(name.lower(), name)
            if key in self.robots:
                return self.robots[key]
            robot = load_robot(key)  # UnknownRobot names the valid ones
            self.robots[key] = robot
            return robot

    def meta(self) -> dict[str, Any]:
        """What the page's menus offer."""
        robots = [self.default_robot, *[r for r in available_robots()
                                        if r != self.default_robot]]
        return {
            "robot": self.default_robot, "robots": robots,
            "scenarios": available_scenarios(), "controller": DEFAULT_CONTROLLER,
            "controllers": [{"name": n, "label": c.display_name(), "summary": c.summary,
                             "gains": list(c.gain_names), "gain_doc": dict(c.gain_doc),
                             "options": sorted(c.options),
                             "certificate": c.twisting_gains is not None
                             or c.reaching_gain is not None}
                            for n, c in CONTROLLERS.items()],
            "limits": {"duration": MAX_DURATION, "periods": MAX_PERIODS,
                       "substeps": MAX_SUBSTEPS},
        }

    def request(self, body: Any) -> RunRequest:
        return parse_run(body, self.default_robot, DEFAULT_CONTROLLER)

    def resolved(self, req: RunRequest) -> tuple[Robot, ResolvedScenario, type[Controller]]:
        """The robot, the resolved scenario and the controller class of ``req``, checked
        against the run bounds."""
        robot = self.robot(req.robot)
        if ":" in req.controller:  # no FILE.py:Class through the network
            raise ConfigError(f"controller must be a registered name ({', '.join(CONTROLLERS)}"
                              f"), got {req.controller!r}")
        cls = get_controller(req.controller)
        if req.scenario not in available_scenarios():
            load_scenario(req.scenario)  # UnknownName names the shipped ones
            raise ConfigError(f"scenario must be one of {', '.join(available_scenarios())}")
        sc = load_scenario(req.scenario, seed=req.seed)
        times = dict(req.times)
        check_periods(times.get("duration", sc.duration), times.get("h", sc.h),
                      times.get("substeps", sc.substeps))
        sc = sc.with_options(**times)
        return robot, resolve_scenario(robot, sc, req.plant or None), cls

    def gains_spec(self, req: RunRequest, robot: Robot, setup: ResolvedScenario,
                   cls: type[Controller]) -> Any:
        """``req.gains`` as :func:`arm3dof.run_experiment` takes it."""
        if req.gains is None or req.gains == "thesis":
            return req.gains
        if req.gains == "defaults":
            from ..controllers.gains import default_gains

            return {cls.name: default_gains(cls, robot, setup.q0, h=setup.scenario.h,
                                                passes=setup.passes)}
        return {cls.name: req.gains}

    # -- presets and slider ranges ----------------------------------------------------------
    def setup(self, body: Any) -> dict[str, Any]:
        """Slider ranges and presets for a robot, scenario and controller."""
        from ..controllers.gains import default_gains, tuning_bounds
        from ..presets import preset_for

        req = self.request(body)
        robot, setup, cls = self.resolved(req)
        n = robot.nv
        h = setup.scenario.h
        defaults = default_gains(cls, robot, setup.q0, h=h, passes=setup.passes)
        presets: dict[str, dict[str, list[float]]] = {}
        preset = preset_for(robot)
        published = None if preset is None else preset.gains(cls.name)
        if preset is not None and published is not None:
            presets[preset.name] = {g: _per_joint(v, n) for g, v in published.items()}
        presets["defaults"] = {g: _per_joint(v, n) for g, v in defaults.items()}
        presets.update(self.tune_presets(cls, robot))
        lower, upper = tuning_bounds(cls, robot, setup.q0, h=h, passes=setup.passes)
        per_joint = lower.size != cls.vector_size(n)
        sliders = {}
        i = 0
        for g, size in cls.vector_layout(n, per_joint):
            lo = np.broadcast_to(lower[i:i + size], (n,)).astype(float)
            hi = np.broadcast_to(upper[i:i + size], (n,)).astype(float)
            i += size
            values = np.array([p[g] for p in presets.values() if g in p], dtype=float)
            top = np.maximum(hi, values.max(axis=0) if values.size else hi)
            bottom = np.where(lo > 0, lo, top * 1e-3)
            if values.size:
                positive = np.where(values > 0, values, np.inf).min(axis=0)
                bottom = np.minimum(bottom, np.where(np.isfinite(positive), positive, bottom))
            sliders[g] = {"doc": cls.gain_doc.get(g, ""), "lower": bottom.tolist(),
                          "upper": top.tolist(), "pso_lower": lo.tolist(),
                          "pso_upper": hi.tolist(), "shared": size == 1 and n > 1}
        from ..presets import preset_for

        preset = preset_for(robot)
        reported = preset.reported(cls.name, setup.scenario.name) if preset else None
        return {"robot": robot.name, "joints": list(robot.joint_names), "controller": cls.name,
                "label": cls.display_name(), "scenario": setup.scenario.name,
                "describe": setup.describe(), "h": h, "duration": setup.scenario.duration,
                "substeps": setup.scenario.substeps, "sliders": sliders,
                "presets": presets, "reported": finite(reported),
                "options": sorted(cls.options)}

    def tune_presets(self, cls: type[Controller],
                     robot: Robot) -> dict[str, dict[str, list[float]]]:
        """The gains of each tune directory in ``runs_dir`` for ``cls`` on ``robot``."""
        from ..outputs.manifest import read_manifest
        from ..util.tomlfile import read_toml

        out: dict[str, dict[str, list[float]]] = {}
        if not self.runs_dir.is_dir():
            return out
        for gains_file in sorted(self.runs_dir.glob("tune-*/gains.toml"))[-20:]:
            try:
                man = read_manifest(gains_file.parent / "manifest.json")
                if man.get("robot", {}).get("name") != robot.name:
                    continue
                table = read_toml(gains_file).get(cls.name)
                if not isinstance(table, dict) or set(table) != set(cls.gain_names):
                    continue
                out[f"tune: {gains_file.parent.name}"] = {
                    g: _per_joint(table[g], robot.nv) for g in cls.gain_names}
            except Exception:  # a half-written or foreign directory is not a preset
                continue
        return out

    # -- simulation -------------------------------------------------------------------------
    def experiment(self, req: RunRequest, on_divergence: str = "mark") -> Any:
        """Run ``req`` as ``arm3dof run`` does, in one of the simulation slots."""
        from ..studies.experiment import run_experiment

        robot, setup, cls = self.resolved(req)
        gains = self.gains_spec(req, robot, setup, cls)
        if not self._slots.acquire(timeout=SLOT_WAIT):
            raise Busy("the app is busy with other simulations; try again in a moment")
        try:
            return run_experiment(robot, setup, [cls], gains=gains, threads=1,
                                  on_divergence=on_divergence, backend=req.backend,
                                  **req.options)
        finally:
            self._slots.release()

    def simulate(self, body: Any) -> dict[str, Any]:
        """``POST /api/simulate``: one controller's run, its metrics and trajectories."""
        req = self.request(body)
        t0 = time.perf_counter()
        exp = self.experiment(req)
        elapsed = time.perf_counter() - t0
        name = next(iter(exp.results))
        res, m = exp.results[name], exp.metrics[name]
        zoom = _zoom(exp)
        from ..presets import preset_for

        preset = preset_for(exp.robot)
        reported = preset.reported(name, exp.scenario.name) if preset else None
        if reported is not None and reported.get("duration") not in (None,
                                                                     exp.scenario.duration):
            reported = None
        return finite({
            "controller": name, "label": exp.controllers[name].display_name(),
            "cost": m.cost, "w": m.w, "metrics": m.as_dict(),
            "joints": list(exp.robot.joint_names), "gains": exp.gains[name],
            "t": res.t, "q": res.q[0], "v": res.v[0], "u": res.u[0], "q_ref": res.q_ref,
            "e": res.e[0], "s": None if res.s is None else res.s[0],
            "diverged_at": float(res.diverged_at[0]) if res.diverged[0] else None,
            "describe": exp.setup.describe(), "zoom": zoom, "elapsed": elapsed,
            "reported": reported,
        })


def _per_joint(value: Any, n: int) -> list[float]:
    return np.broadcast_to(np.asarray(value, dtype=float).reshape(-1), (n,)).tolist()


def _zoom(exp: Any) -> list[float] | None:
    """The span the figures of ``arm3dof run`` zoom on (the transient), or None."""
    from ..viz.plots.window import transient_window

    dist = exp.scenario.disturbance
    if dist is not None and dist.pulses:  # the transient of a pulse: show the whole run
        return None
    window = transient_window(exp.results, 0)
    return None if window is None else [float(window[0]), float(window[1])]
