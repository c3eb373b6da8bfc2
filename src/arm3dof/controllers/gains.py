"""Which gains a controller runs with: a preset's, a gains file, or defaults.

:func:`resolve_gains` is the one place that decides. With no gains given, a controller uses
the gains of the arm's preset (:func:`arm3dof.presets.preset_for`: the thesis's on the
thesis arm) where the preset has them for the law, and otherwise its
:meth:`~arm3dof.controllers.base.Controller.default_gains` for the arm, derived from a
:class:`~arm3dof.controllers.base.Design` (:func:`design_for`): the *effective* inertia of
each joint at the start configuration, ``d_j = 1 / (M⁻¹(q0))_jj`` [kg·m²] (the inertia the
joint feels with the others free), the range ``λ_min, λ_max`` of the eigenvalues of
``diag(d)^½ M⁻¹(q) diag(d)^½`` along the path from the start and through the positions
the run's reference passes (:func:`design_path`), the
control period and the torque limits. With the model feed-forward cancelling gravity and
Coriolis terms, diagonal gains proportional to ``d`` give every *lone* joint the same
bandwidth, but the arm's modes respond between ``λ_min`` and ``λ_max`` times as fast: the
fastest must stay stable at the control period (RK4 with a zero-order hold diverges once a
velocity gain times ``λ_max / d`` times ``h`` passes about 2; the defaults keep it at or below
1.5) and the slowest must be fast enough to settle within a run
(:meth:`~arm3dof.controllers.base.Design.pd_rates`). On Kinova and xArm7 (``κ = λ_max/λ_min``
about 120) that leaves a slowest decay rate of about 0.6 1/s at h = 0.01 s. A law may say
when its defaults may not settle an arm (an optional class method ``default_caveat``);
:func:`default_gains` logs that as a warning pointing to ``arm3dof tune``.

PSO bounds (:func:`tuning_bounds`) are the preset's on its arm and otherwise
``bound_factors ×`` the defaults (``[0.2, 5]`` for the built-ins; the upper part of that box
is beyond the stability limit for the derivative-like gains of PID and SMC on strongly
coupled arms, where its particles diverge and cost infinity).

A gains file is TOML with one table per controller name, as :func:`gains_toml` writes and
``arm3dof tune`` leaves in ``gains.toml``::

    [stsmc]
    k1 = [4.2638, 15.0, 18.7927]   # one value (all joints) or one per joint
"""

from __future__ import annotations

import json
import logging
import math
import re
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ..exceptions import Arm3dofError, ConfigError, InvalidGains
from ..model.dynamics import Dynamics
from ..presets import BUILTIN_PRESETS, available_presets, get_preset, preset_for
from ..robots.robot import Robot
from ..util.tomlfile import read_toml
from .base import Controller, Design
from .plugin import PluginError, plugin_where
from .registry import CONTROLLERS, get_controller

__all__ = [
    "default_caveat",
    "default_gains",
    "design_for",
    "design_path",
    "effective_inertia",
    "gains_origin",
    "gains_toml",
    "load_gains",
    "resolve_gains",
    "tuning_bounds",
]

GainsSpec = str | Path | Mapping[str, Mapping[str, Any]] | Sequence[str | Path] | None

log = logging.getLogger(__name__)


def effective_inertia(robot: Robot, q0: np.ndarray) -> np.ndarray:
    """``1 / (M⁻¹(q0))_jj`` per joint [kg·m² or kg], shape (nv,)."""
    m = Dynamics(robot).mass_matrix(np.asarray(q0, dtype=float))[0]
    return 1.0 / np.diag(np.linalg.inv(m))


#: How far along every joint the default design samples the mass matrix when no target is
#: given [rad]: the any-arm step moves every joint by 0.3 rad.
PATH_REACH = 0.3
#: Configurations sampled along the path.
PATH_SAMPLES = 11


def design_path(robot: Robot, q0: np.ndarray, target: np.ndarray | None = None,
                samples: int = PATH_SAMPLES, passes: np.ndarray | None = None) -> np.ndarray:
    """The configurations a default design samples, shape (k, nq), the first ``q0``: the
    straight path from ``q0`` to ``target`` (default: ``q0 + PATH_REACH`` on every joint, the
    direction of the any-arm scenarios), then, when the run's reference is given as
    ``passes`` (k, nq) [rad], the polyline from ``q0`` through its positions, each segment
    cut into ``samples - 1`` pieces; all clipped to the joint limits.

    The passes widen the sampled range where the reference leaves the default path (a step
    from ``[5, 0.5, 1]`` to ``[6, 2, 3]`` rad on the 3-DOF arm: defaults designed on the
    default path alone diverge there), and change nothing where it stays on it."""
    q0 = np.asarray(q0, dtype=float)
    end = q0 + PATH_REACH if target is None else np.asarray(target, dtype=float)
    frac = np.linspace(0.0, 1.0, samples)[:, None]
    path = q0 + frac * (end - q0)
    if passes is not None:
        pts = np.vstack([q0[None, :], np.asarray(passes, dtype=float).reshape(-1, q0.size)])
        keep = np.concatenate([[True], np.any(pts[1:] != pts[:-1], axis=1)])
        pts = pts[keep]
        if len(pts) > 1:
            legs = pts[:-1, None, :] + frac[None, 1:, :] * (pts[1:] - pts[:-1])[:, None, :]
            path = np.vstack([path, legs.reshape(-1, q0.size)])
    lo, hi = robot.lower, robot.upper
    bounded = np.isfinite(lo) & np.isfinite(hi) & (hi > lo)
    return np.where(bounded, np.clip(path, lo, hi), path)


