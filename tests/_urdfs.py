"""URDF text for the tests: links, joints and a one-link arm to put a visual on, mesh
files (an STL triangle, a COLLADA triangle textured from outside its directory), and
``refused`` for a URDF that ``load_robot`` must refuse in one line, fast."""

from __future__ import annotations

import time
from pathlib import Path

import pytest

from arm3dof.exceptions import InvalidURDF
from arm3dof.robots import load_robot

INERTIAL = ('<inertial><mass value="{m}"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" '
            'iyz="0" izz="0.01"/></inertial>')
STL = ("solid t\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 0.1 0 0\n"
       "vertex 0 0.1 0\nendloop\nendfacet\nendsolid t\n")


def link(name: str, mass: str | None = "1", visual: str = "") -> str:
    inertial = "" if mass is None else INERTIAL.format(m=mass)
    return f'<link name="{name}">{inertial}{visual}</link>'


def joint(name: str, kind: str, parent: str, child: str, *, axis: str = "0 1 0",
          limit: str = 'lower="-1" upper="1" effort="10" velocity="2"',
          xyz: str = "0 0 0.1") -> str:
    lim = f"<limit {limit}/>" if limit else ""
    return (f'<joint name="{name}" type="{kind}"><parent link="{parent}"/>'
            f'<child link="{child}"/><origin xyz="{xyz}"/><axis xyz="{axis}"/>{lim}</joint>')


def robot(*parts: str) -> str:
    return '<?xml version="1.0"?><robot name="t">' + "".join(parts) + "</robot>"


def mesh_visual(filename: str) -> str:
    return f'<visual><geometry><mesh filename="{filename}"/></geometry></visual>'


def one_link(visual: str = "", mass: str | None = "1") -> str:
    """base + one revolute joint carrying link ``a``."""
    return robot(link("base"), link("a", mass, visual), joint("j1", "revolute", "base", "a"))


def deep_xml(depth: int) -> str:
    return '<robot name="t">' + "<a>" * depth + "</a>" * depth + "</robot>"


#: The inertial of a 1 kg link (``urdf_with``).
INERTIAL_1KG = INERTIAL.format(m="1")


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
            f"{INERTIAL_1KG}{visual}</link><joint name=\"j1\" type=\"revolute\"><parent "
            'link="base"/><child link="a"/><origin xyz="0 0 0.1"/><axis xyz="0 1 0"/>'
            '<limit lower="-1" upper="1" effort="10" velocity="2"/></joint></robot>')


#: ``mesh_visual`` by the name the mesh-containment and browser tests use.
mesh = mesh_visual


def put(path: Path, text: str | bytes) -> Path:
    """Write ``text`` to ``path`` (making its directories); ``path``."""
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(text if isinstance(text, bytes) else text.encode())
    return path


def write(d: Path, text: str | bytes, name: str = "robot.urdf") -> Path:
    """Write ``text`` to ``d / name`` (making its directories); that path."""
    p = d / name
    p.parent.mkdir(parents=True, exist_ok=True)
    p.write_bytes(text if isinstance(text, bytes) else text.encode())
    return p


def refused(path: Path, match: str, seconds: float = 3.0, **kwargs) -> str:
    """load_robot fails with InvalidURDF matching ``match``, within ``seconds``."""
    t0 = time.perf_counter()
    with pytest.raises(InvalidURDF, match=match) as info:
        load_robot(urdf=path, **kwargs)
    assert time.perf_counter() - t0 < seconds
    assert "\n" not in str(info.value)
    return str(info.value)
