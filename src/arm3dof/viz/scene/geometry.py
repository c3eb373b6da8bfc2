"""The arms as one three.js object tree in meshcat's JSON: groups and meshes sharing
geometries and materials (each stored once), the URDF's primitives, mesh files read by the
contained loader (:mod:`arm3dof.robots.meshes`), and text labels."""

from __future__ import annotations

import contextlib
import itertools
import logging
import math
import uuid as uuidlib
from collections.abc import Iterator, Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ...exceptions import InvalidURDF
from ...robots.meshes import LoadedMesh, load_mesh

if TYPE_CHECKING:  # pragma: no cover
    from ...robots.visuals import Visual

__all__: list[str] = []

logger = logging.getLogger(__name__)

# --------------------------------------------------------------------------- three.js JSON


def _colmajor(m: np.ndarray) -> list[float]:
    """A 4x4 matrix as the column-major list three.js reads."""
    return [float(x) for x in np.asarray(m, dtype=float).T.flatten()]


def _rgb_int(rgba: Sequence[float]) -> int:
    r, g, b = (int(round(float(np.clip(c, 0.0, 1.0)) * 255)) for c in rgba[:3])
    return (r << 16) | (g << 8) | b


def _translation(p: Sequence[float] | np.ndarray) -> np.ndarray:
    m = np.eye(4)
    m[:3, 3] = p
    return m


#: meshcat/three.js cylinders are along y; URDF's (and Pinocchio's) are along z.
_Y_TO_Z = np.array([[1.0, 0, 0, 0], [0, 0, -1.0, 0], [0, 1.0, 0, 0], [0, 0, 0, 1.0]])


class _CountingUuids:
    """``uuid1``/``uuid4`` stand-ins numbering the objects of one scene 1, 2, 3, ... (as
    name-based UUIDs), so the same scene gives the same bytes; random outside a scene."""

    def __init__(self) -> None:
        self.counter: Iterator[int] | None = None

    def _next(self) -> uuidlib.UUID:
        if self.counter is None:
            return uuidlib.uuid4()
        return uuidlib.uuid5(uuidlib.NAMESPACE_OID, f"arm3dof.scene.{next(self.counter)}")

    def uuid1(self, *args: Any) -> uuidlib.UUID:
        return self._next()

    def uuid4(self) -> uuidlib.UUID:
        return self._next()


_UUIDS = _CountingUuids()


@contextlib.contextmanager
def deterministic_uuids() -> Iterator[None]:
    """Within: the uuids of this module's objects and of meshcat's (``uuid1`` in
    ``meshcat.geometry``) count from 1, so a scene's bytes depend on its content only."""
    import meshcat.geometry as mg

    saved_counter, saved_module = _UUIDS.counter, mg.uuid
    _UUIDS.counter = itertools.count(1)
    mg.uuid = _UUIDS  # type: ignore[assignment]
    try:
        yield
    finally:
        _UUIDS.counter, mg.uuid = saved_counter, saved_module


def _float32_ext(values: np.ndarray) -> Any:
    import umsgpack

    return umsgpack.Ext(0x17, np.ascontiguousarray(values, dtype=np.float32).tobytes())


def _tree_object(root: dict[str, Any], geometries: list[dict[str, Any]],
                 materials: list[dict[str, Any]]) -> Any:
    """A whole three.js object tree (groups and meshes sharing geometries and materials) as a
    meshcat ``Object`` that ``set_object`` sends as is."""
    import meshcat.geometry as mg

    class _TreeObject(mg.Object):
        def __init__(self) -> None:
            mg.SceneElement.__init__(self)

        def lower(self) -> dict[str, Any]:
            return {
                "metadata": {"version": 4.5, "type": "Object"},
                "geometries": geometries,
                "materials": materials,
                "textures": [],
                "images": [],
                "object": root,
            }

    return _TreeObject()


class _TreeBuilder:
    """Collects the geometries and materials of an object tree, each stored once."""

    def __init__(self) -> None:
        self.geometries: list[dict[str, Any]] = []
        self.materials: list[dict[str, Any]] = []
        self._geom_keys: dict[Any, str | None] = {}
        self._mat_keys: dict[Any, str] = {}
        self.skipped: set[str] = set()

    @staticmethod
    def uid() -> str:
        return str(_UUIDS.uuid4())

    def geometry(self, key: Any, make: Any) -> str | None:
        """The uuid of the geometry ``key``, made by ``make() -> dict | None`` once."""
        if key not in self._geom_keys:
            data = make()
            if data is None:
                self._geom_keys[key] = None
            else:
                data["uuid"] = self.uid()
                self.geometries.append(data)
                self._geom_keys[key] = data["uuid"]
        return self._geom_keys[key]

    def material(self, color: int, opacity: float, ghost: bool) -> str:
        key = (color, round(opacity, 4), ghost)
        if key not in self._mat_keys:
            transparent = ghost or opacity < 1.0
            data: dict[str, Any] = {
                "uuid": self.uid(),
                "type": "MeshPhongMaterial",
                "color": color,
                "reflectivity": 0.5,
                "shininess": 30,
                "side": 2,
                "transparent": transparent,
                "opacity": float(opacity),
                "depthWrite": not transparent,
            }
            self.materials.append(data)
            self._mat_keys[key] = data["uuid"]
        return self._mat_keys[key]

    @staticmethod
    def group(name: str, matrix: np.ndarray, children: list[dict[str, Any]]) -> dict[str, Any]:
        return {"uuid": _TreeBuilder.uid(), "type": "Group", "name": name,
                "matrix": _colmajor(matrix), "children": children}

    @staticmethod
    def mesh(name: str, geometry: str, material: str, matrix: np.ndarray) -> dict[str, Any]:
        return {"uuid": _TreeBuilder.uid(), "type": "Mesh", "name": name, "geometry": geometry,
                "material": material, "matrix": _colmajor(matrix),
                "castShadow": False, "receiveShadow": False}


