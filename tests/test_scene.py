"""Tests of the 3-D scene file (arm3dof.viz.scene), without a browser.

The browser side (rendering, console, network) is in test_browser.py.
"""

from __future__ import annotations

import base64
import json
import re
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin
import pytest
import umsgpack

from arm3dof.exceptions import ConfigError
from arm3dof.robots import load_robot
from arm3dof.viz.scene import (
    SceneTrack,
    build_scene_html,
    find_external_references,
    frame_indices,
    scene_metadata,
    scene_time_range,
    server,
    write_scene_html,
)
from arm3dof.viz.scene.commands import _SceneCommands

H = 0.01
T = 1001  # 10 s at 0.01 s


def synthetic(n: int = T, h: float = H, q0=(5.0, 1.0, 1.0), q1=(6.0, 2.0, 3.0)):
    """q moving linearly from q0 to q1 over (n-1)·h s."""
    t = np.arange(n) * h
    a = np.linspace(0.0, 1.0, n)[:, None]
    q = np.asarray(q0) + a * (np.asarray(q1) - np.asarray(q0))
    return t, q


@pytest.fixture(scope="module")
def arm():
    return load_robot("arm3dof")


@pytest.fixture(scope="module")
def three_track_html(arm) -> str:
    t, q = synthetic()
    tracks = [SceneTrack("PID", q), SceneTrack("SMC", 0.98 * q), SceneTrack("STSMC", 1.01 * q)]
    return build_scene_html(arm, t, tracks, q_ref=np.tile([6.0, 2.0, 3.0], (T, 1)), title="step")


def commands(html_text: str) -> list[dict[str, Any]]:
    """The meshcat commands the scene's loader replays, decoded, in order."""
    m = re.search(r"var cmds = (\[.*?\]);", html_text, re.S)
    assert m, "the scene loader is missing"
    return [umsgpack.unpackb(base64.b64decode(c)) for c in json.loads(m.group(1))]


def f32(ext: Any) -> np.ndarray:
    assert ext.type == 0x17
    return np.frombuffer(ext.data, dtype=np.float32)


def walk(node: dict[str, Any]):
    yield node
    for c in node.get("children", []):
        yield from walk(c)


def colmajor(m: list[float]) -> np.ndarray:
    return np.array(m, dtype=float).reshape(4, 4).T


# --------------------------------------------------------------------------- frames


def test_frame_indices_decimate_to_fps():
    t = np.arange(T) * H
    idx = frame_indices(t, 30.0)
    assert idx.size == 301  # 300 intervals of 1/30 s, both ends included
    assert idx[0] == 0 and idx[-1] == T - 1
    assert np.all(np.diff(idx) > 0)
    assert np.max(np.abs(t[idx] - np.arange(301) / 30.0)) <= H / 2 + 1e-12
    assert frame_indices(t, 10.0).size == 101
    assert frame_indices(t, 100.0).size == T
    assert frame_indices(t, 1000.0).size == T  # never more frames than samples
    assert frame_indices(t, 0.05).tolist() == [0, T - 1]  # the last sample is always shown
    assert frame_indices(t[:1], 30.0).tolist() == [0]


def test_frame_indices_irregular_times():
    t = np.cumsum(np.r_[0.0, np.full(50, 0.003), np.full(50, 0.02)])
    idx = frame_indices(t, 25.0)
    assert idx[0] == 0 and idx[-1] == t.size - 1
    assert np.all(np.diff(t[idx]) > 0)


# --------------------------------------------------------------------------- the file


