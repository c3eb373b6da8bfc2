"""The app's downloads: ``gains.toml``, a run directory as a zip, and the 3-D scene.

- :func:`gains_file`: the gains of a request as the TOML table ``--gains`` reads
  (:func:`arm3dof.controllers.gains.gains_toml`);
- :func:`run_zip`: the request run as ``arm3dof run`` runs it and its run directory written
  by the same function (:func:`arm3dof.studies.experiment.write_run`: trajectory.csv,
  metrics.json, manifest.json and the figures; scene.html with ``"scene": true``), zipped;
- :func:`scene_html`: the 3-D scene of the run (:func:`arm3dof.viz.scene.build_scene_html`),
  self-contained and offline, for the page's iframe.
"""

from __future__ import annotations

import io
import shutil
import tempfile
import threading
import zipfile
from pathlib import Path
from typing import Any

from ..exceptions import ConfigError
from .api import AppAPI
from .validate import RunRequest, cli_flags

__all__ = ["gains_file", "run_zip", "scene_html"]

#: One run directory is written at a time (its figures are drawn by matplotlib).
_WRITING = threading.Lock()


def _split(body: Any, key: str) -> tuple[dict[str, Any], Any]:
    if not isinstance(body, dict):
        raise ConfigError("the request body must be a JSON object")
    rest = dict(body)
    return rest, rest.pop(key, None)


def gains_file(api: AppAPI, body: Any) -> str:
    """``gains.toml`` of the request's controller and gains (checked by a construction of
    the law, so that a file the CLI would refuse is never offered)."""
    from ..controllers.gains import gains_toml, resolve_gains
    from ..model.dynamics import Dynamics

    req = api.request(body)
    robot, setup, cls = api.resolved(req)
    table = resolve_gains(cls, robot, setup.q0, api.gains_spec(req, robot, setup, cls),
                          h=setup.scenario.h, passes=setup.passes)
    cls(Dynamics(robot), table)  # InvalidGains: a negative, non-finite or missing gain
    return gains_toml(cls, table, f"{cls.display_name()} gains from arm3dof app on "
                                  f"{robot.name}, scenario {setup.scenario.name}")


def run_zip(api: AppAPI, body: Any) -> bytes:
    """The run directory of the request, zipped (its files at the zip's top level)."""
    from ..studies.experiment import write_run

    rest, scene = _split(body, "scene")
    if scene is not None and not isinstance(scene, bool):
        raise ConfigError(f"scene must be true or false, got {scene!r}")
    req = api.request(rest)
    exp = api.experiment(req)
    tmp = Path(tempfile.mkdtemp(prefix="arm3dof-app-"))
    try:
        with _WRITING:
            files = write_run(exp, tmp / "run", kind="run", scene=bool(scene),
                              command=["arm3dof", "run", req.scenario, "--controller",
                                       exp_name(exp), *cli_flags(req), *gains_flags(req),
                                       *(["--viz", "html"] if scene else [])])
        buf = io.BytesIO()
        with zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED) as zf:
            for path in files:
                zf.write(path, path.name)
        return buf.getvalue()
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def exp_name(exp: Any) -> str:
    return next(iter(exp.results))


def gains_flags(req: RunRequest) -> list[str]:
    """``--gains thesis`` for the preset; given gains (or the defaults, which are the CLI's
    own default off the thesis's presets) are in the manifest's controller record."""
    return ["--gains", "thesis"] if req.gains == "thesis" else []


def scene_html(api: AppAPI, body: Any) -> str:
    """The 3-D scene of the request's run: the arm, the reference as a ghost."""
    from ..studies.experiment import scene_title, scene_tracks
    from ..viz.scene import build_scene_html

    exp = api.experiment(api.request(body))
    first = next(iter(exp.results.values()))
    return build_scene_html(exp.robot, first.t, scene_tracks(exp), q_ref=first.q_ref,
                            title=scene_title(exp))
