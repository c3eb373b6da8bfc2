"""One colour per run for the figures and the 3-D scene: STSMC is green in both, a set of runs
gets the same colours in the plots' lines and the scene's tool paths and legend."""

from __future__ import annotations

import numpy as np
from matplotlib.colors import to_hex

from arm3dof.controllers import CONTROLLERS
from arm3dof.robots import load_robot
from arm3dof.viz import plots
from arm3dof.viz.colors import run_colors
from arm3dof.viz.scene import SceneTrack, build_scene_html, scene_metadata
from test_plots import make_result
from test_scene import commands


def _law(name: str) -> str:
    return CONTROLLERS[name].display_name()


def test_plots_and_scene_give_a_run_the_same_colour():
    labels = [_law("pid"), _law("stsmc"), "my law", _law("smc")]
    runs = {lab: make_result(lab) for lab in labels}
    fig = plots.plot_positions(runs)
    drawn = {ln.get_label(): to_hex(ln.get_color()) for ln in fig.axes[0].lines
             if not ln.get_label().startswith("reference")}
    arm = load_robot("arm3dof")
    t = np.linspace(0.0, 1.0, 51)
    q = np.zeros((t.size, arm.nv))
    html = build_scene_html(arm, t, [SceneTrack(lab, q) for lab in labels])
    meta = scene_metadata(html)
    assert meta["colors"] == [drawn[lab] for lab in labels] == run_colors(labels)
    assert drawn[_law("stsmc")] == CONTROLLERS["stsmc"].color  # the law's own colour
    assert len(set(meta["colors"])) == len(labels)
    # the tool paths are drawn in those colours too
    path_colors = []
    for obj in commands(html):
        if obj.get("type") == "set_object" and "tool_paths" in obj.get("path", ""):
            path_colors.append(obj["object"]["materials"][0]["color"])
    assert [f"#{c:06x}" for c in path_colors] == meta["colors"]
