"""No mesh file outside the allowed directories is read: not through a package directory
that is a symbolic link out, not a FIFO, a directory or a loop of links (refused at once),
not at all to simulate (the model is built without reading a mesh), not when the scene
re-opens a mesh replaced after loading, not an OBJ's material library, not a COLLADA
file's images.
"""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from _scenes import embedded_meshes, scene_of
from _urdfs import DAE_WITH_IMAGE, STL, mesh, put, urdf_with
from arm3dof import get_controller, load_robot
from arm3dof.exceptions import ConfigError

PY = sys.executable


def test_package_directory_symlink_out_is_refused(tmp_path):
    """``DIR/evil -> elsewhere``: package://evil/... used to be read (and embedded in
    scene.html) because the check was against the link's own target."""
    secret = put(tmp_path / "secret" / "key.stl", STL)
    share = tmp_path / "share"
    share.mkdir()
    (share / "evil").symlink_to(secret.parent)
    urdf = put(tmp_path / "arm" / "arm.urdf", urdf_with(mesh("package://evil/key.stl")))
    with pytest.raises(ConfigError, match=r"package 'evil' is .*share/evil, which resolves to "
                       r".*secret, outside the package directory .*share$"):
        load_robot(urdf=urdf, package_dirs=[share])


@pytest.mark.parametrize("kind", ["fifo", "directory", "loop", "long"])
def test_a_mesh_that_is_no_regular_file_is_refused_at_once(tmp_path, kind):
    import os
    import time

    d = tmp_path / "arm"
    d.mkdir()
    name = "m.stl"
    if kind == "fifo":
        os.mkfifo(d / name)
    elif kind == "directory":
        (d / name).mkdir()
    elif kind == "loop":
        (d / "a").symlink_to(d / "b")
        (d / "b").symlink_to(d / "a")
        name = "a/m.stl"
    else:
        name = "y" * 300 + ".stl"
    urdf = put(d / "arm.urdf", urdf_with(mesh(name)))
    t0 = time.perf_counter()
    with pytest.raises(ConfigError) as info:
        load_robot(urdf=urdf)
    assert time.perf_counter() - t0 < 5
    expect = {"fifo": "is a FIFO; only regular files are read",
              "directory": "is a directory; only regular files are read",
              "loop": "a loop of symbolic links",
              "long": "a path or file name too long"}[kind]
    assert expect in str(info.value) and "\n" not in str(info.value)


def test_simulation_reads_no_mesh(tmp_path):
    """The model is built without reading a mesh (assimp used to read them all at load):
    a mesh that is no mesh at all loads and simulates; the scene skips it, warning."""
    from arm3dof import load_scenario, run_experiment

    d = tmp_path / "arm"
    put(d / "m.stl", b"\x00garbage, not an STL")
    robot = load_robot(urdf=put(d / "arm.urdf", urdf_with(mesh("m.stl"))))
    exp = run_experiment(robot, load_scenario("step").with_options(duration=0.1),
                         [get_controller("pid")])
    assert np.all(np.isfinite(next(iter(exp.results.values())).q))


def test_the_scene_reopens_each_mesh_contained(tmp_path, caplog):
    """A mesh replaced after loading, by a FIFO or a link out of the directory, is not
    read by the scene (no hang: O_NONBLOCK, only a regular file): skipped with a warning."""
    import os

    d = tmp_path / "arm"
    put(d / "m.stl", STL)
    secret = put(tmp_path / "secret.stl", STL.replace("solid t", "solid SECRET"))
    robot = load_robot(urdf=put(d / "arm.urdf", urdf_with(mesh("m.stl"))))
    assert embedded_meshes(scene_of(robot)) == [STL.encode()]  # drawn while in place
    (d / "m.stl").unlink()
    os.mkfifo(d / "m.stl")
    with caplog.at_level("WARNING"):
        scene_of(robot)
    assert "is a FIFO; only regular files are read" in caplog.text
    (d / "m.stl").unlink()
    (d / "m.stl").symlink_to(secret)
    caplog.clear()
    with caplog.at_level("WARNING"):
        text = scene_of(robot)
    assert "outside the allowed directory" in caplog.text
    assert embedded_meshes(text) == []


_OBJ_FIFO = """
import os, sys
import numpy as np
from arm3dof import load_robot
from arm3dof.viz.scene import SceneTrack, build_scene_html
d = sys.argv[1]
robot = load_robot(urdf=os.path.join(d, "pkg", "arm", "arm.urdf"))
t = np.arange(3) * 0.1
text = build_scene_html(robot, t, [SceneTrack("x", np.zeros((3, robot.nq)))],
                        compact_meshes=False)
open(os.path.join(d, "scene.html"), "w").write(text)
"""


def test_an_obj_material_library_is_never_opened(tmp_path):
    """``mtllib ../../x.mtl`` naming a FIFO outside: assimp opened it (and hung); the
    contained loader reads only the OBJ, and embeds it without the mtllib line."""
    import os

    os.mkfifo(tmp_path / "x.mtl")
    obj = "mtllib ../../x.mtl\nv 0 0 0\nv 0.1 0 0\nv 0 0.1 0\nusemtl red\nf 1 2 3\n"
    put(tmp_path / "pkg" / "arm" / "m.obj", obj)
    put(tmp_path / "pkg" / "arm" / "arm.urdf", urdf_with(mesh("m.obj")))
    proc = subprocess.run([PY, "-c", _OBJ_FIFO, str(tmp_path)], capture_output=True,
                          text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert embedded_meshes((tmp_path / "scene.html").read_text()) == [
        obj.replace("mtllib ../../x.mtl\n", "").encode()]


def test_collada_images_are_removed_before_embedding(tmp_path):
    from arm3dof.robots.meshes import load_mesh

    d = tmp_path / "arm"
    path = put(d / "m.dae", DAE_WITH_IMAGE)
    loaded = load_mesh(path, d)
    assert loaded is not None and loaded.format == "dae"
    text = str(loaded.data)
    assert "<image" not in text and "init_from>../" not in text and "<texture" not in text
    assert "<library_geometries>" in text and "<instance_effect" in text  # the rest stays
    np.testing.assert_allclose(loaded.lower, [1.0, 0.0, 0.0])  # the node's <translate>
    np.testing.assert_allclose(loaded.upper, [1.1, 0.1, 0.2])
    # a COLLADA file with a DOCTYPE (entity expansion in the browser) is not drawn
    put(d / "bad.dae", '<?xml version="1.0"?><!DOCTYPE c [<!ENTITY x "y">]><COLLADA/>')
    with pytest.raises(ConfigError, match="DOCTYPE/ENTITY"):
        load_mesh(d / "bad.dae", d)
