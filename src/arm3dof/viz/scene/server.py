"""The meshcat server session: ``meshcat.Visualizer()`` starts a local ZeroMQ/HTTP server
process, which is stopped in a ``finally`` (also when something fails half-way), and the
scene's commands rendered to meshcat's static HTML — in this process, by meshcat's command
objects and scene tree kept as its server keeps them (:class:`_StaticWindow`: no server
process to start for a file, and none of the modules a server needs,
:func:`meshcat_parts`), or by a server process."""

from __future__ import annotations

import base64
import contextlib
import importlib.util
import io
import logging
import subprocess
import sys
import warnings
from collections.abc import Iterator
from pathlib import Path
from typing import TYPE_CHECKING, Any

from .bridge import LOOPBACK

__all__ = ["SERVER_TIMEOUT_S"]

if TYPE_CHECKING:  # pragma: no cover
    from .commands import _SceneCommands

logger = logging.getLogger(__name__)

#: Seconds to wait for one reply of the meshcat server before giving up.
SERVER_TIMEOUT_S = 60.0
#: Marks the stand-in package of :func:`meshcat_parts`.
_HOLLOW = "_arm3dof_parts_only"


# --------------------------------------------------------------------------- meshcat server


def _import_meshcat() -> Any:
    """Import meshcat (lazily: it pulls in IPython), without the DeprecationWarning its
    server module raises on import with pyzmq >= 17; also inside :func:`meshcat_parts`
    (its ``__init__`` run then)."""
    pkg = sys.modules.get("meshcat")
    if pkg is not None and getattr(pkg, _HOLLOW, False):
        del sys.modules["meshcat"]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        import meshcat
        import meshcat.servers.zmqserver  # noqa: F401
    return meshcat


def _spawn_bridge(host: str) -> tuple[subprocess.Popen[bytes], str]:
    """Start the server process (:mod:`.bridge`) listening on ``host``; its ZeroMQ URL."""
    import os

    env = dict(os.environ)
    root = str(Path(__file__).resolve().parents[3])  # the directory holding arm3dof/
    env["PYTHONPATH"] = os.pathsep.join([root, *filter(None, [env.get("PYTHONPATH")])])
    proc = subprocess.Popen(  # its stdin, a pipe from here, ends it when this process ends
        [sys.executable, "-u", "-m", "arm3dof.viz.scene.bridge", "--host", host],
        stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=env,
        start_new_session=True)
    try:
        assert proc.stdout is not None
        lines: list[str] = []
        while not any(ln.startswith("web_url=") for ln in lines):
            line = proc.stdout.readline().decode("utf-8", "replace").strip()
            if not line and proc.poll() is not None:
                err = proc.stderr.read().decode("utf-8", "replace") if proc.stderr else ""
                raise RuntimeError(f"the meshcat server exited with code {proc.returncode}: "
                                   f"{err.strip().splitlines()[-1:] or ''}")
            lines.append(line)
        zmq_url = next(ln for ln in lines if ln.startswith("zmq_url=")).split("=", 1)[1]
    except BaseException:
        _end_process(proc)
        raise
    return proc, zmq_url


def _start_visualizer(host: str = LOOPBACK) -> Any:
    """A ``meshcat.Visualizer`` on a server process of its own (:mod:`.bridge`), listening
    on ``host`` (loopback by default); the process is ``vis.window.server_proc``."""
    meshcat = _import_meshcat()
    proc, zmq_url = _spawn_bridge(host)
    try:
        buf = io.StringIO()
        with contextlib.redirect_stdout(buf):
            vis = meshcat.Visualizer(zmq_url=zmq_url)
        logger.debug("meshcat: %s", buf.getvalue().strip())
        vis.window.server_proc = proc
        sock = getattr(vis.window, "zmq_socket", None)
        if sock is not None:  # never block forever on a dead server
            import zmq

            sock.setsockopt(zmq.RCVTIMEO, int(SERVER_TIMEOUT_S * 1000))
            sock.setsockopt(zmq.SNDTIMEO, int(SERVER_TIMEOUT_S * 1000))
            sock.setsockopt(zmq.LINGER, 0)
    except BaseException:
        _end_process(proc)
        raise
    return vis