def test_write_scene_file(tmp_path: Path, arm, capsys):
    t, q = synthetic()
    out = write_scene_html(tmp_path / "sub" / "scene.html", arm, t, [SceneTrack("PID", q)],
                           q_ref=np.tile([6.0, 2.0, 3.0], (T, 1)), title="step <1>")
    assert out == tmp_path / "sub" / "scene.html" and out.is_file()
    assert capsys.readouterr().out == ""  # meshcat prints the server URL: must not leak
    assert [p.name for p in out.parent.iterdir()] == ["scene.html"]  # no temp file left
    text = out.read_text(encoding="utf-8")
    assert scene_time_range(text) == (0.0, 10.0)
    meta = scene_metadata(text)
    assert meta["n_frames"] == T and meta["n_samples"] == T and meta["fps"] == 100.0
    assert 2 * 3 * 2 <= meta["keyframes"] < 2 * 3 * T  # adaptive: 2 tracks x 3 joints
    assert meta["tracks"] == ["PID"] and meta["reference"] is True
    assert "<title>step &lt;1&gt; — arm3dof</title>" in text  # escaped, with the robot
    assert out.stat().st_mode & 0o044  # readable by others, like any written file


def test_scene_is_self_contained(three_track_html: str):
    text = three_track_html
    assert find_external_references(text) == []
    assert not re.search(r"<script[^>]*\bsrc\s*=", text, re.I)
    assert not re.search(r"<link\b", text, re.I)
    assert not re.search(r"@import|@font-face", text, re.I)
    # the only URLs left are XML namespace names inside three.js, which are not fetched
    urls = set(re.findall(r"""https?://[^\s"'<>)\\]+""", text))
    assert urls <= {"http://www.w3.org/1999/xhtml"}, urls
    # meshcat's asynchronous data: fetches are replaced by the ordered loader
    assert "fetch(" not in text.split("var cmds = ")[1]
    assert "MeshCat.Viewer" in text


def test_find_external_references():
    bad = ('<script src="https://cdn.example.com/three.js"></script>'
           '<link rel="stylesheet" href="//fonts.example.com/a.css">'
           "<style>@import url('https://x.example/b.css'); p { background: url(http://y/z.png) }"
           "</style>")
    assert len(find_external_references(bad)) == 4
    ok = 'document.createElementNS("http://www.w3.org/1999/xhtml", "canvas"); <a href="#x">'
    assert find_external_references(ok) == []


def test_commands_and_animation(three_track_html: str, arm):
    cmds = commands(three_track_html)
    types = [c["type"] for c in cmds]
    assert types[-1] == "set_animation" and types.count("set_animation") == 1
    paths = {c["path"] for c in cmds if c["type"] == "set_object"}
    assert {"/meshcat/arms", "/meshcat/ground"} <= paths
    assert {f"/meshcat/tool_paths/track{i}" for i in range(3)} <= paths
    assert {f"/meshcat/reference_paths/track{i}" for i in range(3)} <= paths
    assert {f"/meshcat/labels/track{i}" for i in range(3)} <= paths

    anim = cmds[-1]
    assert anim["options"]["play"] is True and anim["options"]["repetitions"] == 1
    (entry,) = anim["animations"]
    assert entry["path"] == "/meshcat/arms"
    clip = entry["clip"]
    fps = clip["fps"]
    assert fps == 100.0
    n_joints = arm.model.njoints - 1
    assert len(clip["tracks"]) == 2 * n_joints * (3 + 3)  # arms + ghosts, position + quaternion
    for track in clip["tracks"]:
        times = f32(track["times"]) / fps
        assert 2 <= times.size <= T and np.all(np.diff(times) > 0)  # adaptive keyframes
        assert times[0] == 0.0 and times[-1] == pytest.approx(10.0, abs=1e-5)
        width = 3 if track["type"] == "vector3" else 4
        assert f32(track["values"]).size == width * times.size
    # every animated node exists in the object tree, once
    arms = next(c for c in cmds if c["path"] == "/meshcat/arms")
    names = [n.get("name") for n in walk(arms["object"]["object"])]
    for track in clip["tracks"]:
        assert names.count(track["name"].rsplit(".", 1)[0]) == 1


