"""The finished page: meshcat's static HTML with its asynchronous replay replaced by an ordered
synchronous loader (which also outlines the reference ghosts: their edges, and their faces
faintly, drawn through the arms so a ghost stays visible when an arm sits on it), the title
(with the robot's name), the overlay, the playback controls (:mod:`.controls`) and the metadata
added, and external references checked; and reading a scene file back (:func:`scene_metadata`,
:func:`scene_time_range`, :func:`find_external_references`)."""

from __future__ import annotations

import base64
import html
import json
import logging
import re
from typing import Any

from .controls import CONTROLS_CSS, CONTROLS_JS, controls_html, overlay_rows, page_title
from .style import (
    GHOST_EDGE_ANGLE_DEG,
    GHOST_EDGE_OPACITY,
    GHOST_XRAY_OPACITY,
    REFERENCE_COLOR,
    REFERENCE_EDGE_COLOR,
)

__all__ = ["find_external_references", "scene_metadata", "scene_time_range"]

logger = logging.getLogger(__name__)

_META_ID = "arm3dof-scene-data"
_META_RE = re.compile(
    r'<script type="application/json" id="' + _META_ID + r'">(.*?)</script>', re.S
)
_FETCH_RE = re.compile(
    r'fetch\("data:application/octet-binary;base64,([A-Za-z0-9+/=]*)"\)\s*'
    r"\.then\(res => res\.arrayBuffer\(\)\)\s*"
    r"\.then\(buffer => viewer\.handle_command_bytearray\(new Uint8Array\(buffer\)\)\);"
)
_EXTERNAL_RE = re.compile(
    # the lookahead (the first letters of the three forms) only lets the scan skip faster
    r"""(?=[shapdu@])(?:"""
    r"""(?:\b(?:src|href|action|poster|data)\s*=\s*["']?\s*(?:https?:)?//[^\s"'>]+)"""
    r"""|(?:@import\s+(?:url\()?\s*["']?(?:https?:)?//[^\s"')]+)"""
    r"""|(?:url\(\s*["']?(?:https?:)?//[^\s"')]+))""",
    re.I,
)


def scene_metadata(html_text: str) -> dict[str, Any]:
    """The metadata a scene file embeds (times, fps, frame count, track labels, ...).

    Raises:
        ValueError: the text is not a scene written by this module.
    """
    m = _META_RE.search(html_text)
    if m is None:
        raise ValueError("not an arm3dof scene: the embedded scene metadata is missing")
    data: dict[str, Any] = json.loads(m.group(1))
    return data


def scene_time_range(html_text: str) -> tuple[float, float]:
    """The time range ``(t0, t1)`` [s] of the run a scene file animates."""
    meta = scene_metadata(html_text)
    return float(meta["t0"]), float(meta["t1"])


def find_external_references(html_text: str) -> list[str]:
    """``src``/``href`` attributes and CSS ``url()``/``@import`` that point off the page
    (``http:``, ``https:`` or protocol-relative ``//``). XML namespace strings such as
    ``"http://www.w3.org/1999/xhtml"`` in the inlined JavaScript are not requests and are not
    reported."""
    return [m.group(0) for m in _EXTERNAL_RE.finditer(html_text)]


# --------------------------------------------------------------------------- HTML


_LOADER_JS = r"""
(function () {
  var cmds = %(cmds)s;
  var errors = 0, node = null;
  // the reference ghosts' edges, drawn through the arms (no depth test): the ghost stays
  // visible when an arm sits on it; one edge geometry per shared geometry
  function outlineGhosts(root) {
    var THREE = MeshCat.THREE, cache = {};
    var material = new THREE.LineBasicMaterial({color: %(edge_color)d, transparent: true,
      opacity: %(edge_opacity)s, depthTest: false, depthWrite: false});
    function floatPositions(g) {  // three.js r129 reads normalised integers as they are
      var pos = g.attributes.position;
      if (!pos.normalized) { return g; }
      var k = pos.array instanceof Int16Array ? 32767 : pos.array instanceof Int8Array ? 127 : 1;
      var f = new Float32Array(pos.array.length);
      for (var i = 0; i < f.length; i++) { f[i] = Math.max(pos.array[i] / k, -1); }
      var out = new THREE.BufferGeometry();
      out.setAttribute("position", new THREE.BufferAttribute(f, 3));
      if (g.index) { out.setIndex(g.index); }
      return out;
    }
    function withRails(edges, cyl) {  // a smooth side has no edges: four lines along it
      var p = cyl.parameters, h = p.height / 2, pts = Array.from(edges.attributes.position.array);
      for (var k = 0; k < 4; k++) {
        var c = Math.cos(k * Math.PI / 2), s = Math.sin(k * Math.PI / 2);
        pts.push(p.radiusBottom * c, -h, p.radiusBottom * s, p.radiusTop * c, h, p.radiusTop * s);
      }
      var out = new THREE.BufferGeometry();
      out.setAttribute("position", new THREE.Float32BufferAttribute(pts, 3));
      return out;
    }
    root.children.forEach(function (arm) {
      if (!/^reference\d+$/.test(arm.name)) { return; }
      var meshes = [];
      arm.traverse(function (o) {  // the base does not move: its ghost is the arm's base
        if (o.isMesh && o.geometry && o.parent !== arm) { meshes.push(o); }
      });
      meshes.forEach(function (o) {
        var id = o.geometry.uuid;
        if (!(id in cache)) {
          cache[id] = new THREE.EdgesGeometry(floatPositions(o.geometry), %(edge_angle)s);
          if (o.geometry.type === "CylinderGeometry") {
            cache[id] = withRails(cache[id], o.geometry);
          }
        }
        var line = new THREE.LineSegments(cache[id], material);
        line.name = o.name + "_outline";
        line.renderOrder = 3;
        o.add(line);
        // and the faces themselves through the arms, faintly (front faces only)
        var m = o.material.clone();
        m.depthTest = false;
        m.side = THREE.FrontSide;
        m.opacity = %(xray_opacity)s;
        var xray = new THREE.Mesh(o.geometry, m);
        xray.name = o.name + "_xray";
        xray.renderOrder = 2;
        o.add(xray);
      });
    });
  }
  function decode(s) {
    var bin = atob(s), n = bin.length, out = new Uint8Array(n);
    for (var i = 0; i < n; i++) { out[i] = bin.charCodeAt(i); }
    return out;
  }
  for (var i = 0; i < cmds.length; i++) {
    try { viewer.handle_command_bytearray(decode(cmds[i])); }
    catch (err) { errors++; console.error("arm3dof scene: command " + i + " failed:", err); }
  }
  try {  // geometries without normals (e.g. some Collada files) would render black
    viewer.scene.traverse(function (o) {
      var g = o.geometry;
      if (o.isMesh && g && g.isBufferGeometry && g.attributes.position && !g.attributes.normal) {
        g.computeVertexNormals();
      }
    });
    // list the arms (one object tree) in the viewer's scene menu, so each can be hidden
    var node = viewer.scene_tree.find(["meshcat", "arms", "<object>"]);
    node.object.children.slice().forEach(function (c) { node.add_child(c); });
  } catch (err) { errors++; console.error("arm3dof scene:", err); }
  try { outlineGhosts(node.object); }
  catch (err) { errors++; console.error("arm3dof scene: ghost outline:", err); }
  viewer.set_dirty();
  window.arm3dofScene.errors = errors;
  window.arm3dofScene.ready = true;
})();
"""

