"""Resuming a sweep from its directory alone: every setting comes from ``sweep.json``,
checked (its shape and digest, :mod:`~arm3dof.studies.sweep.config`), and the plug-ins it
names are imported only when the user allows them (:mod:`~arm3dof.studies.sweep.plugins`).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from ...exceptions import ConfigError
from ...robots.fingerprint import fingerprint_digest
from ...robots.robot import Robot
from .chunk import scenario_from_spec
from .config import differences, read_config
from .draws import Distributions
from .plan import SweepPlan, plan_sweep
from .plugins import check_plugins
from .run import SweepSummary, execute_sweep

__all__ = ["plan_from_directory", "resume_sweep", "stored_config"]


def stored_config(out_dir: str | Path) -> dict[str, Any]:
    """The configuration a sweep stored in ``out_dir/sweep.json``, checked.

    Raises:
        ConfigError: no sweep there, or a file that is not a sweep's configuration of this
            version, or one edited after the sweep wrote it.
    """
    path = Path(out_dir) / "sweep.json"
    if not path.is_file():
        raise ConfigError(f"--resume {out_dir}: no sweep there (no sweep.json)")
    return read_config(path)


def _fresh_robot(spec: dict[str, Any]) -> Robot:
    """The robot a stored robot spec names, loaded from its file now (not a worker's cache:
    the file may have changed since)."""
    from ...robots import load_robot

    if "name" in spec:
        return load_robot(spec["name"], lock_joints=spec["lock_joints"])
    return load_robot(urdf=spec["urdf"], package_dirs=spec["package_dirs"],
                      lock_joints=spec["lock_joints"])


def plan_from_directory(out_dir: str | Path, *, executor: str = "inprocess",
                        workers: int | None = None, dask_address: Any = None,
                        controllers: Sequence[str] | None = None,
                        trust_plugins: bool = False) -> SweepPlan:
    """The plan of the sweep in ``out_dir``: the robot, scenario, controllers, gains, options,
    samples, seed, chunks and distributions it was started with; only where it runs
    (``executor``, ``workers``, ``dask_address``) is chosen anew.

    A plug-in the sweep names (``FILE.py:Class``, ``module:Class``) is imported only when
    it is among ``controllers`` (the user's specs) or ``trust_plugins`` is set, and a
    plug-in file only while it has the SHA-256 recorded at the start. The robot is loaded
    again and must have the model the sweep started with.

    Raises:
        ConfigError: one line: a bad ``sweep.json``, a plug-in not allowed (which file would
            run and how to allow it), a changed plug-in file, a controller named that the
            sweep does not use, or a robot whose model changed.
    """
    config = stored_config(out_dir)
    unknown = [n for n in (controllers or ()) if ":" not in n
               and n.strip().lower() not in (*config["controllers"], "all")]
    if unknown:
        raise ConfigError(f"--resume {out_dir}: the sweep does not use {unknown[0]} (its "
                          f"controllers: {', '.join(config['controllers'])})")
    check_plugins(config["sources"], config["plugins"], controllers, trust_plugins,
                  str(out_dir))
    try:
        robot = _fresh_robot(config["robot"])
        if fingerprint_digest(robot.model, limits=True) != config["robot_model"]:
            spec = config["robot"]
            raise ConfigError(
                f"cannot resume the sweep in {out_dir}: the robot "
                f"{spec.get('urdf', spec.get('name'))} now has another model than the sweep "
                "started with (masses, inertias, kinematics, limits or friction); its chunks "
                "would mix two arms: start a new sweep")
        scenario = scenario_from_spec(config["scenario"])
        options: dict[str, Any] = {}
        for opts in config["options"].values():
            options.update(opts)
        d = config["distributions"]
        dist = Distributions(payload_max=d["payload_max"], mass_scale=tuple(d["mass_scale"]),
                             friction_scale=tuple(d["friction_scale"]))
        plan = plan_sweep(robot, scenario, config["sources"], config["samples"],
                          config["seed"], executor=executor,  # type: ignore[arg-type]
                          workers=workers, dask_address=dask_address,
                          chunk_size=config["chunk_size"], distributions=dist,
                          gains=config["gains"], controller_options=options,
                          model=config["model"]["urdf"] if "model" in config else None,
                          sil=config["sil"]["dir"] if "sil" in config else None)
    except ConfigError:
        raise
    except (KeyError, TypeError, AttributeError, IndexError, ValueError, OverflowError) as exc:
        raise ConfigError(f"{Path(out_dir) / 'sweep.json'}: not a sweep's configuration "
                          f"({type(exc).__name__}: {exc}); start a new sweep") from None
    diff = differences(config, plan.config)
    if diff:
        raise ConfigError(f"cannot resume the sweep in {out_dir}: it was started with other "
                          f"{'; '.join(diff)} (see {Path(out_dir) / 'sweep.json'})")
    return plan


def resume_sweep(out_dir: str | Path, *, executor: str = "inprocess",
                 workers: int | None = None, dask_address: Any = None,
                 progress: Callable[[int, int, int], None] | None = None,
                 controllers: Sequence[str] | None = None,
                 trust_plugins: bool = False) -> SweepSummary:
    """Finish the sweep in ``out_dir`` with the settings it was started with
    (:func:`plan_from_directory`: its plug-ins only when named in ``controllers`` or with
    ``trust_plugins``)."""
    plan = plan_from_directory(out_dir, executor=executor, workers=workers,
                               dask_address=dask_address, controllers=controllers,
                               trust_plugins=trust_plugins)
    return execute_sweep(plan, out_dir, resume=True, progress=progress)
