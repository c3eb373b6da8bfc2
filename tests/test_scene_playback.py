"""The scene's playback and size work, without a browser: adaptive keyframes (played back
within the tolerance), compact meshes (the triangles Pinocchio loaded, 16-bit), the ground
under the lowest point with pedestals, the title with the robot, the page's controls and
options, the Scene object, and the live server (stopped on every way out).

The browser side of the controls is in test_browser.py.
"""

from __future__ import annotations

import base64
import json
import re
import signal
import threading
import time
import urllib.request
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin
import pytest
import umsgpack

from arm3dof.exceptions import ConfigError
from arm3dof.robots import load_robot
from arm3dof.viz.scene import (
    Scene,
    SceneTrack,
    build_scene,
    build_scene_html,
    scene_metadata,
    serve_scene,
    write_scene_html,
)
from arm3dof.viz.scene.compact import compact_mesh
from arm3dof.viz.scene.keyframes import _slerp, keep_keyframes


def commands(html_text: str) -> list[dict[str, Any]]:
    m = re.search(r"var cmds = (\[.*?\]);", html_text, re.S)
    assert m
    return [umsgpack.unpackb(base64.b64decode(c)) for c in json.loads(m.group(1))]


def arms_object(html_text: str) -> dict[str, Any]:
    return next(c for c in commands(html_text) if c.get("path") == "/meshcat/arms")["object"]


def walk(node: dict[str, Any]):
    yield node
    for c in node.get("children", []):
        yield from walk(c)


def step(n: int = 1001, h: float = 0.01, q0=(5.0, 1.0, 1.0), q1=(6.0, 2.0, 3.0),
         settle: float = 2.0):
    """A smooth step from q0 to q1 over ``settle`` s, then at rest."""
    t = np.arange(n) * h
    s = np.clip(t / settle, 0.0, 1.0)[:, None]
    q = np.asarray(q0) + (3 * s**2 - 2 * s**3) * (np.asarray(q1) - np.asarray(q0))
    return t, q


@pytest.fixture(scope="module")
def arm():
    return load_robot("arm3dof")


@pytest.fixture(scope="module")
def ur5():
    return load_robot("ur5")


# --------------------------------------------------------------------------- keyframes


def _play(t, keep, pos, quat, at):
    """three.js's playback of the kept keys at the times ``at``."""
    tk = t[keep]
    out_p, out_q = [], []
    for x in at:
        i = min(max(int(np.searchsorted(tk, x, side="right")) - 1, 0), len(tk) - 2)
        s = np.array([(x - tk[i]) / (tk[i + 1] - tk[i])])
        a, b = keep[i], keep[i + 1]
        out_p.append(pos[a] + s[0] * (pos[b] - pos[a]))
        out_q.append(_slerp(quat[a], quat[b], s)[0])
    return np.array(out_p), np.array(out_q)


def test_keyframes_play_back_within_the_tolerance(arm):
    t, q = step(settle=1.5)
    q = q + 0.02 * np.sin(40 * t)[:, None] * (t < 0.8)[:, None]  # a fast wiggle early on
    model, data = arm.model, arm.model.createData()
    pos = np.zeros((t.size, 3))
    quat = np.zeros((t.size, 4))
    for k in range(t.size):
        pin.forwardKinematics(model, data, q[k])
        pos[k] = data.oMi[3].translation
        quat[k] = pin.Quaternion(data.oMi[3].rotation).coeffs()
    for k in range(1, t.size):
        if np.dot(quat[k], quat[k - 1]) < 0:
            quat[k] *= -1
    tol, lever = 1e-3, 1.0
    keep = keep_keyframes(t, pos, quat, tol, lever)
    assert keep[0] == 0 and keep[-1] == t.size - 1 and np.all(np.diff(keep) > 0)
    assert 10 < keep.size < 0.6 * t.size
    assert np.sum(t[keep] > 1.6) <= 2  # at rest: nothing between the ends
    assert np.sum(t[keep] < 0.8) > 0.5 * keep.size  # the wiggle keeps its frames
    p, qq = _play(t, keep, pos, quat, t)
    err = np.linalg.norm(p - pos, axis=1) + lever * 2 * np.arccos(
        np.clip(np.abs(np.sum(qq * quat, axis=1)), 0, 1))
    assert err.max() <= tol * (1 + 1e-6)
    assert keep_keyframes(t, pos, quat, 0.0, lever).size == t.size
    assert keep_keyframes(t[:2], pos[:2], quat[:2], tol, lever).tolist() == [0, 1]


