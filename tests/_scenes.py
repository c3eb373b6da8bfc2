"""A scene of a robot drawn for the tests, and the mesh files it embeds."""

from __future__ import annotations

import numpy as np


def scene_of(robot) -> str:
    """The scene.html text of ``robot`` at rest for three frames (0.1 s apart)."""
    from arm3dof.viz.scene import SceneTrack, build_scene_html

    t = np.arange(3) * 0.1
    # the file's own bytes embedded (not the compact buffers), to compare with what was read
    return build_scene_html(robot, t, [SceneTrack("x", np.zeros((3, robot.nq)))],
                            compact_meshes=False)


def embedded_meshes(html_text: str) -> list[bytes]:
    """The mesh files a scene embeds (decoded from its meshcat commands)."""
    import base64
    import json
    import re

    import umsgpack

    m = re.search(r"var cmds = (\[.*?\]);", html_text, re.S)
    assert m
    out = []
    for c in json.loads(m.group(1)):
        cmd = umsgpack.unpackb(base64.b64decode(c))
        for g in (cmd.get("object") or {}).get("geometries", []) if isinstance(cmd, dict) \
                else []:
            if g.get("type") == "_meshfile_geometry":
                data = g["data"]
                out.append(data.data if hasattr(data, "data") else data.encode())
    return out
