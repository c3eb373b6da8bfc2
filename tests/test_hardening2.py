"""Hardening, second pass (issue 14): one section per class of defect.

1. no input to a public array function ends the process (arrays checked at the boundary);
2. no file outside the allowed directories is read (meshes, their references, run dirs);
3. every size a user controls is bounded before work starts;
4. outputs never replace a link, device, FIFO, ``.``, ``..`` or an ancestor of the working
   directory, and a second writer to the same ``--out`` is refused;
5. a resumed sweep or tuning run verifies what it finds on disk;
6. what used to be a traceback is one line;
7. nonsense that used to be accepted is refused.

The CLI cases run ``arm3dof.cli.main`` in-process (``capfd`` sees fd 2 too) and check one
line on stderr, the exit code and (for refused input) an unchanged working directory; the
fuzz tests of the CLI and of URDF mutations are in ``tests/test_fuzz_cli.py``.
"""

from __future__ import annotations

import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from arm3dof import Friction, Step, get_controller, load_robot, simulate
from arm3dof.cli import main
from arm3dof.exceptions import ConfigError
from arm3dof.model.batch import PlantBatch
from arm3dof.model.dynamics import Dynamics

PY = sys.executable
FUZZ = settings(max_examples=120, deadline=None, derandomize=True, database=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much,
                                       HealthCheck.function_scoped_fixture])

ARM = load_robot("arm3dof")
DYN = Dynamics(ARM)
N = ARM.nv


def one_error_line(capfd) -> str:
    """The single ``arm3dof: error:`` line on stderr (and nothing on stdout)."""
    out, err = capfd.readouterr()
    lines = err.strip().splitlines()
    assert "Traceback" not in err, err
    assert len(lines) == 1, err
    assert lines[0].startswith("arm3dof: error: "), err
    return lines[0]


def snapshot(root: Path) -> dict[str, bytes | None]:
    out: dict[str, bytes | None] = {}
    for p in sorted(root.rglob("*")):
        out[str(p.relative_to(root))] = None if p.is_dir() or not p.is_file() \
            else p.read_bytes()
    return out


# -- 1. no abort: every array checked at the boundary -----------------------------------------
DTYPES = [np.float64, np.float32, np.float16, np.longdouble, np.int64, np.int8, np.uint8,
          np.bool_, np.complex128, object, "U3", "S3", "datetime64[s]"]


@st.composite
def arrays(draw, rows: int | None = None) -> object:
    """Arrays of any dtype, shape, order, alignment and writeability, and non-arrays."""
    kind = draw(st.sampled_from(["array", "list", "scalar", "none", "text"]))
    if kind == "none":
        return None
    if kind == "text":
        return draw(st.text(max_size=4))
    if kind == "scalar":
        return draw(st.one_of(st.floats(), st.integers(-10, 10), st.booleans()))
    shape = draw(st.sampled_from([(N,), (1, N), (2, N), (0, N), (N, 1), (1, N + 1), (),
                                  (2, 2, N), (3, N)]))
    if rows is not None and draw(st.booleans()):
        shape = (rows, N)
    if kind == "list":
        return np.zeros(shape).tolist()
    dtype = draw(st.sampled_from(DTYPES))
    base = np.zeros(shape, dtype=float)
    value = draw(st.sampled_from([0.0, 1.0, np.nan, np.inf, -1e308]))
    base[...] = value
    try:
        with np.errstate(invalid="ignore", over="ignore"):
            arr = base.astype(dtype)
    except (TypeError, ValueError):
        arr = base
    layout = draw(st.sampled_from(["c", "f", "strided", "readonly", "unaligned"]))
    if layout == "f":
        arr = np.asfortranarray(arr)
    elif layout == "strided" and arr.ndim == 2:
        big = np.zeros((arr.shape[0] * 2, arr.shape[1] * 2), dtype=arr.dtype)
        arr = big[::2, ::2]
    elif layout == "readonly":
        arr = arr.copy()
        arr.flags.writeable = False
    elif layout == "unaligned" and arr.dtype == np.float64 and arr.size:
        buf = np.zeros(arr.size * 8 + 1, dtype=np.uint8)
        arr = np.frombuffer(buf.data, dtype=np.float64, count=arr.size, offset=1) \
            .reshape(arr.shape)
    return arr


def _call(fn, *args, **kwargs):
    """Call ``fn``: a result, or a ConfigError naming the argument; nothing else."""
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no ComplexWarning or RuntimeWarning either
        try:
            return fn(*args, **kwargs)
        except ConfigError as exc:
            first = str(exc).split()[0]
            assert first in {"q", "v", "tau", "a", "w", "out", "q0", "v0", "wrap"} or \
                str(exc) == "the initial state must be finite", exc
            return None


@FUZZ
@given(which=st.sampled_from(["aba", "rnea", "coriolis_times"]), pos=st.integers(0, 2),
       bad=arrays(rows=2))
def test_dynamics_inputs_never_abort(which, pos, bad):
    args = [np.zeros((2, N)), np.zeros((2, N)), np.zeros((2, N))]
    args[pos] = bad
    result = _call(getattr(DYN, which), *args)
    if result is not None:
        assert result.dtype == np.float64 and result.shape[1] == N


@FUZZ
@given(which=st.sampled_from(["aba", "rnea"]), out=arrays(rows=2))
def test_dynamics_out_never_aborts(which, out):
    """The issue's abort: ``aba(q, v, tau, out=np.zeros((2, 3), np.float32))``."""
    q = np.zeros((2, N))
    result = _call(getattr(DYN, which), q, q, q, out=out)
    if result is not None and out is not None:
        assert result is out


