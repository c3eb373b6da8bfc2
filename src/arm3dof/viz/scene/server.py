"""The meshcat server session: ``meshcat.Visualizer()`` starts a local ZeroMQ/HTTP server
process, which is stopped in a ``finally`` (also when something fails half-way), and the
scene's commands rendered to meshcat's static HTML — by meshcat's own command handler called
in this process (no server process to start for a file), or by a server process."""

from __future__ import annotations

import contextlib
import io
import logging
import subprocess
import warnings
from collections.abc import Iterator
from typing import TYPE_CHECKING, Any

from .bridge import LOOPBACK

__all__ = ["SERVER_TIMEOUT_S"]

if TYPE_CHECKING:  # pragma: no cover
    from .commands import _SceneCommands

logger = logging.getLogger(__name__)

#: Seconds to wait for one reply of the meshcat server before giving up.
SERVER_TIMEOUT_S = 60.0


# --------------------------------------------------------------------------- meshcat server


def _import_meshcat() -> Any:
    """Import meshcat (lazily: it pulls in IPython), without the DeprecationWarning its
    server module raises on import with pyzmq >= 17."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        import meshcat
        import meshcat.servers.zmqserver  # noqa: F401
    return meshcat


def _spawn_bridge(host: str) -> tuple[subprocess.Popen[bytes], str]:
    """Start the server process (:mod:`.bridge`) listening on ``host``; its ZeroMQ URL."""
    import os
    import sys
    from pathlib import Path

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


class _Reply:
    """Stands for the server's ZeroMQ reply socket: keeps the last reply."""

    def __init__(self) -> None:
        self.data = b""

    def send(self, data: bytes) -> None:
        self.data = data


class _InProcessWindow:
    """meshcat's viewer window, with the server's own command handler called in this
    process instead of over ZeroMQ: the scene tree and the static HTML are meshcat's, made
    by meshcat's code, without starting (and waiting for) a server process.

    A :class:`meshcat.Visualizer` built on it sends each command as the ZeroMQ window
    does (type, path, msgpack payload); the handler keeps it in its scene tree and answers
    ``get_scene`` with the static HTML.
    """

    def __init__(self) -> None:
        from meshcat.servers.tree import SceneTree
        from meshcat.servers.zmqserver import ZMQWebSocketBridge

        # the handler's state only: no sockets, no web server, no port
        bridge = ZMQWebSocketBridge.__new__(ZMQWebSocketBridge)
        bridge.tree = SceneTree()
        bridge.websocket_pool = set()
        self._reply = _Reply()
        bridge.zmq_socket = self._reply
        self._bridge = bridge

    def _call(self, frames: list[bytes]) -> bytes:
        self._bridge.handle_zmq(frames)
        return self._reply.data

    def send(self, command: Any) -> None:
        import umsgpack

        data = command.lower()
        reply = self._call([data["type"].encode("utf-8"), data["path"].encode("utf-8"),
                            umsgpack.packb(data)])
        if reply != b"ok":
            raise RuntimeError(f"meshcat's handler refused a {data['type']} command: "
                               f"{reply[:200]!r}")

    def get_scene(self) -> str:
        return self._call([b"get_scene"]).decode("utf-8")


def _render_in_process(commands: _SceneCommands) -> str:
    """The static HTML of the commands, made by meshcat's handler in this process."""
    meshcat = _import_meshcat()
    from .geometry import deterministic_uuids

    vis = meshcat.Visualizer(window=_InProcessWindow())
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
    meshcat's handler does not work that way (its layout changed)."""
    try:
        return _render_in_process(commands)
    except (AttributeError, TypeError, ImportError) as exc:
        logger.debug("meshcat's handler in process failed (%s); starting its server", exc)
        return _render_with_server(commands)