def design_for(robot: Robot, q0: np.ndarray, h: float = 0.01,
               torque_limit: np.ndarray | None = None, wn: float = 10.0,
               target: np.ndarray | None = None, passes: np.ndarray | None = None) -> Design:
    """The :class:`Design` default gains of ``robot`` are derived from.

    The scale is the effective inertia at ``q0``; the coupling range ``λ_min, λ_max`` and the
    largest locked inertia come from the mass matrix along :func:`design_path` (``q0`` to
    ``target``, and through the reference's ``passes`` [rad], (k, nq)); the torque limits
    default to the URDF's positive ``effort`` values.
    """
    q0 = np.asarray(q0, dtype=float)
    minv = np.linalg.inv(Dynamics(robot).mass_matrix(
        design_path(robot, q0, target, passes=passes)))
    d = 1.0 / np.diag(minv[0])
    root = np.sqrt(d)
    lam = np.linalg.eigvalsh(root[None, :, None] * minv * root[None, None, :])
    locked = np.max(np.linalg.inv(minv).diagonal(axis1=1, axis2=2), axis=0)
    if torque_limit is None:
        effort = np.asarray(robot.effort, dtype=float)
        limit = np.where(effort > 0, effort, np.inf) if np.any(effort > 0) else None
    else:
        limit = np.broadcast_to(np.asarray(torque_limit, dtype=float), d.shape).copy()
    return Design(inertia=d, h=float(h), torque_limit=limit, wn=float(wn),
                  lam_min=float(lam.min()), lam_max=float(lam.max()), locked_max=locked)


def _as_lists(gains: Mapping[str, Any]) -> dict[str, list[float]]:
    return {k: [float(x) for x in np.asarray(v, dtype=float).reshape(-1)]
            for k, v in gains.items()}


def default_gains(controller: str | type[Controller], robot: Robot, q0: np.ndarray,
                  wn: float = 10.0, h: float = 0.01,
                  passes: np.ndarray | None = None) -> dict[str, list[float]]:
    """Per-joint default gains of ``controller`` for ``robot`` at ``q0`` (module docstring),
    designed over the reference's ``passes`` [rad], (k, nq), too (:func:`design_path`)."""
    cls = _cls(controller)
    if not cls.gain_names:
        return {}
    design = design_for(robot, q0, h=h, wn=wn, passes=passes)
    try:
        gains = cls.default_gains(design)
    except Arm3dofError:
        raise
    except Exception as exc:  # noqa: BLE001 - a plug-in's code: one line, the cause kept
        raise PluginError(f"controller {plugin_where(cls)}: default_gains() raised "
                          f"{type(exc).__name__}: {exc}") from exc
    if not isinstance(gains, Mapping):
        raise PluginError(f"controller {plugin_where(cls)}: default_gains() must return a "
                          f"dict of gain name -> values, got {type(gains).__name__}")
    caveat = default_caveat(cls, design)
    if caveat:
        log.warning("%s on %s: %s; a smaller control period (--h) or `arm3dof tune %s "
                    "--robot %s` finds gains that settle it", cls.name, robot.name, caveat,
                    cls.source or cls.name, robot.name)
    missing = [g for g in cls.gain_names if g not in gains]
    if missing:
        raise InvalidGains(f"{cls.name}.default_gains() gave no {', '.join(missing)}")
    try:
        return _as_lists(gains)
    except (TypeError, ValueError) as exc:
        raise PluginError(f"controller {plugin_where(cls)}: default_gains() gave a value "
                          f"that is not numbers ({exc})") from exc


def default_caveat(controller: str | type[Controller], design: Design) -> str | None:
    """Why ``controller``'s default gains may not settle the arm of ``design``, or None
    (:meth:`~arm3dof.controllers.base.Controller.default_caveat`)."""
    return _cls(controller).default_caveat(design)