@FUZZ
@given(which=st.sampled_from(["gravity", "mass_matrix"]), bad=arrays())
def test_dynamics_single_argument_never_aborts(which, bad):
    _call(getattr(DYN, which), bad)


def test_the_issues_abort_is_an_error_naming_out():
    with pytest.raises(ConfigError, match="out must have dtype float64, got float32"):
        DYN.aba(np.zeros(3), np.zeros(3), np.zeros(3), out=np.zeros((1, 3), np.float32))
    with pytest.raises(ConfigError, match="out must have shape"):
        DYN.aba(np.zeros(3), np.zeros(3), np.zeros(3), out=np.zeros((2, 3), np.float32)
                .astype(float))
    with pytest.raises(ConfigError, match="out must not share memory"):
        q = np.zeros((1, 3))
        DYN.aba(q, q, q, out=q)


def test_the_issues_abort_in_a_fresh_interpreter():
    code = ("import numpy as np\nfrom arm3dof import Dynamics, load_robot\n"
            "Dynamics(load_robot('arm3dof')).aba(np.zeros(3), np.zeros(3), np.zeros(3), "
            "out=np.zeros((2, 3), np.float32))\n")
    proc = subprocess.run([PY, "-c", code], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 1, proc.stderr  # an exception, not SIGABRT (-6)
    assert "ConfigError: out must have dtype float64" in proc.stderr


@FUZZ
@given(bad=arrays(rows=2))
def test_plant_batch_inputs_never_abort(bad):
    batch = PlantBatch([ARM.model, ARM.model])
    _call(batch.aba, bad, np.zeros((2, N)), np.zeros((2, N)))


STSMC = get_controller("stsmc")


@FUZZ
@given(what=st.sampled_from(["q0", "v0", "wrap"]), bad=arrays(rows=2))
def test_simulate_inputs_never_abort(what, bad):
    gains = {g: np.ones((2, N)) for g in STSMC.gain_names}
    ctrl = STSMC(DYN, gains)
    kwargs = {"q0": np.zeros(N), "v0": None, "wrap": None, what: bad}
    _call(simulate, DYN, ctrl, Step(np.full(N, 0.1)), duration=0.05, h=0.01, **kwargs)


def test_simulate_refuses_nonsense_options():
    ctrl = STSMC(DYN, dict(STSMC.thesis_gains or {}))
    ref = Step(np.full(N, 0.1))
    with pytest.raises(ConfigError, match="on_divergence must be one of auto, raise, mark"):
        simulate(DYN, ctrl, ref, np.zeros(N), duration=0.05, on_divergence="explode")
    with pytest.raises(ConfigError, match="wrap must be 3 booleans"):
        simulate(DYN, ctrl, ref, np.zeros(N), duration=0.05, wrap=np.zeros(2, bool))
    with pytest.raises(ConfigError, match="backend must be one of"):
        simulate(DYN, ctrl, ref, np.zeros(N), duration=0.05, backend="gpu")
    with pytest.raises(ConfigError, match="max_speed must be a number > 0"):
        simulate(DYN, ctrl, ref, np.zeros(N), duration=0.05, max_speed=float("nan"))
    with pytest.raises(ConfigError, match="friction.viscous must be 1 or 3"):
        simulate(DYN, ctrl, ref, np.zeros(N), duration=0.05,
                 friction=Friction(viscous=(0.1, 0.1)))
    with pytest.raises(ConfigError, match="controller must be a Controller"):
        simulate(DYN, "stsmc", ref, np.zeros(N), duration=0.05)  # type: ignore[arg-type]


def test_dynamics_refuses_threads_out_of_range():
    with pytest.raises(ConfigError, match="threads must be at most 64, got 1000000000"):
        Dynamics(ARM, threads=1_000_000_000)
    with pytest.raises(ConfigError, match="threads must be an integer"):
        Dynamics(ARM, threads=2.5)  # type: ignore[arg-type]


# -- 2. nothing read outside the allowed directories ------------------------------------------
INERTIAL = ('<inertial><mass value="1"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" '
            'iyz="0" izz="0.01"/></inertial>')
STL = ("solid t\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 0.1 0 0\n"
       "vertex 0 0.1 0\nendloop\nendfacet\nendsolid t\n")
#: A COLLADA triangle whose material is textured by an image outside the directory.
DAE_WITH_IMAGE = """<?xml version="1.0" encoding="utf-8"?>
<COLLADA xmlns="http://www.collada.org/2005/11/COLLADASchema" version="1.4.1">
<asset><unit name="meter" meter="1"/><up_axis>Z_UP</up_axis></asset>
<library_images><image id="img" name="img"><init_from>../../../secret/key.png</init_from>
</image></library_images>
<library_effects><effect id="fx"><profile_COMMON>
<newparam sid="surf"><surface type="2D"><init_from>img</init_from></surface></newparam>
<newparam sid="samp"><sampler2D><source>surf</source></sampler2D></newparam>
<technique sid="common"><lambert><diffuse><texture texture="samp" texcoord="UV"/></diffuse>
</lambert></technique></profile_COMMON></effect></library_effects>
<library_materials><material id="mat"><instance_effect url="#fx"/></material>
</library_materials>
<library_geometries><geometry id="tri"><mesh>
<source id="pos"><float_array id="pos-a" count="9">0 0 0 0.1 0 0 0 0.1 0.2</float_array>
<technique_common><accessor source="#pos-a" count="3" stride="3"><param name="X" type="float"/>
<param name="Y" type="float"/><param name="Z" type="float"/></accessor></technique_common>
</source>
<vertices id="v"><input semantic="POSITION" source="#pos"/></vertices>
<triangles material="m" count="1"><input semantic="VERTEX" source="#v" offset="0"/>
<p>0 1 2</p></triangles></mesh></geometry></library_geometries>
<library_visual_scenes><visual_scene id="s"><node id="n"><translate>1 0 0</translate>
<instance_geometry url="#tri"><bind_material><technique_common>
<instance_material symbol="m" target="#mat"/></technique_common></bind_material>
</instance_geometry></node></visual_scene></library_visual_scenes>
<scene><instance_visual_scene url="#s"/></scene>
</COLLADA>
"""


def urdf_with(visual: str) -> str:
    return ('<?xml version="1.0"?><robot name="t"><link name="base"/><link name="a">'
            f"{INERTIAL}{visual}</link><joint name=\"j1\" type=\"revolute\"><parent "
            'link="base"/><child link="a"/><origin xyz="0 0 0.1"/><axis xyz="0 1 0"/>'
            '<limit lower="-1" upper="1" effort="10" velocity="2"/></joint></robot>')


def mesh(filename: str) -> str:
    return f'<visual><geometry><mesh filename="{filename}"/></geometry></visual>'


def put(path: Path, text: str | bytes) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(text if isinstance(text, bytes) else text.encode())
    return path


def scene_of(robot) -> str:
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


def visuals_match_pinocchio(robot) -> None:
    """Names, joints, placements, colours, scales and mesh bounding boxes of the visuals,
    against Pinocchio's own geometry builder (assimp; the files are trusted here)."""
    import pinocchio as pin

    from arm3dof.viz.scene.geometry import load_meshes
    from arm3dof.viz.scene.poses import _aabb_corners

    dirs = [str(p) for d in robot.package_dirs for p in (d, d.parent)]
    model = pin.buildModelFromUrdf(str(robot.urdf_path))
    geom = pin.buildGeomFromUrdf(model, str(robot.urdf_path), pin.GeometryType.VISUAL,
                                 package_dirs=dirs)
    if robot.locked_joints:  # Pinocchio's reduction of the geometry, too
        ids = [model.getJointId(j) for j in robot.locked_joints]
        model, geom = pin.buildReducedModel(model, geom, ids, pin.neutral(model))
    meshes = load_meshes(robot.visuals)
    assert [g.name for g in geom.geometryObjects] == [v.name for v in robot.visuals]
    for g, v in zip(geom.geometryObjects, robot.visuals, strict=True):
        assert g.parentJoint == v.parent_joint, v.name
        np.testing.assert_allclose(g.placement.homogeneous, v.placement, atol=1e-9)
        np.testing.assert_allclose(g.meshColor, v.color, err_msg=v.name)
        np.testing.assert_allclose(g.meshScale, v.scale, err_msg=v.name)
        assert (v.mesh is None) == (g.meshPath in ("BOX", "SPHERE", "CYLINDER")), v.name
        g.geometry.computeLocalAABB()
        corners = _aabb_corners(v, meshes)
        np.testing.assert_allclose(corners.min(axis=0), g.geometry.aabb_local.min_,
                                   atol=1e-6, err_msg=v.name)
        np.testing.assert_allclose(corners.max(axis=0), g.geometry.aabb_local.max_,
                                   atol=1e-6, err_msg=v.name)


@pytest.mark.parametrize("name", ["arm3dof", "arm3dof-rods", "ur5", "panda", "kinova",
                                  "xarm7", "z1", "so100", "double_pendulum"])
def test_visuals_are_pinocchios(name):
    visuals_match_pinocchio(load_robot(name))  # the Panda's fingers locked


def test_visual_materials_resolve_as_urdfdom_does(tmp_path):
    """Robot-level materials (defined anywhere), inline ones (the first of a name wins, a
    name-only reference to a later one does not), texture only (black), name "" (own)."""
    sphere = '<geometry><sphere radius="0.5"/></geometry>'
    visuals = "".join(f"<visual>{sphere}{m}</visual>" for m in (
        "", '<material name="u"/>', '<material name="u"><color rgba="0 1 0 1"/></material>',
        '<material name="u"><color rgba="1 0 0 1"/></material>', '<material name="u"/>',
        '<material name="t"><texture filename="x.png"/></material>',
        '<material name=""><color rgba="0 0 1 0.5"/></material>',
        '<material name="late"/>'))
    text = urdf_with(visuals).replace(
        "</robot>", '<material name="late"><color rgba="0.5 0.5 0.5 1"/></material></robot>')
    robot = load_robot(urdf=put(tmp_path / "arm.urdf", text))
    visuals_match_pinocchio(robot)


def test_scene_bytes_are_deterministic():
    """The same scene, the same bytes (the object uuids are numbered, not random)."""
    ur5 = load_robot("ur5")
    assert scene_of(ur5) == scene_of(ur5)


# -- the CLI cases: one line, the exit code, nothing created ----------------------------------
SCENARIO = ('duration = 0.2\n[initial]\nq = [0.0, 0.0, 0.0]\n[reference]\nkind = "step"\n'
            "target = [0.5, 0.5, 0.5]\n")
ATTRS = " ".join(f'a{i}="1"' for i in range(300_000))


@pytest.fixture
def workdir(tmp_path, monkeypatch):
    """The working directory of the CLI cases, with their input files under ``in/``."""
    files = {
        "scenario.toml": SCENARIO,
        "big.toml": SCENARIO + "# " + "x" * 1_100_000 + "\n",
        "nested.toml": "a = " + "[" * 5000 + "]" * 5000 + "\n",
        "attributes.urdf": urdf_with("").replace('<link name="base"/>',
                                                 f'<link name="base" {ATTRS}/>'),
        "bom.toml": "\ufeff" + SCENARIO,
    }
    for name, text in files.items():
        put(tmp_path / "in" / name, text)
    monkeypatch.chdir(tmp_path)
    return tmp_path


def refused(argv: str, code: int, expect: str, capfd, root: Path, seconds: float = 30):
    """``arm3dof ARGV`` fails with ``code`` and one line containing ``expect``, quickly,
    and leaves the working directory as it was."""
    import time

    before = snapshot(root)
    t0 = time.perf_counter()
    try:
        got = main(argv.split())
    except SystemExit as exc:
        got = exc.code
    elapsed = time.perf_counter() - t0
    if code == 2:
        err = capfd.readouterr().err
        line = next(ln for ln in err.splitlines() if "error:" in ln)
    else:
        line = one_error_line(capfd)
    assert got == code, line
    assert expect in line, line
    assert elapsed < seconds
    assert snapshot(root) == before
    return line


BOUNDS = [
    # (argv, exit code, a substring of the one error line)
    ("run in/scenario.toml --out out --substeps 1000000000", 3,
     "20 control periods × 1000000000 substeps is 2e+10 RK4 steps; at most 1e+07"),
    ("tune stsmc --backend numpy --out out --swarm 100000000", 3,
     "a swarm of 100000000 particles is too large; at most 1000"),
    ("tune stsmc --backend numpy --out out --swarm 1000 --duration 100", 3,
     "1000 particles × 10001 time steps × 3 joints is 30,003,000 recorded values; at most "
     "30,000,000 (about 2 GB)"),
    ("tune stsmc --backend numpy --out out --swarm 1000 --robust --samples 100", 3,
     "a robust swarm of 1000 particles × 100 plants (--samples) is 100000 plant models"),
    ("run in/scenario.toml --out out --threads 1000000000", 3,
     "threads must be at most 64, got 1000000000"),
    ("sweep step --out out --samples 100000000", 3,
     "100000000 samples are too many; at most 1000000"),
    ("sweep step --out out --samples 1000000 --chunk 1", 3,
     "1000000 chunk files; at most 100000"),
    ("sweep step --out out --samples 2000 --chunk 2000 --duration 100", 3,
     "2000 samples per chunk × 10001 time steps × 3 joints is 60,006,000 recorded values"),
    ("tune stsmc --backend numpy --out out --swarm 1000 --robust --samples 8", 3,
     "1000 particles × 8 plants (--samples) is 8000 plant models in one batch; at most 2000"),
    ("tune stsmc --backend numpy --out out --robust --samples 100000000000000000000", 3,
     "50 particles × 100000000000000000000 plants (--samples) is 5e+21 plant models"),
    ("sweep step --out out --chunk 9000 --samples 9000", 3,
     "a chunk of 9000 samples is 9000 plant models in one batch; at most 2000"),
    ("sweep step --out out --workers 1000000000", 3,
     "1000000000 worker processes are too many; at most 64"),
    ("check --states 1000000000", 3, "--states must be between 1 and 1000000"),
    ("check --states 1000000 --robot panda", 3,
     "4.9e+07 mass-matrix entries; at most 2e+07 (at most 408163 states on this arm)"),
    ("run in/big.toml --out out", 3, "larger than the 1000000 bytes allowed for a TOML file"),
    ("run in/scenario.toml --out out --urdf in/attributes.urdf", 3,
     "element <link> has 300001 attributes; at most 64 are allowed"),
]


@pytest.mark.parametrize(("argv", "code", "expect"), BOUNDS, ids=[b[0] for b in BOUNDS])
def test_every_size_is_bounded_before_work_starts(argv, code, expect, workdir, capfd):
    """3. The issue's hangs and gigabytes (--substeps 1e9 ran until killed, --swarm 1e5 asked
    pyswarms for 75 GB, --threads 1e9 was a MemoryError, an element of 300,000 attributes
    kept urdfdom busy for minutes): refused at once, before anything is created."""
    refused(argv, code, expect, capfd, workdir, seconds=20)


def test_a_long_scene_is_drawn_at_a_lower_frame_rate(caplog):
    from arm3dof.viz.scene.inputs import MAX_KEYFRAMES, _bounded_fps

    t = np.arange(1_000_001) * 1.0  # a 10⁶ s run
    with caplog.at_level("WARNING"):
        fps = _bounded_fps(t, 30.0, tracks=2, joints=3)
    assert (t[-1] * fps + 1) * 6 <= MAX_KEYFRAMES
    assert "keyframes; drawn at" in caplog.text
    assert _bounded_fps(np.arange(1001) * 0.01, 30.0, 2, 3) == 30.0


# -- 4. outputs never overwritten or lost -----------------------------------------------------
def _special(root: Path, kind: str) -> Path:
    import os

    p = root / kind
    if kind == "fifo":
        os.mkfifo(p)
    elif kind == "link-to-dir":
        (root / "somedir").mkdir()
        (root / "somedir" / "keep.txt").write_text("keep")
        p.symlink_to(root / "somedir")
    elif kind == "link-to-file":
        put(root / "target.txt", "keep")
        p.symlink_to(root / "target.txt")
    elif kind == "dangling":
        p.symlink_to(root / "nowhere")
    elif kind == "device":
        if os.geteuid() != 0:
            pytest.skip("making a device node needs root")
        os.mknod(p, 0o600 | 0o020000, os.makedev(1, 3))  # a private /dev/null
    return p


@pytest.mark.parametrize("kind", ["fifo", "link-to-dir", "link-to-file", "dangling", "device"])
def test_report_out_never_replaces_a_special_file(kind, tmp_path, monkeypatch, capfd):
    """``report --out /dev/null`` replaced the device (as root) by a regular file; a FIFO
    or a link likewise. Refused, untouched."""
    import os

    monkeypatch.chdir(tmp_path)
    assert main(["run", "step", "--duration", "0.1", "--out", "run"]) == 0
    capfd.readouterr()
    target = _special(tmp_path, kind)
    before = os.lstat(target)
    assert main(["report", "run", "--out", kind]) == 3
    line = one_error_line(capfd)
    assert "an output only ever replaces a regular file" in line
    after = os.lstat(target)
    assert (after.st_mode, after.st_ino) == (before.st_mode, before.st_ino)


@pytest.mark.parametrize(("make", "out", "expect"), [
    ("dangling", "dangling", "is a symbolic link"),
    ("link-to-dir", "link-to-dir", "is a symbolic link"),
    ("fifo", "fifo", "is a FIFO"),
    (None, ".", "ends in '.' or '..'"),
    (None, "..", "ends in '.' or '..'"),
    (None, "sub/..", "ends in '.' or '..'"),
    (None, "/", "ends in '.' or '..' (or is a root)"),
    ("cwd-parent", "PARENT", "is the working directory or one of its parents"),
])
@pytest.mark.parametrize("command", ["run step --duration 0.1", "sweep step --samples 2 "
                                     "--chunk 2 --duration 0.1",
                                     "tune stsmc --backend numpy --swarm 2 --iters 1 "
                                     "--duration 0.1"])
def test_out_that_may_not_be_written(make, out, expect, command, tmp_path, monkeypatch,
                                     capfd):
    """--out LINK (dangling or to a directory), a FIFO, '.', '..' (with --force, '..' used
    to copy the parent into itself until ENAMETOOLONG) or an ancestor of the working
    directory: refused before anything is simulated or created."""
    work = tmp_path / "a" / "b"
    work.mkdir(parents=True)
    monkeypatch.chdir(work)
    if make == "cwd-parent":
        out = str(tmp_path / "a")
    elif make is not None:
        _special(work, make)
    before = snapshot(tmp_path)
    assert main([*command.split(), "--out", out, "--force"]) == 3
    assert expect in one_error_line(capfd)
    assert snapshot(tmp_path) == before


def test_force_replaces_only_what_arm3dof_wrote(tmp_path, monkeypatch, capfd):
    monkeypatch.chdir(tmp_path)
    put(tmp_path / "mine" / "thesis.tex", "my thesis")
    assert main(["run", "step", "--duration", "0.1", "--out", "mine", "--force"]) == 3
    assert "was not written by arm3dof" in one_error_line(capfd)
    assert (tmp_path / "mine" / "thesis.tex").read_text() == "my thesis"


def test_a_second_writer_to_the_same_out_is_refused(tmp_path, monkeypatch, capfd):
    """Two runs started together with the same --out both said "wrote"; the second now
    gets a clear error, before it simulates."""
    from arm3dof.outputs.lock import OutputLock

    monkeypatch.chdir(tmp_path)
    held = OutputLock(tmp_path / "out")
    import multiprocessing

    ctx = multiprocessing.get_context("spawn")
    ready, release = ctx.Event(), ctx.Event()
    holder = ctx.Process(target=_hold_lock, args=(str(tmp_path / "out"), ready, release))
    holder.start()
    try:
        assert ready.wait(60)
        for argv in (["run", "step", "--duration", "0.1", "--out", "out"],
                     ["sweep", "step", "--samples", "2", "--duration", "0.1", "--out", "out"],
                     ["tune", "stsmc", "--backend", "numpy", "--swarm", "2", "--iters", "1",
                      "--duration", "0.1", "--out", "out"]):
            assert main(argv) == 3
            assert "another arm3dof process is writing out" in one_error_line(capfd)
        assert not (tmp_path / "out").exists()
    finally:
        release.set()
        holder.join(60)
    assert not held.held
    assert main(["run", "step", "--duration", "0.1", "--out", "out"]) == 0
    assert not (tmp_path / ".out.lock").exists()  # released and removed


def _hold_lock(out: str, ready, release) -> None:
    from arm3dof.outputs.lock import OutputLock

    with OutputLock(Path(out)):
        ready.set()
        release.wait(60)


def test_two_runs_started_together_one_wins(tmp_path):
    """The race of the issue, for real: two processes, the same --out."""
    cmd = [PY, "-m", "arm3dof", "run", "step", "--duration", "2", "--out", "out"]
    procs = [subprocess.Popen(cmd, cwd=tmp_path, stdout=subprocess.PIPE,
                              stderr=subprocess.PIPE, text=True) for _ in range(2)]
    results = [(p.wait(timeout=180), p.stderr.read()) for p in procs]  # type: ignore[union-attr]
    codes = sorted(code for code, _ in results)
    assert codes == [0, 3], results  # never two "wrote"
    loser = next(err for code, err in results if code == 3)
    assert "another arm3dof process is writing out" in loser or \
        "exists and is not empty" in loser  # (if one finished before the other claimed)
    assert (tmp_path / "out" / "manifest.json").is_file()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]