def _end_process(proc: subprocess.Popen[bytes]) -> None:
    """Stop a server process: terminate, then kill; close its pipes."""
    if proc.poll() is None:
        proc.terminate()
        try:
            proc.wait(timeout=5)
        except subprocess.TimeoutExpired:
            logger.warning("meshcat server %d ignored SIGTERM; killing it", proc.pid)
            proc.kill()
            proc.wait(timeout=5)
    for stream in (proc.stdin, proc.stdout, proc.stderr):
        if stream is not None:
            with contextlib.suppress(Exception):
                stream.close()


def _stop_visualizer(vis: Any) -> None:
    """Close the socket and stop the server process meshcat started (terminate, then kill)."""
    window = getattr(vis, "window", None)
    sock = getattr(window, "zmq_socket", None)
    if sock is not None:
        with contextlib.suppress(Exception):
            sock.close(linger=0)
    proc = getattr(window, "server_proc", None)
    if proc is None:
        return
    _end_process(proc)
    logger.debug("meshcat server %d stopped (exit code %s)", proc.pid, proc.returncode)


@contextlib.contextmanager
def _meshcat_session() -> Iterator[Any]:
    vis = _start_visualizer()
    try:
        yield vis
    finally:
        _stop_visualizer(vis)


@contextlib.contextmanager
def meshcat_parts() -> Iterator[None]:
    """Within: meshcat's pure-Python modules (``meshcat.geometry``, ``.animation``,
    ``.commands``, ``.path``, ``.servers.tree``) import without its package's
    ``__init__``, which imports its visualizer and with it ZeroMQ, IPython, PIL and tornado
    (a quarter of a second) that a scene file does not use.

    The package stands in :data:`sys.modules` as an empty module of its own path while
    inside, and is removed after: a later ``import meshcat`` runs its ``__init__`` then,
    and finds the modules imported here as its own. Nothing is done when meshcat is imported
    already (or cannot be found: it fails where it is imported)."""
    if "meshcat" in sys.modules:
        yield
        return
    spec = importlib.util.find_spec("meshcat")
    if spec is None or spec.submodule_search_locations is None:
        yield
        return
    pkg = importlib.util.module_from_spec(spec)
    setattr(pkg, _HOLLOW, True)
    sys.modules["meshcat"] = pkg
    try:
        yield
    finally:
        if sys.modules.get("meshcat") is pkg:
            del sys.modules["meshcat"]


def _viewer_js() -> str:
    """meshcat's viewer, ``viewer/dist/main.min.js``, as its server reads it."""
    import meshcat.servers.tree as tree

    root = Path(tree.__file__).resolve().parent.parent / "viewer" / "dist" / "main.min.js"
    with open(root, encoding="utf-8") as f:
        return f.read()


#: The static page this process writes: meshcat's viewer inlined, then one data-URL fetch
#: per stored command (the form :mod:`.page` reads the commands back from, as it reads a
#: server's page), in a window-filling pane.
_STATIC_HTML = """<!DOCTYPE html>
<html>
<head>
<meta charset="utf-8">
<title>3-D scene</title>
<style>
body {{ margin: 0; }}
#scene-pane {{ width: 100vw; height: 100vh; overflow: hidden; }}
</style>
</head>
<body>
<div id="scene-pane"></div>
<script>
{mainminjs}
</script>
<script>
var viewer = new MeshCat.Viewer(document.getElementById("scene-pane"));
{commands}
</script>
</body>
</html>
"""

_COMMAND_JS = (
    'fetch("data:application/octet-binary;base64,{}")'
    "\n  .then(res => res.arrayBuffer())"
    "\n  .then(buffer => viewer.handle_command_bytearray(new Uint8Array(buffer)));\n")