def tuning_bounds(controller: str | type[Controller], robot: Robot,
                  q0: np.ndarray | None = None, per_joint: bool | None = None,
                  h: float = 0.01,
                  passes: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """PSO bounds (lower, upper) of ``controller``'s gain vector on ``robot``.

    The arm's preset's (:meth:`arm3dof.presets.Preset.bounds`) with the preset's vector
    layout; otherwise ``bound_factors ×`` the default gains at ``q0`` (default: the neutral
    pose) and over the reference's ``passes``. ``per_joint`` (default: on any arm without a
    preset) gives every joint its own
    gains.
    """
    cls = _cls(controller)
    preset = preset_for(robot)
    if per_joint is None:
        per_joint = preset is None
    if q0 is None:
        q0 = robot.neutral()
    bounds = None if preset is None or per_joint else preset.bounds(cls.name)
    if bounds is not None:
        lower, upper = (np.asarray(b, dtype=float) for b in bounds)
        return lower, upper
    return cls.default_bounds(design_for(robot, q0, h=h, passes=passes), per_joint)


def _cls(controller: str | type[Controller]) -> type[Controller]:
    return controller if isinstance(controller, type) else get_controller(controller)


def load_gains(spec: str | Path | None, controller: str | type[Controller]) -> dict[str, Any]:
    """The gain table of ``controller`` from a preset (a name of
    :func:`arm3dof.presets.available_presets` such as ``"thesis"``; None: the first built-in)
    or a gains TOML file.

    Raises:
        ConfigError: not a preset and not a file, no table for the controller, or no gains
            for it in the preset.
    """
    cls = _cls(controller)
    if spec is None or _is_preset(spec):
        preset = get_preset(str(spec) if spec is not None else next(iter(BUILTIN_PRESETS)))
        table = preset.gains(cls.name)
        if table is None:
            has = [n for n in preset.controllers if preset.gains(n) is not None]
            raise ConfigError(f"{cls.name} has no {preset.label} preset (the {preset.label} "
                              f"has gains for {', '.join(has)}); pass --gains FILE or use "
                              "its defaults")
        return table
    path = Path(spec)
    if not path.exists():
        raise ConfigError(f"gains: {str(spec)!r} is neither a preset "
                          f"({', '.join(available_presets())}) nor an existing file")
    data = read_toml(path)
    known = {*CONTROLLERS, cls.name}
    unknown = sorted(k for k in data if k not in known or not isinstance(data[k], dict))
    if unknown:  # a typo ([stsmcc]) or a stray key would be ignored otherwise
        raise ConfigError(f"{path}: unknown table(s) or key(s) {unknown}; a gains file holds "
                          f"one table per controller ({', '.join(sorted(known))})")
    if cls.name not in data:
        tables = sorted(k for k in data if isinstance(data[k], dict))
        raise ConfigError(f"{path}: no [{cls.name}] table; it has {tables}")
    table = data[cls.name]
    if not isinstance(table, dict):
        raise ConfigError(f"{path}: [{cls.name}] must be a table of gains")
    return dict(table)


def _numbers(controller: str, gain: str, value: Any) -> list[float]:
    items = value if isinstance(value, list | tuple | np.ndarray) else [value]
    out = []
    for x in np.asarray(items, dtype=object).reshape(-1):
        if isinstance(x, bool) or not isinstance(x, int | float | np.integer | np.floating):
            raise InvalidGains(f"{controller}: gain {gain!r} is not numeric: {value!r}")
        try:
            out.append(float(x))
        except OverflowError:
            out.append(math.inf)
    return out


def _source_path(spec: str | Path) -> Path:
    """A gains file, or a tune directory's ``gains.toml``."""
    path = Path(spec)
    if path.is_dir():
        path = path / "gains.toml"
        if not path.is_file():
            raise ConfigError(f"gains: {spec} is a directory without gains.toml (expected a "
                              "gains file or the directory of `arm3dof tune`)")
    elif not path.exists():
        raise ConfigError(f"gains: {str(spec)!r} is neither a preset "
                          f"({', '.join(available_presets())}) nor an existing file or tune "
                          "directory")
    return path


def _is_preset(spec: str | Path) -> bool:
    """Whether a gains source names a registered preset (not a file)."""
    return isinstance(spec, str) and spec in available_presets()


def _pick(cls: type[Controller], robot: Robot, gains: GainsSpec) -> tuple[Any, str]:
    """The gain table ``gains`` gives ``cls`` (None: its default) and where it comes from."""
    if isinstance(gains, Mapping):
        if cls.name not in gains:
            raise ConfigError(f"no gains given for {cls.name}")
        return gains[cls.name], "given"
    if gains is None:
        return None, ""
    specs = [gains] if isinstance(gains, str | Path) else list(gains)
    for spec in specs:
        if _is_preset(spec) and not (preset := get_preset(str(spec))).matches(robot):
            raise ConfigError(
                f"the {preset.label}'s gains are tuned for the {preset.label}'s arm, not "
                f"{robot.name!r}; pass --gains FILE (e.g. from `arm3dof tune`)")
    if isinstance(gains, str | Path):
        if _is_preset(gains):
            return load_gains(gains, cls), f"the {get_preset(str(gains)).label}'s preset"
        return load_gains(_source_path(gains), cls), str(gains)
    looked = []
    for spec in gains:  # several sources: the first with a table for this law
        if _is_preset(spec):
            preset = get_preset(str(spec))
            if (table := preset.gains(cls.name)) is not None:
                return table, f"the {preset.label}'s preset"
            looked.append(str(spec))
            continue
        path = _source_path(spec)
        if cls.name in read_toml(path):
            return load_gains(path, cls), str(spec)
        looked.append(str(spec))
    return None, f" (no [{cls.name}] table in {', '.join(looked)})" if looked else ""


def resolve_gains(
    controller: str | type[Controller],
    robot: Robot,
    q0: np.ndarray,
    gains: GainsSpec,
    h: float = 0.01,
    *,
    design: Robot | None = None,
    passes: np.ndarray | None = None,
) -> dict[str, list[float]]:
    """The gains ``controller`` uses on ``robot``, as name -> list of numbers.

    Args:
        gains: a mapping controller name -> gains; a preset name (``"thesis"``), a gains
            TOML path or a tune directory (its ``gains.toml``), which must have a table for
            the controller; a sequence of those, of which the first with a table for the
            controller is used (none: its default, as for None); or None: the arm's
            preset's gains when it has them for the controller, else its defaults for the
            arm (:func:`default_gains` at ``q0``, period ``h``).
        design: the robot default gains are designed on (the controllers' model, e.g. an
            identified URDF, ``--model``); presets and files are still chosen for
            ``robot``. Default: ``robot``.
        passes: the positions the run's reference passes [rad], (k, nq)
            (:attr:`arm3dof.scenarios.ResolvedScenario.passes`): defaults are designed
            over them too.

    Raises:
        ConfigError: no gains for this controller, or a preset's gains on another arm.
        InvalidGains: a gain that is not a number.
    """
    cls = _cls(controller)
    table, _ = _pick(cls, robot, gains)
    if table is None:
        preset = preset_for(robot)
        table = None if preset is None else preset.gains(cls.name)
        if table is None:
            table = default_gains(cls, robot if design is None else design, q0, h=h,
                                  passes=passes)
    if not isinstance(table, Mapping):
        raise InvalidGains(f"{cls.name}: the gains must be a table of name = value(s)")
    return {str(g): _numbers(cls.name, str(g), v) for g, v in table.items()}


def check_coverage(controllers: Sequence[type[Controller]], robot: Robot,
                   gains: GainsSpec) -> None:
    """Refuse gain sources (a sequence of files) that hold a table for none of the
    controllers run: a mistake, not a wish for the defaults.

    Raises:
        ConfigError: no source has a table for any of ``controllers``.
    """
    if isinstance(gains, str | Path | Mapping) or gains is None or not controllers:
        return
    found = [_pick(cls, robot, gains)[0] is not None for cls in controllers]
    if not any(found):
        names = ", ".join(f"[{c.name}]" for c in controllers)
        raise ConfigError(f"gains: no {names} table in {', '.join(map(str, gains))}")


def gains_origin(controller: str | type[Controller], robot: Robot, gains: GainsSpec) -> str:
    """Where :func:`resolve_gains` takes ``controller``'s gains from, in words."""
    cls = _cls(controller)
    table, origin = _pick(cls, robot, gains)
    if table is not None:
        return origin
    preset = preset_for(robot)
    default = (f"the {preset.label}'s preset"
               if preset is not None and preset.gains(cls.name) is not None
               else "defaults from the mass matrix")
    return default + origin


def _toml_key(name: str) -> str:
    """``name`` as a TOML key: bare when it may be, else a quoted (JSON-escaped) string."""
    if re.fullmatch(r"[A-Za-z0-9_-]+", name):
        return name
    return json.dumps(name)


def gains_toml(controller: str | type[Controller], gains: Mapping[str, Any],
               comment: str = "") -> str:
    """Gains as a TOML table that ``--gains`` and :func:`load_gains` read."""
    cls = _cls(controller)
    lines = [f"# {line}" for line in comment.splitlines()] if comment else []
    lines.append(f"[{cls.name}]")
    for k, v in gains.items():
        note = f"  # {cls.gain_doc[k]}" if k in cls.gain_doc else ""
        values = np.asarray(v, dtype=float).reshape(-1)
        lines.append(f"{_toml_key(str(k))} = [{', '.join(repr(float(x)) for x in values)}]"
                     f"{note}")
    return "\n".join(lines) + "\n"