def test_adaptive_keyframes_shrink_the_scene(arm):
    t, q = step()
    tracks = [SceneTrack("A", q), SceneTrack("B", 0.99 * q)]
    every = build_scene(arm, t, tracks, q_ref=np.tile(q[-1], (t.size, 1)), precision=None)
    adaptive = build_scene(arm, t, tracks, q_ref=np.tile(q[-1], (t.size, 1)))
    assert every.metadata["keyframes"] == 4 * 3 * t.size  # 2 arms + 2 ghosts, 3 joints
    assert adaptive.metadata["keyframes"] < 0.25 * every.metadata["keyframes"]
    assert adaptive.size < every.size
    anim = commands(adaptive.html)[-1]["animations"][0]["clip"]
    ghost = [tr for tr in anim["tracks"] if tr["name"].startswith("r")]
    assert all(len(tr["times"].data) // 4 == 2 for tr in ghost)  # a constant reference


# --------------------------------------------------------------------------- compact meshes


def test_compact_mesh_keeps_the_files_triangles(ur5):
    pytest.importorskip("collada")  # trimesh reads Collada with pycollada
    from arm3dof.viz.scene.compact import _parse

    for v in ur5.visuals:
        assert v.mesh is not None
        parsed = _parse("dae", Path(v.mesh).read_text(encoding="utf-8"))
        assert parsed is not None
        verts, tris = parsed
        got = compact_mesh(verts, tris)
        assert got is not None
        data, dequant = got
        attrs = data["data"]["attributes"]
        p16 = np.frombuffer(attrs["position"]["array"].data, dtype=np.int16).reshape(-1, 3)
        n8 = np.frombuffer(attrs["normal"]["array"].data, dtype=np.int8).reshape(-1, 3)
        index = np.frombuffer(data["data"]["index"]["array"].data, dtype=np.uint16)
        assert data["data"]["index"]["type"] == "Uint16Array" and index.max() < len(p16)
        pos = (np.c_[p16 / 32767.0, np.ones(len(p16))] @ dequant.T)[:, :3]
        step16 = dequant[0, 0] / 32767.0
        used = verts[np.unique(tris)]
        assert np.allclose(pos.min(axis=0), used.min(axis=0), atol=step16)
        assert np.allclose(pos.max(axis=0), used.max(axis=0), atol=step16)
        # the file's triangles, less those quantisation leaves without an area
        assert 0.99 * len(tris) <= len(index) // 3 <= len(tris)
        tri_pos = pos[index.reshape(-1, 3)].mean(axis=1)
        from scipy.spatial import cKDTree

        gap, _ = cKDTree(verts[tris].mean(axis=1)).query(tri_pos)
        assert gap.max() < 2 * step16
        assert np.allclose(np.linalg.norm(n8 / 127.0, axis=1), 1.0, atol=0.02)
        # shared vertices: far fewer than three per triangle
        assert len(p16) < 1.5 * len(index) // 3
    assert _parse("dae", "<not collada/>") is None  # kept as the file's text


def test_compact_meshes_shrink_a_mesh_scene(ur5):
    pytest.importorskip("collada")
    t = np.arange(6) * 0.1
    q = np.linspace(0.0, 1.0, 6)[:, None] * np.ones(ur5.nq)
    files = build_scene(ur5, t, [SceneTrack("A", q)], q_ref=0.5 * q, compact_meshes=False)
    small = build_scene(ur5, t, [SceneTrack("A", q)], q_ref=0.5 * q)
    assert small.size < 0.3 * files.size
    obj = arms_object(small.html)
    assert len(obj["geometries"]) == 7  # each mesh once, for the arm and its ghost
    assert {g["type"] for g in obj["geometries"]} == {"BufferGeometry"}
    assert small.metadata["compact_meshes"] is True
    # a mesh node's matrix = placement · meshScale · dequantisation: the same world box
    by_uuid = {g["uuid"]: g for g in obj["geometries"]}
    for node in walk(obj["object"]):
        if node.get("type") == "Mesh" and node["name"].startswith("a0_g"):
            assert by_uuid[node["geometry"]]["data"]["attributes"]["position"]["normalized"]


# --------------------------------------------------------------------------- ground, title


def test_ur5_stands_on_the_grid(ur5):
    t = np.arange(101) * 0.01
    q1 = np.array([0.3, 0.3, 0.3, 0.3, 0.3, 0.3])
    q = np.linspace(0.0, 1.0, t.size)[:, None] * q1
    text = build_scene_html(ur5, t, [SceneTrack("STSMC", q)], q_ref=np.tile(q1, (t.size, 1)),
                            title="ur5 · step")
    cmds = commands(text)
    grid = next(c for c in cmds if c.get("path") == "/meshcat/ground")["object"]
    zs = np.frombuffer(grid["geometries"][0]["data"]["attributes"]["position"]["array"].data,
                       dtype=np.float32).reshape(-1, 3)[:, 2]
    assert np.ptp(zs) == 0.0
    # every geometry vertex of the arm, at every frame, is above the grid
    from arm3dof.viz.scene.compact import _parse

    model, data = ur5.model, ur5.model.createData()
    meshes = [(v, _parse("dae", Path(v.mesh).read_text(encoding="utf-8")))
              for v in ur5.visuals if v.mesh is not None]
    lowest = np.inf
    for k in range(0, t.size, 10):
        pin.forwardKinematics(model, data, q[k])
        for v, parsed in meshes:
            assert parsed is not None
            world = data.oMi[v.parent_joint].homogeneous @ v.placement
            pts = parsed[0] * np.asarray(v.scale)
            lowest = min(lowest, float((pts @ world[:3, :3].T + world[:3, 3])[:, 2].min()))
    assert lowest < -0.1  # the UR5 reaches below its base here
    assert zs[0] <= lowest + 1e-6
    pedestal = next(c for c in cmds if c.get("path") == "/meshcat/pedestals/track0")
    assert pedestal["object"]["geometries"][0]["type"] == "CylinderGeometry"
    assert "<title>ur5 · step</title>" in text
    assert scene_metadata(text)["robot"] == "ur5"


def test_arm_above_its_base_needs_no_pedestal(arm):
    t, q = step(201)
    cmds = commands(build_scene_html(arm, t, [SceneTrack("A", q)]))
    assert not any(c.get("path", "").startswith("/meshcat/pedestals") for c in cmds)


def test_title_names_the_robot(arm):
    t, q = step(11)
    text = build_scene_html(arm, t, [SceneTrack("A", q)], title="step")
    assert "<title>step — arm3dof</title>" in text
    assert 'class="robot">robot arm3dof · 3 joints<' in text
    text = build_scene_html(arm, t, [SceneTrack("A", q)])
    assert "<title>arm3dof — arm3dof</title>" in text


# --------------------------------------------------------------------------- page, options


def test_controls_and_speed_in_the_page(arm):
    t, q = step(101)
    text = build_scene_html(arm, t, [SceneTrack("A", q)], speed=0.3)
    meta = scene_metadata(text)
    assert meta["speed"] == 0.3 and meta["speeds"] == [0.1, 0.25, 0.3, 0.5, 1.0]
    for ident in ("arm3dof-controls", "arm3dof-play", "arm3dof-slider", "arm3dof-speed",
                  "arm3dof-time"):
        assert f'id="{ident}"' in text
    assert '<option value="0.3" selected>0.3×</option>' in text
    assert 'max="1"' in text  # the slider spans the run [s]
    assert scene_metadata(build_scene_html(arm, t, [SceneTrack("A", q)]))["speed"] == 0.25


@pytest.mark.parametrize("kw, match", [
    ({"speed": 0}, "speed"), ({"speed": -1}, "speed"), ({"speed": "fast"}, "speed"),
    ({"speed": 20}, "speed"), ({"precision": -1e-3}, "precision"),
    ({"precision": "fine"}, "precision"),
])
def test_bad_options_rejected_before_the_server(arm, monkeypatch, kw, match):
    from arm3dof.viz.scene import server

    monkeypatch.setattr(server, "_start_visualizer", lambda *a, **k: pytest.fail("server started"))
    t, q = step(11)
    with pytest.raises(ConfigError, match=match):
        build_scene_html(arm, t, [SceneTrack("A", q)], **kw)


def test_scene_object(arm, tmp_path: Path):
    t, q = step(101)
    scene = build_scene(arm, t, [SceneTrack("A", q)], title='a "quoted" <b>')
    assert isinstance(scene, Scene)
    frame = scene._repr_html_()
    assert frame.startswith("<iframe ") and "srcdoc=" in frame
    assert "<script" not in frame  # the page is escaped inside the attribute
    assert 'title="a &quot;quoted&quot; &lt;b&gt;"' in frame
    import html as html_lib

    srcdoc = re.search(r'srcdoc="([^"]*)"', frame)
    assert srcdoc and html_lib.unescape(srcdoc.group(1)) == scene.html
    path = scene.save(tmp_path / "sub" / "scene.html")
    assert path.read_text(encoding="utf-8") == scene.html
    assert scene.metadata["tracks"] == ["A"] and scene.size == len(scene.html.encode())
    assert "Scene('arm3dof'" in repr(scene)
    # write_scene_html is the same scene, written
    out = write_scene_html(tmp_path / "w.html", arm, t, [SceneTrack("A", q)])
    assert scene_metadata(out.read_text(encoding="utf-8"))["n_frames"] == 101


# --------------------------------------------------------------------------- live server


@pytest.fixture()
def live_scene(arm, monkeypatch):
    """serve_scene with the server process remembered (to check it is stopped)."""
    from arm3dof.viz.scene import live as live_mod

    procs = []
    original = live_mod._start_visualizer

    def start(*args, **kwargs):
        vis = original(*args, **kwargs)
        procs.append(vis.window.server_proc)
        return vis

    monkeypatch.setattr(live_mod, "_start_visualizer", start)
    t, q = step(201)

    def make(**kw):
        return serve_scene(arm, t, [SceneTrack("A", q)], q_ref=np.tile(q[-1], (t.size, 1)),
                           **kw), procs

    make.procs = procs  # type: ignore[attr-defined]
    return make


def test_live_scene_serves_the_viewer_and_stops(live_scene):
    live, procs = live_scene(speed=0.5)
    try:
        assert live.running and len(procs) == 1 and live.pid == procs[0].pid
        assert live.url.startswith("http://127.0.0.1:")
        page = urllib.request.urlopen(live.url, timeout=20).read()
        assert b"MeshCat" in page
        assert live.metadata["speed"] == 0.5 and live.metadata["keyframes"] > 0
        live.replay()
    finally:
        live.close()
    assert procs[0].poll() is not None and not live.running
    live.close()  # again: nothing to do
    with pytest.raises(RuntimeError, match="closed"):
        live.replay()


def test_live_scene_stopped_by_ctrl_c_and_with_block(live_scene, monkeypatch):
    from arm3dof.viz.scene import live as live_mod

    live, procs = live_scene()

    def interrupt(_):
        raise KeyboardInterrupt

    monkeypatch.setattr(live_mod, "_sleep", interrupt)
    assert live.wait() == "interrupted"
    assert procs[0].poll() is not None
    monkeypatch.setattr(live_mod, "_sleep", time.sleep)
    with live_scene()[0] as live2:
        assert live2.running
    assert not live2.running
    live3, procs3 = live_scene()
    assert live3.wait(timeout=0.3) == "timeout" and procs3[-1].poll() is not None


def test_live_scene_stopped_by_sigterm(live_scene):
    before = signal.getsignal(signal.SIGTERM)
    live, procs = live_scene()
    timer = threading.Timer(0.5, lambda: signal.raise_signal(signal.SIGTERM))
    timer.start()
    try:
        assert live.wait(timeout=20) == "terminated"
    finally:
        timer.cancel()
    assert procs[0].poll() is not None
    assert signal.getsignal(signal.SIGTERM) == before  # the previous handler is back


def test_live_scene_server_stopped_when_sending_fails(live_scene, monkeypatch):
    from arm3dof.viz.scene.commands import _SceneCommands

    def boom(self, vis):
        raise RuntimeError("send failed")

    monkeypatch.setattr(_SceneCommands, "send", boom)
    with pytest.raises(RuntimeError, match="send failed"):
        live_scene()
    assert len(live_scene.procs) == 1 and live_scene.procs[0].poll() is not None


def test_stl_meshes_compacted_and_unparsable_ones_kept(monkeypatch):
    from arm3dof.viz.scene import compact

    xarm = load_robot("xarm7")
    t = np.arange(3) * 0.1
    q = np.zeros((3, xarm.nq))
    small = build_scene(xarm, t, [SceneTrack("x", q)])
    full = build_scene(xarm, t, [SceneTrack("x", q)], compact_meshes=False)
    assert {g["type"] for g in arms_object(small.html)["geometries"]} == {"BufferGeometry"}
    assert small.size < 0.6 * full.size
    monkeypatch.setattr(compact, "_parse", lambda fmt, data: None)
    kept = arms_object(build_scene_html(xarm, t, [SceneTrack("x", q)]))["geometries"]
    assert {g["type"] for g in kept} == {"_meshfile_geometry"}  # the file as meshcat read it


def test_same_input_same_bytes(arm, ur5):
    import uuid

    from arm3dof.viz.scene import geometry

    for robot in (arm, ur5):
        t = np.arange(11) * 0.1
        q = np.linspace(0.0, 1.0, 11)[:, None] * np.full(robot.nq, 0.3)
        tracks = [SceneTrack("A", q), SceneTrack("B", 0.9 * q)]
        a = build_scene_html(robot, t, tracks, q_ref=q, title="same")
        b = build_scene_html(robot, t, tracks, q_ref=q, title="same")
        assert a == b
        obj = arms_object(a)
        uuids = [g["uuid"] for g in obj["geometries"]] + [m["uuid"] for m in obj["materials"]]
        uuids += [n["uuid"] for n in walk(obj["object"])]
        assert len(uuids) == len(set(uuids))  # still unique
    assert geometry.uuidlib is uuid  # put back


def test_compact_normals_sharp_edges_and_busy_vertices():
    from arm3dof.viz.scene.compact import _corner_normals

    # a cube: three faces meet at 90° at every corner, so no normal is averaged
    v = np.array([[x, y, z] for x in (0, 1) for y in (0, 1) for z in (0, 1)], dtype=float)
    faces = [(0, 1, 3), (0, 3, 2), (4, 6, 7), (4, 7, 5), (0, 4, 5), (0, 5, 1),
             (2, 3, 7), (2, 7, 6), (0, 2, 6), (0, 6, 4), (1, 5, 7), (1, 7, 3)]
    n = _corner_normals(v, np.array(faces))
    assert np.allclose(np.abs(n).max(axis=2), 1.0)  # axis-aligned: the faces' own normals
    data, _ = compact_mesh(v, np.array(faces))
    assert len(data["data"]["attributes"]["position"]["array"].data) // 6 == 24  # split
    # a finely cut disc: its centre is shared by 5000 faces, handled without blowing up
    k = 5000
    ang = np.linspace(0, 2 * np.pi, k, endpoint=False)
    disc = np.vstack([[0.0, 0.0, 0.0], np.c_[np.cos(ang), np.sin(ang), np.zeros(k)]])
    fan = np.array([[0, 1 + i, 1 + (i + 1) % k] for i in range(k)])
    assert np.allclose(np.abs(_corner_normals(disc, fan)[..., 2]), 1.0)
