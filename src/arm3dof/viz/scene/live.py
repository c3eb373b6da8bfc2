"""The scene served live by meshcat's own server, for orbiting it in a browser while it plays:
:func:`serve_scene` starts the server (a local ZeroMQ/HTTP process), sends the scene and plays
it; the :class:`LiveScene` it returns stops the server on :meth:`~LiveScene.close`, at the end
of a ``with`` block, when :meth:`~LiveScene.wait` is interrupted (Ctrl-C, SIGTERM, SIGHUP) and
when the interpreter exits; the server process also ends by itself when this process ends,
however it ends (:mod:`.bridge`). It listens on loopback only unless ``host`` says otherwise.

The page is meshcat's viewer (its controls under "Open Controls"), not the static page's
overlay: the playback speed is set by stretching the clip (``speed`` 0.5 plays it over twice
the run's duration), and it loops by default.

Example::

    with serve_scene(robot, res.t, [SceneTrack("STSMC", res.q[0])], q_ref=res.q_ref) as live:
        print("open", live.url)
        live.wait()  # until Ctrl-C
"""

from __future__ import annotations

import atexit
import contextlib
import logging
import signal
import sys
import threading
import time
from collections.abc import Iterator, Sequence
from types import FrameType
from typing import TYPE_CHECKING, Any

import numpy as np

from .bridge import LOOPBACK
from .build import DEFAULT_FPS, DEFAULT_PRECISION, _prepare
from .inputs import SceneTrack
from .server import _start_visualizer, _stop_visualizer

__all__ = ["LiveScene", "serve_scene"]

if TYPE_CHECKING:  # pragma: no cover
    from ...robots.robot import Robot

logger = logging.getLogger(__name__)

#: How :meth:`LiveScene.wait` sleeps between its checks (a seam for tests).
_sleep = time.sleep


class LiveScene:
    """A scene on a running meshcat server; stop it with :meth:`close` (idempotent).

    Attributes:
        url: the viewer's address (``http://127.0.0.1:PORT/static/``).
        metadata: the scene's metadata (as a static scene's, with ``speed`` the clip's).
    """

    def __init__(self, vis: Any, metadata: dict[str, Any], replay: Any) -> None:
        self._vis: Any = vis
        self._replay = replay
        self.metadata = metadata
        self.url: str = str(vis.url())
        self._lock = threading.Lock()
        atexit.register(self.close)

    @property
    def running(self) -> bool:
        """Whether the server process is still running."""
        proc = getattr(getattr(self._vis, "window", None), "server_proc", None)
        return self._vis is not None and proc is not None and proc.poll() is None

    @property
    def pid(self) -> int | None:
        """The server process's id (None once stopped)."""
        proc = getattr(getattr(self._vis, "window", None), "server_proc", None)
        return None if self._vis is None or proc is None else int(proc.pid)

    def replay(self) -> None:
        """Play the animation again from the start."""
        if self._vis is None:
            raise RuntimeError("the live scene is closed")
        self._replay(self._vis)

    def close(self) -> None:
        """Stop the server (terminate, then kill) and close its socket; safe to call again."""
        with self._lock:
            vis, self._vis = self._vis, None
        if vis is None:
            return
        atexit.unregister(self.close)
        _stop_visualizer(vis)
        logger.info("stopped the live 3-D scene at %s", self.url)

    def wait(self, timeout: float | None = None, poll: float = 0.2) -> str:
        """Block until Ctrl-C, SIGTERM, the server's end or ``timeout`` [s]; then close.

        Returns:
            Why it returned: ``"interrupted"``, ``"terminated"``, ``"server exited"`` or
            ``"timeout"``.
        """
        end = None if timeout is None else time.monotonic() + float(timeout)
        reason = "timeout"
        with _sigterm_as_interrupt():
            try:
                while True:
                    if not self.running:
                        reason = "server exited"
                        break
                    if end is not None and time.monotonic() >= end:
                        break
                    _sleep(poll)
            except KeyboardInterrupt:
                reason = "interrupted"
            except _Terminated:
                reason = "terminated"
            finally:
                self.close()
        return reason

    def __enter__(self) -> LiveScene:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __repr__(self) -> str:
        return f"LiveScene({self.url!r}, {'running' if self.running else 'stopped'})"


class _Terminated(BaseException):
    """SIGTERM or SIGHUP received while waiting."""


#: The signals :meth:`LiveScene.wait` turns into a clean stop (SIGINT is Ctrl-C's
#: KeyboardInterrupt): the terminal closing (SIGHUP) and a plain kill (SIGTERM).
_STOP_SIGNALS = tuple(getattr(signal, name) for name in ("SIGTERM", "SIGHUP")
                      if hasattr(signal, name))


@contextlib.contextmanager
def _sigterm_as_interrupt() -> Iterator[None]:
    """Turn SIGTERM and SIGHUP into :class:`_Terminated` (main thread only), so the server
    is stopped before the process ends (whatever ends it, the server process also exits
    when this one does: :mod:`.bridge`)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handler(signum: int, frame: FrameType | None) -> None:
        raise _Terminated()

    previous = {sig: signal.signal(sig, handler) for sig in _STOP_SIGNALS}
    try:
        yield
    finally:
        for sig, old in previous.items():
            signal.signal(sig, old)


def serve_scene(
    robot: Robot,
    t: np.ndarray,
    tracks: Sequence[SceneTrack],
    q_ref: np.ndarray | None = None,
    fps: float = DEFAULT_FPS,
    title: str = "",
    *,
    speed: float = 1.0,
    loop: bool = True,
    spacing: float | None = None,
    precision: float | None = DEFAULT_PRECISION,
    compact_meshes: bool = True,
    open_browser: bool = False,
    host: str = LOOPBACK,
) -> LiveScene:
    """Serve the scene of :func:`~.build.write_scene_html` with meshcat's own server and
    play it.

    Args:
        robot, t, tracks, q_ref, fps, title, spacing, precision, compact_meshes: as for
            :func:`~.build.write_scene_html`.
        speed: playback speed (1 = real time): the clip is stretched by ``1 / speed``.
        loop: repeat the animation (default) or stop on the last frame.
        open_browser: also open the viewer in the default web browser.
        host: the address the viewer listens on: loopback (only this machine) unless
            another is given (``0.0.0.0``: every interface; a warning line says so).

    Returns:
        The running scene; the caller stops it (:meth:`LiveScene.close`, a ``with``
        block or :meth:`LiveScene.wait`).

    Raises:
        ConfigError: bad input, before any server is started.
    """
    commands, meta = _prepare(robot, t, tracks, q_ref, fps, title, autoplay=True, loop=loop,
                              spacing=spacing, speed=speed, precision=precision,
                              compact_meshes=compact_meshes, clip_speed=float(speed))
    if host not in (LOOPBACK, "localhost"):
        print(f"arm3dof: warning: the live viewer listens on {host}, not only on this "
              f"machine ({LOOPBACK}): whoever reaches this address can open it",
              file=sys.stderr)
    vis = _start_visualizer(host)
    try:
        commands.send(vis)
    except BaseException:
        _stop_visualizer(vis)
        raise
    meta["keyframes"] = commands.keyframes

    def replay(v: Any) -> None:
        reps = float("inf") if loop else 1
        v.set_animation(commands.animation(v["arms"].path), play=True, repetitions=reps)

    live = LiveScene(vis, meta, replay)
    logger.info("live 3-D scene at %s (server pid %s); stop it with Ctrl-C", live.url, live.pid)
    if open_browser:
        import webbrowser

        webbrowser.open(live.url)
    return live