def test_disk_full_is_one_line(tmp_path, monkeypatch, capfd):
    """6. ENOSPC while writing (here: fsync failing as on a full disk) is one line, and the
    staging directory is gone."""
    import errno
    import os

    monkeypatch.chdir(tmp_path)

    def full(fd):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(os, "fsync", full)
    assert main(["run", "step", "--duration", "0.1", "--out", "out"]) == 3
    assert "No space left on device" in one_error_line(capfd)
    assert sorted(p.name for p in tmp_path.iterdir()) == []


# -- 5. a resume verifies what it finds ---------------------------------------------------------
SWEEP = "sweep step --samples 12 --chunk 4 --duration 0.3 --controllers smc,stsmc"


@pytest.mark.parametrize("damage", ["truncate", "garbage", "flip", "unnamed", "remove-row"])
def test_a_damaged_chunk_is_recomputed_on_resume(damage, tmp_path, monkeypatch, capfd,
                                                 caplog):
    """A corrupt chunk used to be skipped on --resume: exit 0, the summary said 1,500
    samples, samples.csv had 1,450. Every chunk is verified (the checksum in its name, its
    rows); a bad one is computed again, and the files equal an undamaged sweep's."""
    import json

    monkeypatch.chdir(tmp_path)
    assert main([*SWEEP.split(), "--out", "ref"]) == 0
    assert main([*SWEEP.split(), "--out", "sw"]) == 0
    capfd.readouterr()
    chunk = sorted((tmp_path / "sw" / "chunks").iterdir())[1]
    data = chunk.read_bytes()
    if damage == "truncate":
        chunk.write_bytes(data[: len(data) // 2])
    elif damage == "garbage":
        chunk.write_bytes(b"garbage\n")
    elif damage == "flip":
        chunk.write_bytes(data[:40] + bytes([data[40] ^ 1]) + data[41:])
    elif damage == "unnamed":
        chunk.rename(chunk.with_name("chunk-00001.csv"))
    else:
        lines = data.splitlines(keepends=True)
        chunk.write_bytes(b"".join(lines[:-1]))
    (tmp_path / "sw" / "samples.csv").unlink()
    with caplog.at_level("WARNING"):
        assert main([*SWEEP.split(), "--resume", "sw"]) == 0
    assert "is not a chunk this sweep wrote" in caplog.text
    assert "computed again" in caplog.text
    for name in ("samples.csv", "summary.json"):
        assert (tmp_path / "sw" / name).read_bytes() == (tmp_path / "ref" / name).read_bytes()
    rows = (tmp_path / "sw" / "samples.csv").read_text().splitlines()
    assert len(rows) == 1 + 12 * 2
    assert json.loads((tmp_path / "sw" / "summary.json").read_text())["samples"] == 12


TUNE = "tune stsmc --backend numpy --swarm 3 --iters 2 --duration 0.2"


@pytest.mark.parametrize("damage", ["truncate", "garbage", "flip", "empty", "old-format",
                                    "shape"])
def test_a_damaged_checkpoint_is_one_line(damage, tmp_path, monkeypatch, capfd):
    """A truncated or garbage checkpoint.npz was a traceback; a flipped bit went unnoticed.
    Now the arrays carry a checksum and their shapes are checked: one line, untouched."""
    import io
    import zipfile

    monkeypatch.chdir(tmp_path)
    assert main([*TUNE.split(), "--out", "t"]) == 0
    capfd.readouterr()
    ckpt = tmp_path / "t" / "checkpoint.npz"
    data = ckpt.read_bytes()
    if damage == "truncate":
        ckpt.write_bytes(data[: len(data) // 2])
    elif damage == "garbage":
        ckpt.write_bytes(b"PK\x03\x04 not a zip at all")
    elif damage == "empty":
        ckpt.write_bytes(b"")
    else:
        with np.load(io.BytesIO(data)) as ck:
            arrays = {k: np.array(ck[k]) for k in ck.files}
        if damage == "flip":
            arrays["pbest_cost"][0] = np.nextafter(arrays["pbest_cost"][0], np.inf)
        elif damage == "old-format":
            del arrays["checksum"]
        else:  # consistent checksum, wrong shape: a checkpoint of another swarm size
            from arm3dof.studies.pso import _arrays_checksum

            arrays["position"] = arrays["position"][:2]
            arrays["checksum"] = np.asarray(_arrays_checksum(arrays))
        buf = io.BytesIO()
        np.savez(buf, **arrays)
        ckpt.write_bytes(buf.getvalue())
        assert zipfile.is_zipfile(ckpt)
    before = snapshot(tmp_path)
    assert main([*TUNE.replace("--iters 2", "--iters 3").split(), "--resume", "t"]) == 3
    line = one_error_line(capfd)
    assert line.startswith("arm3dof: error: --resume t: checkpoint.npz ")
    assert {"truncate": "is not readable", "garbage": "is not readable",
            "empty": "is not readable", "flip": "is damaged (its checksum does not match)",
            "old-format": "lacks checksum", "shape": "does not fit this run"}[damage] in line
    assert snapshot(tmp_path) == before


# -- 6. one line where a traceback was --------------------------------------------------------
@pytest.mark.parametrize("when", ["workers starting", "chunks running"])
def test_ctrl_c_to_a_sweep_process_group(when, tmp_path):
    """Ctrl-C in a terminal signals the whole process group: every worker used to print a
    KeyboardInterrupt traceback. The workers ignore SIGINT (from their very start); the
    parent stops them and says once what is kept."""
    import os
    import signal
    import time

    # long enough (64 chunks of 10-s runs) that the signal lands while it works, even on
    # the native loop on a busy machine
    cmd = [PY, "-m", "arm3dof", "sweep", "step", "--samples", "256", "--chunk", "4",
           "--workers", "2", "--duration", "10", "--out", "sw"]
    from test_hardening import terminal_sigint

    proc = subprocess.Popen(cmd, cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, start_new_session=True, preexec_fn=terminal_sigint)
    chunks = tmp_path / "sw" / "chunks"
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and proc.poll() is None:
        if when == "workers starting" and (tmp_path / "sw" / "sweep.json").exists():
            time.sleep(0.3)  # the workers are being spawned and import arm3dof
            break
        if when == "chunks running" and chunks.is_dir() and any(chunks.iterdir()):
            break
        time.sleep(0.01)
    os.killpg(proc.pid, signal.SIGINT)
    out, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert "Traceback" not in err and "KeyboardInterrupt" not in err, err
    assert err.strip().splitlines()[-1].startswith("arm3dof: interrupted; ")
    gone = time.monotonic() + 30  # no worker left behind in the group (once reaped)
    while time.monotonic() < gone:
        try:
            os.killpg(proc.pid, 0)
        except ProcessLookupError:
            break
        time.sleep(0.2)
    else:
        raise AssertionError("processes of the sweep are still running")


NESTED_JSON = "[" * 100_000 + "]" * 100_000


@pytest.mark.parametrize(("name", "data", "expect"), [
    ("manifest.json", b"\xff\xfe not UTF-8", "manifest.json: not UTF-8 text"),
    ("manifest.json", NESTED_JSON.encode(), "manifest.json: nested more than 64 deep"),
    ("metrics.json", ('{"a": ' * 200 + "1" + "}" * 200).encode(),
     "metrics.json: nested more than 64 deep"),
    ("scene.html", b"\xff\xfe not UTF-8", None),
    ("history.csv", b"\xff\xfe not UTF-8", None),
])
def test_report_of_files_that_are_not_what_they_should_be(name, data, expect, tmp_path,
                                                          monkeypatch, capfd, caplog):
    """Non-UTF-8 or deeply nested files given to report were tracebacks: a required file
    is one line; an optional one is left out, with a warning."""
    monkeypatch.chdir(tmp_path)
    assert main(["run", "step", "--duration", "0.1", "--out", "run"]) == 0
    capfd.readouterr()
    (tmp_path / "run" / name).write_bytes(data)
    code = main(["report", "run"])
    if expect is None:
        assert code == 0
        assert "left out of the report" in caplog.text or name == "history.csv"
    else:
        assert code == 3
        assert expect in one_error_line(capfd)


CLI_LINES = [
    ("run in/nested.toml --out out", 3, "nested too deeply to read"),
    ("run in/scenario.toml --out out --h 1e-320", 3,  # found by the CLI fuzz test
     "at h = 9.99989e-321 s is inf control periods; at most 1e+07 are allowed"),
    ("tune stsmc --backend numpy --out out --seed 4294967296", 2,
     "the seed must be < 2**32, got 4294967296"),
    ("tune stsmc --backend numpy --out out --statistic banana", 2,
     "expected 'mean' or a quantile in [0, 1], got 'banana'"),
    ("tune stsmc --backend numpy --out out --w nan", 2, "expected a finite number >= 0"),
    ("tune stsmc --backend numpy --out out --w inf", 2, "expected a finite number >= 0"),
    ("tune stsmc --backend numpy --out out --w -1", 2, "expected a finite number >= 0"),
    ("sweep step --samples 4 --out /proc/arm3dof-test/sw", 3,
     "cannot write the output directory /proc/arm3dof-test/sw"),
    ("tune stsmc --backend numpy --swarm 2 --iters 1 --out /proc/arm3dof-test/t", 3,
     "cannot write the output directory /proc/arm3dof-test/t"),
]


@pytest.mark.parametrize(("argv", "code", "expect"), CLI_LINES, ids=[c[0] for c in CLI_LINES])
def test_what_was_a_traceback_is_one_line(argv, code, expect, workdir, capfd):
    refused(argv, code, expect, capfd, workdir)


def test_a_tuning_run_that_fails_leaves_no_empty_out(tmp_path, monkeypatch, capfd):
    """Several tune errors used to leave an empty --out: a failure before the first
    checkpoint removes the directory the run created."""
    from arm3dof.studies import objectives

    monkeypatch.chdir(tmp_path)

    def fail(*args, **kwargs):
        raise ConfigError("the objective failed")

    monkeypatch.setattr(objectives.StudyObjective, "__call__", fail)
    assert main(["tune", "stsmc", "--backend", "numpy", "--swarm", "2", "--iters", "1",
                 "--duration", "0.1", "--out", "t"]) == 3
    assert "the objective failed" in capfd.readouterr().err
    assert sorted(p.name for p in tmp_path.iterdir()) == []


# -- 7. nonsense refused ----------------------------------------------------------------------
GOOD_GAINS = "[stsmc]\nk1 = [15.0, 15.0, 15.0]\nk2 = [0.1, 0.1, 0.1]\nc = [5.0, 5.0, 5.0]\n"
NONSENSE = [
    ("k1 = true", GOOD_GAINS.replace("k1 = [15.0, 15.0, 15.0]", "k1 = true"),
     "stsmc: gain 'k1' is not numeric: True"),
    ("a [stsmcc] table", GOOD_GAINS + "[stsmcc]\nk1 = 1.0\n",
     "unknown table(s) or key(s) ['stsmcc']; a gains file holds one table per controller"),
    ("a stray key", "k1 = 1.0\n" + GOOD_GAINS, "unknown table(s) or key(s) ['k1']"),
]


@pytest.mark.parametrize(("what", "text", "expect"), NONSENSE, ids=[n[0] for n in NONSENSE])
def test_gains_files_that_make_no_sense(what, text, expect, workdir, capfd):
    put(workdir / "in" / "gains.toml", text)
    refused("run in/scenario.toml --out out --gains in/gains.toml", 3, expect, capfd, workdir)


def test_a_byte_order_mark_is_read(workdir, capfd):
    """A UTF-8 BOM (Windows editors) was "Invalid statement (at line 1, column 1)"."""
    assert main(["run", "in/bom.toml", "--out", "out"]) == 0
    assert (workdir / "out" / "manifest.json").is_file()


MIMIC = ('<?xml version="1.0"?><robot name="t"><link name="base"/><link name="a">'
         f"{INERTIAL}</link><link name=\"b\">{INERTIAL}</link>"
         '<joint name="j1" type="revolute"><parent link="base"/><child link="a"/>'
         '<axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>'
         '<joint name="j2" type="revolute"><parent link="a"/><child link="b"/>'
         '<origin xyz="0.2 0 0"/><axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" '
         'velocity="1"/><mimic joint="TARGET" multiplier="1"/></joint></robot>')


def test_mimic_joints_are_not_simulated_as_free_joints(tmp_path):
    from arm3dof.exceptions import UnsupportedModel

    path = put(tmp_path / "arm.urdf", MIMIC.replace("TARGET", "j1"))
    robot = load_robot(urdf=path)  # the default locks the mimic joint
    assert robot.joint_names == ["j1"] and robot.locked_joints == ("j2",)
    with pytest.raises(UnsupportedModel, match=r"joint 'j2' mimics 'j1' \(a <mimic> coupling, "
                       r"which arm3dof does not simulate: it would move freely\); lock it "
                       r"\(--lock-joints j2\)"):
        load_robot(urdf=path, lock_joints=())
    with pytest.raises(UnsupportedModel, match="mimics"):
        load_robot(urdf=path, joints=["j1", "j2"])
    ghost = put(tmp_path / "ghost.urdf", MIMIC.replace("TARGET", "ghost"))
    with pytest.raises(ConfigError, match="joint 'j2' mimics 'ghost', which is not a joint "
                       "of the URDF"):
        load_robot(urdf=ghost)


def test_a_singular_mass_matrix_blames_the_right_joints(tmp_path):
    """Comparing joints in different units (kg for a slide, kg·m² for a wrist) blamed a
    wrist that carries 1e-4 kg·m² beside a 10⁹ kg slide; a degenerate pair is named."""
    mixed = ('<?xml version="1.0"?><robot name="t"><link name="base"/>'
             '<link name="a"><inertial><mass value="1e9"/><inertia ixx="1" ixy="0" ixz="0" '
             'iyy="1" iyz="0" izz="1"/></inertial></link>'
             '<link name="b"><inertial><mass value="1"/><inertia ixx="1e-4" ixy="0" ixz="0" '
             'iyy="1e-4" iyz="0" izz="1e-4"/></inertial></link>'
             '<joint name="slide" type="prismatic"><parent link="base"/><child link="a"/>'
             '<axis xyz="1 0 0"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>'
             '<joint name="wrist" type="revolute"><parent link="a"/><child link="b"/>'
             '<axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>'
             "</robot>")
    assert load_robot(urdf=put(tmp_path / "mixed.urdf", mixed)).nv == 2
    pair = mixed.replace('type="revolute"', 'type="prismatic"').replace(
        '<axis xyz="0 0 1"/>', '<axis xyz="1 0 0"/>').replace('value="1e9"', 'value="0"')
    with pytest.raises(ConfigError, match="joints slide, wrist move the same mass the same"):
        load_robot(urdf=put(tmp_path / "pair.urdf", pair))


def test_report_never_follows_a_link_out_of_the_run_directory(tmp_path, monkeypatch, caplog):
    """A symbolic link in a run directory (scene.html -> a secret elsewhere) was followed
    and embedded; now only the directory's own regular files are read."""
    monkeypatch.chdir(tmp_path)
    assert main(["run", "step", "--duration", "0.1", "--out", "run"]) == 0
    secret = put(tmp_path / "secret.html", "<p>SECRET</p>")
    (tmp_path / "run" / "scene.html").symlink_to(secret)
    (tmp_path / "run" / "extra.png").symlink_to(tmp_path / "run" / "positions.png")
    with caplog.at_level("WARNING"):
        assert main(["report", "run"]) == 0
    text = (tmp_path / "run" / "report.html").read_text()
    assert "SECRET" not in text and "extra.png" not in text
    assert "it is a symbolic link; a report reads only the run directory's own regular " \
           "files" in caplog.text
    (tmp_path / "run" / "manifest.json").unlink()
    (tmp_path / "run" / "manifest.json").symlink_to(secret)
    assert main(["report", "run"]) == 3


def test_a_diverged_run_still_gets_its_scene(tmp_path, monkeypatch, capfd):
    """``run --controller all --viz html`` with one law diverging: the scene refused the
    NaNs and nothing was written; now the diverged arm stops where it diverged."""
    monkeypatch.chdir(tmp_path)
    put(tmp_path / "huge.toml", "[pid]\nkp = 1e9\nki = 1e9\nkd = 1e9\n"
        "[smc]\neta = [0.1]\nk = [20.0]\nc = [5.0]\n")
    code = main(["run", "step", "--controllers", "pid,smc", "--gains", "huge.toml",
                 "--duration", "0.5", "--viz", "html", "--out", "out"])
    assert code == 4
    assert "PID diverged at t" in capfd.readouterr().err
    assert (tmp_path / "out" / "scene.html").stat().st_size > 100_000


def test_a_robust_quantile_of_diverged_plants_is_inf_not_nan():
    """Found by the CLI fuzz test: ``--statistic 0.9`` interpolated between two diverged
    plants (inf − inf) and gave the particle the cost NaN, with a RuntimeWarning; a
    particle that diverges on any plant costs inf."""
    from arm3dof import load_scenario
    from arm3dof.model.mismatch import PlantChange
    from arm3dof.studies.pso import Objective

    plants = [PlantChange(payload=p) for p in (0.0, 1.0, 2.0)]
    obj = Objective(ARM, load_scenario("step").with_options(duration=0.2), "stsmc",
                    plants=plants, statistic=0.9, backend="numpy")
    x = np.array([[1e9] * 9, [15, 15, 15, 0.1, 0.1, 0.1, 5, 5, 5]], dtype=float)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        cost = obj(x)
    assert cost[0] == np.inf and np.isfinite(cost[1])