def _mesh_file_geometry(mesh: LoadedMesh) -> dict[str, Any]:
    """A ``_meshfile_geometry`` of a mesh read by the contained loader
    (:func:`arm3dof.robots.meshes.load_mesh`); meshcat's viewer parses it."""
    import umsgpack

    data: Any = mesh.data
    if isinstance(data, bytes):  # STL: a Uint8Array, as meshcat's StlMeshGeometry sends it
        data = umsgpack.Ext(0x12, data)
    # meshcat's lower() says "_meshfile", which its viewer accepts with a deprecation warning
    return {"type": "_meshfile_geometry", "format": mesh.format, "data": data}


def _geometry_nodes(
    builder: _TreeBuilder, visual: Visual, name: str, material: str,
    meshes: Mapping[Path, LoadedMesh | None],
) -> list[dict[str, Any]]:
    """Nodes drawing one visual at its placement in its joint frame."""
    place = visual.placement
    if visual.kind == "sphere":
        r = float(visual.size[0])
        gid = builder.geometry(("sphere", r), lambda: {
            "type": "SphereGeometry", "radius": r, "widthSegments": 24, "heightSegments": 16})
        return [builder.mesh(name, gid, material, place)] if gid else []
    if visual.kind == "box":
        size = tuple(float(x) for x in visual.size)
        gid = builder.geometry(("box", size), lambda: {
            "type": "BoxGeometry", "width": size[0], "height": size[1], "depth": size[2]})
        return [builder.mesh(name, gid, material, place)] if gid else []
    if visual.kind == "cylinder":
        r, h = (float(x) for x in visual.size)
        gid = builder.geometry(("cylinder", r, r, h), lambda: {
            "type": "CylinderGeometry", "radiusTop": r, "radiusBottom": r, "height": h,
            "radialSegments": 32, "openEnded": False})
        return [builder.mesh(name, gid, material, place @ _Y_TO_Z)] if gid else []
    mesh = meshes.get(visual.mesh) if visual.mesh is not None else None
    if mesh is not None:
        gid = builder.geometry(("file", str(visual.mesh)), lambda: _mesh_file_geometry(mesh))
        scale = np.diag([*map(float, visual.scale), 1.0])
        if gid:
            return [builder.mesh(name, gid, material, place @ scale)]
    if visual.name not in builder.skipped:
        builder.skipped.add(visual.name)
        logger.warning("3-D scene: visual %r (%s%s) cannot be drawn; skipped", visual.name,
                       visual.kind, f" {visual.mesh.name}" if visual.mesh else "")
    return []


def load_meshes(visuals: Sequence[Visual]) -> dict[Path, LoadedMesh | None]:
    """Every mesh of ``visuals`` read once by the contained loader; None for one that
    cannot be drawn (another format, or refused: a warning says why)."""
    out: dict[Path, LoadedMesh | None] = {}
    for v in visuals:
        if v.mesh is None or v.mesh in out:
            continue
        try:
            out[v.mesh] = None if v.mesh_root is None else load_mesh(v.mesh, v.mesh_root)
        except InvalidURDF as exc:
            logger.warning("3-D scene: %s; the visual %r is skipped", exc, v.name)
            out[v.mesh] = None
    return out


def _text_label(text: str, size: float, azimuth: float) -> Any:
    """A square plane facing the camera's azimuth with ``text`` drawn on it (meshcat's
    ``_text`` texture, rendered on a 256x256 canvas by the viewer)."""
    import meshcat.geometry as mg

    class _Plane(mg.Geometry):
        def lower(self, object_data: Any) -> dict[str, Any]:
            return {"uuid": self.uuid, "type": "PlaneGeometry", "width": size, "height": size,
                    "widthSegments": 1, "heightSegments": 1}

        def intrinsic_transform(self) -> np.ndarray:
            ca, sa = math.cos(azimuth), math.sin(azimuth)
            m = np.eye(4)
            m[:3, :3] = np.array([[-sa, 0.0, ca], [ca, 0.0, sa], [0.0, 1.0, 0.0]])
            return m.T  # meshcat flattens row-major, three.js reads column-major

    class _Text(mg.Texture):
        def lower(self, object_data: Any) -> dict[str, Any]:
            return {"uuid": self.uuid, "type": "_text", "text": text, "font_size": 44,
                    "font_face": "sans-serif"}

    material = mg.MeshBasicMaterial(map=_Text(), transparent=True, alphaTest=0.05,
                                    depthWrite=False)
    return mg.Mesh(_Plane(), material)