class _StaticWindow:
    """Stands for meshcat's server in this process: keeps each command in meshcat's scene
    tree as the server's handler does, and writes a static page of this module's
    (:data:`_STATIC_HTML`) with the commands a server's page would hold, in its order
    (tests/test_scene.py), without its sockets, its web server or the modules they need."""

    def __init__(self) -> None:
        from meshcat.servers.tree import SceneTree

        self.tree = SceneTree()

    def send(self, command: Any) -> None:
        import umsgpack
        from meshcat.servers.tree import SceneTree, find_node

        data = command.lower()
        cmd = data["type"]
        path = [p for p in str(data["path"]).split("/") if p]
        packed = umsgpack.packb(data)
        if cmd == "delete":
            if not path:
                self.tree = SceneTree()
            else:
                parent = find_node(self.tree, path[:-1])
                parent.pop(path[-1], None)
            return
        node = find_node(self.tree, path)
        if cmd == "set_transform":
            node.transform = packed
        elif cmd == "set_object":
            node.object = packed
            node.properties = []
        elif cmd == "set_property":
            node.properties.append(packed)
        elif cmd == "set_animation":
            node.animation = packed
        else:
            raise RuntimeError(f"a scene sends no {cmd!r} command")

    def get_scene(self) -> str:
        from meshcat.servers.tree import walk

        parts = []
        for node in walk(self.tree):
            blobs = [node.object, *node.properties, node.transform, node.animation]
            parts += [_COMMAND_JS.format(base64.b64encode(b).decode("ascii"))
                      for b in blobs if b is not None]
        return _STATIC_HTML.format(mainminjs=_viewer_js(), commands="".join(parts))


class _StaticVisualizer:
    """What a scene uses of ``meshcat.Visualizer`` (a path into the tree, ``set_object``,
    ``set_transform``, ``set_property``, ``set_animation``, ``static_html``), sending
    meshcat's own command objects to a :class:`_StaticWindow`."""

    __slots__ = ("path", "window")

    def __init__(self, window: _StaticWindow, path: Any = None) -> None:
        from meshcat.path import Path as MeshcatPath

        self.window = window
        self.path = MeshcatPath(("meshcat",)) if path is None else path

    def __getitem__(self, path: str) -> _StaticVisualizer:
        return _StaticVisualizer(self.window, self.path.append(path))

    def set_object(self, geometry: Any, material: Any = None) -> None:
        from meshcat.commands import SetObject

        self.window.send(SetObject(geometry, material, self.path))

    def set_transform(self, matrix: Any) -> None:
        from meshcat.commands import SetTransform

        self.window.send(SetTransform(matrix, self.path))

    def set_property(self, key: str, value: Any) -> None:
        from meshcat.commands import SetProperty

        self.window.send(SetProperty(key, value, self.path))

    def set_animation(self, animation: Any, play: bool = True, repetitions: float = 1) -> None:
        from meshcat.commands import SetAnimation

        self.window.send(SetAnimation(animation, play=play, repetitions=repetitions))

    def static_html(self) -> str:
        return self.window.get_scene()


def _render_in_process(commands: _SceneCommands) -> str:
    """The static HTML of the commands, made in this process (:class:`_StaticWindow`)."""
    from .geometry import deterministic_uuids

    vis = _StaticVisualizer(_StaticWindow())
    with deterministic_uuids():
        commands.send(vis)
        text: str = vis.static_html()
    return text


def _render_with_server(commands: _SceneCommands) -> str:
    """The static HTML of the commands, from a fresh meshcat server process."""
    from .geometry import deterministic_uuids

    with _meshcat_session() as vis, deterministic_uuids():
        commands.send(vis)
        text: str = vis.static_html()
    return text


def _render_with_meshcat(commands: _SceneCommands) -> str:
    """meshcat's static HTML of the commands (the objects' uuids numbered: the same scene
    gives the same bytes): made in this process; from a server process only if this
    meshcat's modules do not work that way (their layout changed)."""
    try:
        return _render_in_process(commands)
    except (AttributeError, TypeError, ImportError) as exc:
        logger.debug("meshcat's handler in process failed (%s); starting its server", exc)
        return _render_with_server(commands)
