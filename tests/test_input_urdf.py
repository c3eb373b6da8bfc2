"""Untrusted URDFs: mesh paths escaping the allowed directories, entity tricks, huge and
deeply nested files fail cleanly and fast, in one line (urdfdom's own messages never
reach stderr); and the robots that should load still do (meshes beside the URDF, ROS
package layouts, given package directories, every URDF of example-robot-data).
"""

from __future__ import annotations

import os

import pytest

from _urdfs import STL, deep_xml, joint, link, mesh_visual, one_link, refused, robot, write
from arm3dof.exceptions import ConfigError, InvalidURDF
from arm3dof.robots import load_robot
from arm3dof.robots.catalog import erd_robots_dir
from arm3dof.robots.files import MAX_MESH_BYTES
from arm3dof.robots.urdf import (
    MAX_LINKS,
    MAX_MOVABLE_JOINTS,
    MAX_URDF_BYTES,
    MAX_VISUALS,
    MAX_XML_DEPTH,
    MAX_XML_ELEMENTS,
)


@pytest.mark.parametrize(("mesh", "match"), [
    ("package://../../etc/passwd", "not a package name"),
    ("package://etc/passwd", "no package 'etc'"),
    ("package://./etc/passwd", "not a package name"),
    ("/etc/passwd", "outside the allowed"),
    ("file:///etc/passwd", "outside the allowed"),
    ("../../../../../../../../etc/passwd", "outside the allowed"),
    ("meshes/../../../../../../../etc/passwd", "outside the allowed"),
    ("http://example.com/arm.stl", "scheme 'http' is not supported"),
])
def test_mesh_paths_cannot_escape(tmp_path, mesh, match):
    """No mesh outside the URDF's directory, its package and the given directories."""
    msg = refused(write(tmp_path / "arm", one_link(mesh_visual(mesh))), match)
    assert repr(mesh) in msg  # names the offending file


def test_package_uri_cannot_leave_its_package(tmp_path):
    pkg = tmp_path / "share" / "mypkg"
    write(pkg, STL, "meshes/x.stl")
    path = write(tmp_path / "arm", one_link(mesh_visual("package://mypkg/../../../etc/passwd")))
    msg = refused(path, "outside the allowed", package_dirs=[tmp_path / "share"])
    assert str(pkg) in msg  # names the allowed root


def test_symlink_out_of_the_urdf_directory_is_refused(tmp_path):
    d = tmp_path / "arm"
    (d / "meshes").mkdir(parents=True)
    (d / "meshes" / "arm.stl").symlink_to("/etc/passwd")
    refused(write(d, one_link(mesh_visual("meshes/arm.stl"))), "resolves to /etc/passwd")


def test_texture_outside_is_refused(tmp_path):
    visual = ('<visual><geometry><box size="0.1 0.1 0.1"/></geometry><material name="m">'
              '<texture filename="/etc/passwd"/></material></visual>')
    refused(write(tmp_path, one_link(visual)), "texture '/etc/passwd'")


def test_ros_package_path_is_not_used(tmp_path, monkeypatch):
    """Pinocchio would also search ROS_PACKAGE_PATH; the checked paths are all it sees."""
    monkeypatch.setenv("ROS_PACKAGE_PATH", "/")
    refused(write(tmp_path, one_link(mesh_visual("package://etc/passwd"))), "no package")


def test_old_parent_package_dirs_are_gone(tmp_path):
    """The URDF's parents used to be package directories: package://<sibling>/... read any
    file beside them. Now a package must be given or contain the URDF (package.xml)."""
    write(tmp_path / "secrets", "top secret", "key.stl")
    path = write(tmp_path / "a" / "b", one_link(mesh_visual("package://secrets/key.stl")))
    refused(path, "no package 'secrets'")


@pytest.mark.parametrize("text", [
    '<?xml version="1.0"?><!DOCTYPE lolz [<!ENTITY lol "lol"><!ENTITY lol2 '
    '"&lol;&lol;&lol;&lol;&lol;&lol;&lol;&lol;&lol;&lol;">]><robot name="&lol2;"/>',
    '<?xml version="1.0"?><!DOCTYPE r [<!ENTITY xxe SYSTEM "file:///etc/passwd">]>'
    '<robot name="t">&xxe;</robot>',
    '<?xml version="1.0"?><!DOCTYPE r SYSTEM "http://example.com/r.dtd"><robot name="t"/>',
], ids=["billion-laughs", "external-entity", "external-dtd"])
def test_entity_tricks_are_refused(tmp_path, text):
    refused(write(tmp_path, text), "DOCTYPE/ENTITY")