_OVERLAY_CSS = """
#arm3dof-overlay { position: absolute; left: 10px; top: 10px; padding: 6px 10px;
  background: rgba(255, 255, 255, 0.78); border-radius: 4px; color: #222;
  font: 13px/1.35 system-ui, -apple-system, "Segoe UI", Helvetica, Arial, sans-serif;
  pointer-events: none; }
#arm3dof-overlay .title { font-weight: 600; }
#arm3dof-overlay .robot { color: #555; }
#arm3dof-overlay .swatch { display: inline-block; width: 12px; height: 3px;
  vertical-align: middle; margin-right: 5px; }
"""

def _overlay_html(meta: dict[str, Any]) -> str:
    return ('<div id="arm3dof-overlay">' + overlay_rows(meta, REFERENCE_COLOR) + "</div>"
            + controls_html(float(meta["duration"]), _slider_step(meta), float(meta["speed"]),
                            meta["speeds"]))


def _slider_step(meta: dict[str, Any]) -> float:
    """The slider's step [s]: one frame, at most a thousandth of the run."""
    duration = float(meta["duration"])
    step = 1.0 / float(meta["fps"])
    return min(step, duration / 1000.0) if duration > 0 else step


def _command_type(b64: str) -> str:
    import umsgpack

    try:
        return str(umsgpack.unpackb(base64.b64decode(b64)).get("type", ""))
    except Exception:  # noqa: BLE001
        return ""


def _finish_html(raw: str, meta: dict[str, Any]) -> str:
    """Replace meshcat's asynchronous replay of the commands by an ordered synchronous
    loader, add the title, overlay and metadata, and check nothing is fetched from the web."""
    payloads = _FETCH_RE.findall(raw)
    if not payloads:
        raise RuntimeError(
            "meshcat's static HTML has an unexpected layout (no embedded commands found); "
            "arm3dof.viz.scene supports meshcat 0.3.x"
        )
    # animations last: they bind to the objects by name when they are loaded
    ordered = sorted(payloads, key=lambda p: _command_type(p) == "set_animation")
    first = _FETCH_RE.search(raw)
    assert first is not None
    body = _FETCH_RE.sub("", raw[first.start():])
    loader = _LOADER_JS % {"cmds": json.dumps(ordered), "edge_color": REFERENCE_EDGE_COLOR,
                           "edge_opacity": f"{GHOST_EDGE_OPACITY:g}",
                           "edge_angle": f"{GHOST_EDGE_ANGLE_DEG:g}",
                           "xray_opacity": f"{GHOST_XRAY_OPACITY:g}"}
    text = raw[: first.start()] + loader + body

    meta_json = json.dumps(meta, sort_keys=True).replace("</", "<\\/")
    head = (
        f'<script type="application/json" id="{_META_ID}">{meta_json}</script>\n'
        f"<script>window.arm3dofScene = JSON.parse(document.getElementById("
        f'"{_META_ID}").textContent); window.arm3dofScene.ready = false;</script>\n'
        f"<style>{_OVERLAY_CSS}{CONTROLS_CSS}</style>\n"
    )
    title = html.escape(page_title(meta))
    text, n_title = re.subn(r"<title>.*?</title>", lambda _: f"<title>{title}</title>",
                            text, count=1, flags=re.S)
    if n_title == 0 or "</head>" not in text or "</body>" not in text:
        raise RuntimeError("meshcat's static HTML has an unexpected layout (no head or body)")
    text = text.replace("</head>", head + "</head>", 1)
    pos = text.rfind("</body>")
    text = (text[:pos] + _overlay_html(meta) + f"\n<script>{CONTROLS_JS}</script>\n"
            + text[pos:])

    external = find_external_references(text)
    if external:  # meshcat 0.3.2 has none; a future version might
        logger.warning("3-D scene: removing %d external reference(s): %s", len(external),
                       external[:3])
        text = _EXTERNAL_RE.sub("", text)
    return text