def test_scene_poses_match_pinocchio(arm):
    """joint pose (animated) x geometry node matrix == visual_data.oMg, at every frame."""
    t, q = synthetic(201)
    html_text = build_scene_html(arm, t, [SceneTrack("a", q)], fps=20.0, precision=None)
    cmds = commands(html_text)
    tree = next(c for c in cmds if c["path"] == "/meshcat/arms")["object"]["object"]
    nodes = {n["name"]: n for n in walk(tree)}
    clip = cmds[-1]["animations"][0]["clip"]
    tracks = {tr["name"]: f32(tr["values"]) for tr in clip["tracks"]}
    idx = frame_indices(t, 20.0)
    # the oracle: Pinocchio's own geometry of the (mesh-free) thesis arm's URDF
    model = arm.model
    vmodel = pin.buildGeomFromUrdf(model, str(arm.urdf_path), pin.GeometryType.VISUAL)
    assert [g.name for g in vmodel.geometryObjects] == [v.name for v in arm.visuals]
    data, vdata = model.createData(), pin.GeometryData(vmodel)
    for k in (0, len(idx) // 2, len(idx) - 1):
        pin.updateGeometryPlacements(model, data, vmodel, vdata, q[idx[k]])
        for gi, g in enumerate(vmodel.geometryObjects):
            j = g.parentJoint
            joint = np.eye(4)  # geometries on the base are not animated
            if j > 0:
                pos = tracks[f"a0_j{j}.position"].reshape(-1, 3)[k]
                quat = tracks[f"a0_j{j}.quaternion"].reshape(-1, 4)[k]
                joint = pin.XYZQUATToSE3(np.r_[pos, quat / np.linalg.norm(quat)]).homogeneous
            local = colmajor(nodes[f"a0_g{gi}"]["matrix"])
            world = joint @ local
            expected = vdata.oMg[gi].homogeneous
            assert np.allclose(world[:3, 3], expected[:3, 3], atol=1e-5)
            if type(g.geometry).__name__ == "Cylinder":  # three.js cylinders are along y
                assert np.allclose(world[:3, 1], expected[:3, 2], atol=1e-5)
            else:
                assert np.allclose(world[:3, :3], expected[:3, :3], atol=1e-5)
    # frame 0 is also the static pose (shown before the animation starts)
    j0 = colmajor(nodes["a0_j2"]["matrix"])
    pin.forwardKinematics(model, data, q[0])
    assert np.allclose(j0, data.oMi[2].homogeneous, atol=1e-6)


def test_arms_side_by_side(three_track_html: str):
    cmds = commands(three_track_html)
    tree = next(c for c in cmds if c["path"] == "/meshcat/arms")["object"]["object"]
    offsets = {n["name"]: colmajor(n["matrix"])[:3, 3] for n in tree["children"]}
    ys = [offsets[f"track{i}"][1] for i in range(3)]
    spacing = scene_metadata(three_track_html)["spacing"]
    assert np.allclose(np.diff(ys), spacing) and spacing > 0.5  # the arm reaches 1 m
    assert np.allclose([offsets[f"reference{i}"] for i in range(3)],
                       [offsets[f"track{i}"] for i in range(3)])
    ghost_mats = {m["uuid"]: m for m in
                  next(c for c in cmds if c["path"] == "/meshcat/arms")["object"]["materials"]}
    ghost = [ghost_mats[n["material"]] for n in walk(tree["children"][3]) if "material" in n]
    assert ghost and all(m["transparent"] and m["opacity"] < 0.5 for m in ghost)


def test_size_bounded_and_scales_with_fps(arm):
    t, q = synthetic()
    tracks = [SceneTrack("PID", q), SceneTrack("SMC", 0.9 * q), SceneTrack("STSMC", 1.1 * q)]
    sizes = {fps: len(build_scene_html(arm, t, tracks, q_ref=q, fps=fps,
                                       precision=None).encode())
             for fps in (10.0, 30.0, 60.0)}
    assert sizes[10.0] < sizes[30.0] < sizes[60.0]
    per_fps = (sizes[60.0] - sizes[30.0]) / 30.0
    assert per_fps == pytest.approx((sizes[30.0] - sizes[10.0]) / 20.0, rel=0.1)  # linear
    assert sizes[30.0] < 1_600_000  # 10 s, 3 arms + 3 ghosts at 30 fps
    one = len(build_scene_html(arm, t, tracks[:1], fps=30.0, precision=None).encode())
    assert one < 1_100_000


def test_meshes_embedded_once():
    ur5 = load_robot("ur5")
    t = np.arange(6) * 0.1
    q = np.linspace(0.0, 1.0, 6)[:, None] * np.ones(ur5.nq)
    text = build_scene_html(ur5, t, [SceneTrack("A", q), SceneTrack("B", -q)], q_ref=0.5 * q,
                            compact_meshes=False)
    cmds = commands(text)
    obj = next(c for c in cmds if c["path"] == "/meshcat/arms")["object"]
    files = [g for g in obj["geometries"] if g["type"] == "_meshfile_geometry"]
    assert len(files) == len({v.mesh for v in ur5.visuals}) == 7
    assert {g["format"] for g in files} == {"dae"}
    meshes = [n for n in walk(obj["object"]) if n.get("type") == "Mesh"]
    assert len(meshes) == 4 * 7  # 2 arms + 2 ghosts


def test_stl_meshes_and_other_formats_skipped(tmp_path, caplog):
    xarm = load_robot("xarm7")
    t = np.arange(3) * 0.1
    q = np.zeros((3, xarm.nq))
    cmds = commands(build_scene_html(xarm, t, [SceneTrack("x", q)], compact_meshes=False))
    geoms = next(c for c in cmds if c["path"] == "/meshcat/arms")["object"]["geometries"]
    assert {g["format"] for g in geoms} == {"stl"}
    assert all(g["data"].type == 0x12 for g in geoms)  # bytes, as meshcat sends STL
    # a mesh format the scene cannot draw (assimp's others) is skipped with a warning
    (tmp_path / "a.ply").write_bytes(b"ply\n")
    (tmp_path / "arm.urdf").write_text(
        '<robot name="t"><link name="base"/><link name="a"><inertial><mass value="1"/>'
        '<inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>'
        '<visual><geometry><mesh filename="a.ply"/></geometry></visual></link>'
        '<joint name="j" type="revolute"><parent link="base"/><child link="a"/>'
        '<axis xyz="0 1 0"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>'
        "</robot>")
    arm = load_robot(urdf=tmp_path / "arm.urdf")
    with caplog.at_level("WARNING"):
        cmds = commands(build_scene_html(arm, t, [SceneTrack("x", np.zeros((3, 1)))]))
    assert next(c for c in cmds if c["path"] == "/meshcat/arms")["object"]["geometries"] == []
    assert "visual 'a_0' (mesh a.ply) cannot be drawn; skipped" in caplog.text


def test_single_sample_and_options(arm):
    t, q = synthetic(1)
    text = build_scene_html(arm, t, [SceneTrack("", q)], autoplay=False, loop=True,
                            spacing=2.0)
    assert scene_time_range(text) == (0.0, 0.0)
    anim = commands(text)[-1]
    assert anim["options"]["play"] is False and anim["options"]["repetitions"] == float("inf")
    assert not any(c["path"].startswith("/meshcat/labels") for c in commands(text))


def test_scene_metadata_rejects_other_html():
    with pytest.raises(ValueError, match="not an arm3dof scene"):
        scene_metadata("<html></html>")


# --------------------------------------------------------------------------- the server


class _Recorder:
    """Wraps server._start_visualizer to remember the meshcat server processes started."""

    def __init__(self, monkeypatch) -> None:
        self.procs: list[Any] = []
        original = server._start_visualizer

        def start(*args, **kwargs):
            vis = original(*args, **kwargs)
            self.procs.append(vis.window.server_proc)
            return vis

        monkeypatch.setattr(server, "_start_visualizer", start)


def _gone(proc) -> bool:
    return proc.poll() is not None and proc.returncode is not None


def _no_handler(commands):
    raise AttributeError("no in-process handler")


@pytest.fixture()
def with_server(monkeypatch):
    """Render through a meshcat server process, as when the handler cannot run in process."""
    monkeypatch.setattr(server, "_render_in_process", _no_handler)


def test_a_scene_file_starts_no_server_and_holds_the_servers_commands(tmp_path: Path, arm,
                                                                       monkeypatch):
    """The page made in this process holds what a meshcat server's page holds — the same
    commands, in the same order, and the same viewer — in a page of arm3dof's own."""
    import re

    from arm3dof.viz.scene import page

    rec = _Recorder(monkeypatch)
    t, q = synthetic(101)
    tracks = [SceneTrack("a", q), SceneTrack("b", q[::-1].copy())]
    here = build_scene_html(arm, t, tracks, q_ref=q, title="same")
    assert rec.procs == []  # the commands were kept in this process
    with monkeypatch.context() as m:
        m.setattr(server, "_render_in_process", _no_handler)
        served = build_scene_html(arm, t, tracks, q_ref=q, title="same")
    assert len(rec.procs) == 1 and _gone(rec.procs[0])
    cmds = re.compile(r"var cmds = (\[.*?\]);", re.S)
    assert cmds.search(here) and cmds.search(here).group(1) == cmds.search(served).group(1)
    viewer = server._viewer_js()
    assert here.count(viewer) == served.count(viewer) == 1
    assert page.scene_metadata(here) == page.scene_metadata(served)


def test_a_scene_file_imports_none_of_meshcats_server_and_meshcat_still_imports_whole():
    """meshcat's visualizer (ZeroMQ, IPython, tornado) is not imported for a file; a later
    ``import meshcat`` gets the whole package, with the modules the scene imported."""
    import subprocess
    import sys

    code = """
import sys
import numpy as np
from arm3dof.robots import load_robot
from arm3dof.viz.scene import SceneTrack, build_scene_html
t = np.arange(3) * 0.1
html = build_scene_html(load_robot("arm3dof"), t, [SceneTrack("a", np.zeros((3, 3)))])
heavy = sorted(m for m in ("IPython", "zmq", "tornado", "meshcat.visualizer",
                           "meshcat.servers.zmqserver") if m in sys.modules)
print("heavy", heavy, "meshcat" in sys.modules)
geometry = sys.modules["meshcat.geometry"]
import meshcat
print("whole", hasattr(meshcat, "Visualizer"), meshcat.geometry is geometry)
"""
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout.splitlines()
    assert out == ["heavy [] False", "whole True True"]


def test_in_process_error_writes_nothing(tmp_path: Path, arm, monkeypatch):
    rec = _Recorder(monkeypatch)
    out = tmp_path / "s.html"
    out.write_text("previous")

    def boom(self, path):
        raise RuntimeError("boom mid-way")

    monkeypatch.setattr(_SceneCommands, "animation", boom)
    t, q = synthetic(101)
    with pytest.raises(RuntimeError, match="boom mid-way"):
        write_scene_html(out, arm, t, [SceneTrack("a", q)])
    assert rec.procs == [] and out.read_text() == "previous"
    assert [p.name for p in tmp_path.iterdir()] == ["s.html"]


@pytest.mark.usefixtures("with_server")
def test_server_stopped_after_success(tmp_path: Path, arm, monkeypatch):
    rec = _Recorder(monkeypatch)
    t, q = synthetic(101)
    write_scene_html(tmp_path / "s.html", arm, t, [SceneTrack("a", q)])
    assert len(rec.procs) == 1 and _gone(rec.procs[0])


@pytest.mark.usefixtures("with_server")
def test_server_stopped_after_error(tmp_path: Path, arm, monkeypatch):
    rec = _Recorder(monkeypatch)
    out = tmp_path / "s.html"
    out.write_text("previous")

    def boom(self, path):
        raise RuntimeError("boom mid-way")

    # objects are already sent when the animation is built: fail there
    monkeypatch.setattr(_SceneCommands, "animation", boom)
    t, q = synthetic(101)
    with pytest.raises(RuntimeError, match="boom mid-way"):
        write_scene_html(out, arm, t, [SceneTrack("a", q)])
    assert len(rec.procs) == 1 and _gone(rec.procs[0])
    assert out.read_text() == "previous"  # untouched
    assert [p.name for p in tmp_path.iterdir()] == ["s.html"]


@pytest.mark.usefixtures("with_server")
def test_server_stopped_when_static_html_fails(tmp_path: Path, arm, monkeypatch):
    import meshcat

    rec = _Recorder(monkeypatch)

    def fail(self):
        raise OSError("server went away")

    monkeypatch.setattr(meshcat.Visualizer, "static_html", fail)
    t, q = synthetic(11)
    with pytest.raises(OSError, match="went away"):
        write_scene_html(tmp_path / "s.html", arm, t, [SceneTrack("a", q)])
    assert len(rec.procs) == 1 and _gone(rec.procs[0])
    assert list(tmp_path.iterdir()) == []


# --------------------------------------------------------------------------- bad input


@pytest.fixture()
def no_server(monkeypatch):
    """Fail if a meshcat server is started: bad input must be refused before that."""

    def start(*args, **kwargs):
        raise AssertionError("the server was started for invalid input")

    monkeypatch.setattr(server, "_start_visualizer", start)


@pytest.mark.usefixtures("no_server")
@pytest.mark.parametrize(
    ("change", "match"),
    [
        (dict(q=np.zeros((T, 2))), r"shape \(T, nq\) = \(1001, 3\)"),
        (dict(q=np.zeros((T - 1, 3))), r"got \(1000, 3\)"),
        (dict(q_ref=np.zeros((T, 4))), "q_ref"),
        (dict(t=np.arange(T)[::-1] * H), "strictly increasing"),
        (dict(t=np.r_[0.0, 0.0, np.arange(2, T) * H]), "strictly increasing"),
        (dict(t=np.zeros((T, 1))), "1-D"),
        (dict(t=np.array([])), "non-empty"),
        (dict(fps=0.0), "fps"),
        (dict(fps=-30.0), "fps"),
        (dict(fps=float("nan")), "fps"),
        (dict(fps="fast"), "fps"),
        (dict(tracks=[]), "empty"),
        (dict(tracks=[np.zeros((T, 3))]), "SceneTrack"),
        (dict(tracks=np.zeros((T, 3))), "SceneTrack"),
        (dict(q=np.where(np.arange(T)[:, None] >= 500, np.nan, 0.0) * np.ones(3)),
         r"NaN or infinite from sample 500 \(t = 5 s\)"),
        (dict(spacing=-1.0), "spacing"),
        (dict(title=3), "title"),
    ],
)
def test_bad_input_raises_value_error(tmp_path: Path, arm, change, match):
    t, q = synthetic()
    args = dict(t=t, q=q, q_ref=None, fps=30.0, tracks=None, spacing=None, title="")
    args.update(change)
    tracks = args["tracks"] if args["tracks"] is not None else [SceneTrack("PID", args["q"])]
    with pytest.raises(ValueError, match=match) as info:
        write_scene_html(tmp_path / "s.html", arm, args["t"], tracks, q_ref=args["q_ref"],
                         fps=args["fps"], title=args["title"], spacing=args["spacing"])
    assert isinstance(info.value, ConfigError)
    assert not (tmp_path / "s.html").exists()


def test_scene_track_is_validated_and_read_only():
    q = np.zeros((4, 3))
    tr = SceneTrack("PID", q)
    q[0, 0] = 1.0
    assert tr.q[0, 0] == 0.0  # a copy
    with pytest.raises(ValueError):
        tr.q[0, 0] = 1.0
    with pytest.raises(ValueError, match=r"shape \(T, nq\)"):
        SceneTrack("PID", np.zeros(4))
    with pytest.raises(ValueError, match="label"):
        SceneTrack(3, q)  # type: ignore[arg-type]