def test_entity_tricks_in_utf16_are_refused(tmp_path):
    """The parser itself refuses the declaration, whatever the encoding."""
    text = ('<?xml version="1.0" encoding="UTF-16"?><!DOCTYPE r [<!ENTITY x "y">]>'
            '<robot name="t"></robot>')
    refused(write(tmp_path, text.encode("utf-16")), "DOCTYPE/ENTITY")


def test_huge_file_is_refused_unread(tmp_path):
    path = tmp_path / "huge.urdf"
    with open(path, "wb") as f:
        f.write(b'<robot name="t">')
        f.truncate(25_000_000)
    assert path.stat().st_size > MAX_URDF_BYTES
    refused(path, "larger than", seconds=1.0)


def test_deep_nesting_is_refused(tmp_path):
    refused(write(tmp_path, deep_xml(10_000)), f"nested more than {MAX_XML_DEPTH} deep")


def test_many_elements_are_refused_early(tmp_path):
    """19 MB of empty elements: stopped at the element limit, not built into a tree."""
    n = 4_500_000
    path = write(tmp_path, b'<robot name="t">' + b"<a/>" * n + b"</robot>")
    assert path.stat().st_size < MAX_URDF_BYTES
    refused(path, f"more than {MAX_XML_ELEMENTS} XML elements")


def test_many_joints_are_refused(tmp_path):
    """Pinocchio's Data grows as the cube of the joints (400: 4 GB): bounded up front."""
    n = MAX_MOVABLE_JOINTS + 1
    parts = [link(f"l{i}") for i in range(n + 1)]
    parts += [joint(f"j{i}", "revolute", f"l{i}", f"l{i + 1}") for i in range(n)]
    refused(write(tmp_path, robot(*parts)), "movable joints; at most")


def test_long_chains_are_refused(tmp_path):
    """10,000 links in a chain crash Pinocchio's parser (stack): refused before."""
    n = 10_000
    parts = [link(f"l{i}", None) for i in range(n + 1)]
    parts += [joint(f"f{i}", "fixed", f"l{i}", f"l{i + 1}", limit="") for i in range(n)]
    refused(write(tmp_path, robot(*parts)), f"at most {MAX_LINKS} are allowed")


def test_many_visuals_are_refused(tmp_path):
    """Each mesh is read when a scene is drawn: bounded up front."""
    write(tmp_path, STL, "m.stl")
    visuals = mesh_visual("m.stl") * (MAX_VISUALS + 1)
    refused(write(tmp_path, one_link(visuals)), f"at most {MAX_VISUALS} are allowed")


def test_huge_mesh_is_refused_unread(tmp_path):
    with open(tmp_path / "big.stl", "wb") as f:
        f.truncate(MAX_MESH_BYTES + 1)  # sparse: nothing is written
    refused(write(tmp_path, one_link(mesh_visual("big.stl"))), "bytes, more than the",
            seconds=1.0)


def test_urdfdom_messages_never_reach_stderr(tmp_path, capfd):
    """urdfdom prints its errors on the C stderr; they become the one-line message."""
    refused(write(tmp_path, robot(link("base"), link("base"))), "link 'base' is not unique")
    assert capfd.readouterr().err == ""


def test_urdfdom_message_spanning_lines(tmp_path, capfd):
    """urdfdom quotes the bad value, newline and all: still one line, nothing on stderr
    (found by the URDF fuzz test)."""
    visual = ('<visual><geometry><box size="0.1 0.1 0.1"/></geometry><material name="m">'
              '<color rgba="&#10;"/></material></visual>')
    msg = refused(write(tmp_path, one_link(visual)), "while parsing a color value")
    assert "at line" not in msg
    assert capfd.readouterr().err == ""


def test_loading_in_threads_keeps_stderr(tmp_path, capfd):
    """The fd-2 capture is process-wide: loads in threads are serialised, and fd 2 is
    restored (what is written to it afterwards still arrives)."""
    from concurrent.futures import ThreadPoolExecutor

    bad = write(tmp_path, robot(link("base"), link("base")), "bad.urdf")

    def load(i: int) -> str:
        try:
            load_robot(urdf=bad) if i % 2 else load_robot("arm3dof")
        except InvalidURDF as exc:
            return str(exc)
        return "ok"

    with ThreadPoolExecutor(8) as pool:
        got = list(pool.map(load, range(32)))
    assert got.count("ok") == 16
    assert all("is not unique" in g for g in got if g != "ok")
    os.write(2, b"still here\n")
    assert capfd.readouterr().err == "still here\n"


# -- what still loads ---------------------------------------------------------------------
def test_mesh_in_the_urdf_directory_loads(tmp_path):
    d = tmp_path / "arm"
    write(d, STL, "meshes/a.stl")
    r = load_robot(urdf=write(d, one_link(mesh_visual("meshes/a.stl"))))
    assert [str(v.mesh) for v in r.visuals] == [str(d / "meshes/a.stl")]


def test_ros_package_layout_loads(tmp_path):
    """pkg/package.xml, pkg/urdf/arm.urdf, pkg/meshes/a.stl: package:// and ../ both work."""
    pkg = tmp_path / "ws" / "my_arm"
    write(pkg, "<package><name>my_arm</name></package>", "package.xml")
    write(pkg, STL, "meshes/a.stl")
    for uri in ("package://my_arm/meshes/a.stl", "../meshes/a.stl"):
        r = load_robot(urdf=write(pkg, one_link(mesh_visual(uri)), "urdf/arm.urdf"))
        assert str(r.visuals[0].mesh) == str(pkg / "meshes/a.stl")
        assert r.package_dirs == (pkg,)


def test_package_dir_given(tmp_path):
    share = tmp_path / "share"
    write(share / "my_arm", STL, "meshes/a.stl")
    path = write(tmp_path / "elsewhere", one_link(mesh_visual("package://my_arm/meshes/a.stl")))
    refused(path, "no package 'my_arm'")
    for d in (share, share / "my_arm"):  # the directory holding it, or the package itself
        r = load_robot(urdf=path, package_dirs=[d])
        assert str(r.visuals[0].mesh) == str(share / "my_arm/meshes/a.stl")


def test_package_dir_must_exist(tmp_path):
    with pytest.raises(ConfigError, match="package directory not found"):
        load_robot("arm3dof", package_dirs=[tmp_path / "nope"])


def test_example_robot_data_by_path():
    """An example-robot-data URDF loaded by path finds its own package (package.xml)."""
    path = erd_robots_dir() / "ur_description/urdf/ur5_robot.urdf"
    by_path, by_name = load_robot(urdf=path), load_robot("ur5")
    assert by_path.package_dirs == by_name.package_dirs
    assert [v.mesh for v in by_path.visuals] == [v.mesh for v in by_name.visuals]


#: example-robot-data files refused on purpose, and why
_ERD_REFUSED = {
    "romeo.urdf": "move no mass",  # massless finger links: M singular (lock the fingers)
    "romeo_laas_small.urdf": "outside the allowed",  # file:///usr/Romeo/... meshes
    "ur3.urdf": "No name given for the robot",  # a broken file (urdfdom)
    # its fingers mimic 'index_q1' etc., which it does not have (they are 'Left_index_q1')
    "alex_psyonic_hands.urdf": "which is not a joint of the URDF",
}


@pytest.mark.slow
def test_every_example_robot_data_urdf_loads_or_is_refused_for_a_reason():
    """The bounds and checks do not refuse real robots: every URDF example-robot-data
    ships (69: arms, hands, humanoids, quadrupeds, TIAGo dual with 101 joints) loads by
    path (its mimic joints locked), except the few refused on purpose (and trees with only
    fixed joints)."""
    files = sorted(erd_robots_dir().rglob("*.urdf"))
    assert len(files) > 50
    loaded = 0
    for p in files:
        try:
            load_robot(urdf=p)  # locks only the joints that mimic another
            loaded += 1
        except InvalidURDF as exc:
            assert _ERD_REFUSED.get(p.name, "no movable joints") in str(exc), p
    assert loaded > 50


def test_package_uri_with_a_leading_slash(tmp_path):
    """package:///NAME/... (TALOS's files have it; Pinocchio accepts it) is NAME/..."""
    share = tmp_path / "share"
    write(share / "my_arm", STL, "meshes/a.stl")
    path = write(tmp_path, one_link(mesh_visual("package:///my_arm/meshes/a.stl")))
    r = load_robot(urdf=path, package_dirs=[share])
    assert str(r.visuals[0].mesh) == str(share / "my_arm/meshes/a.stl")
