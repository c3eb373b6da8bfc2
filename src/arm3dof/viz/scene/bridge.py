"""The live viewer's server process: meshcat's ZeroMQ/WebSocket bridge, listening on one
address (loopback unless asked), and ending with the process that started it.

meshcat's own server module listens for the browser on every interface (its HTTP server is
started without an address) and lives on when the process that started it is killed (it runs
in a session of its own). Run as ``python -m arm3dof.viz.scene.bridge --host ADDR``, this
module starts the same bridge, its web server bound to ``ADDR`` (the ZeroMQ socket too), and
prints the two lines meshcat's starter reads (``zmq_url=...``, ``web_url=...``). Its standard
input is a pipe from the starting process: when that pipe closes — the starter exited,
however it ended, SIGKILL included — the server exits too.
"""

from __future__ import annotations

import argparse
import os
import sys
import threading
import warnings
from collections.abc import Sequence
from typing import Any

__all__ = ["LOOPBACK", "main"]

#: The address the live viewer listens on unless ``--host`` says otherwise.
LOOPBACK = "127.0.0.1"


def _bridge_class() -> Any:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        from meshcat.servers.zmqserver import ZMQWebSocketBridge

    class Bridge(ZMQWebSocketBridge):  # type: ignore[misc]
        """meshcat's bridge with its web server listening on ``host`` only."""

        def make_app(self) -> Any:
            app = super().make_app()
            listen = app.listen
            host = self.host

            def listen_on_host(port: int, **kwargs: Any) -> Any:
                return listen(port, address=host, **kwargs)

            app.listen = listen_on_host
            return app

    return Bridge


def _exit_when_stdin_closes() -> None:
    """End the process when the starter's end of the standard input pipe closes."""

    def watch() -> None:
        try:
            while sys.stdin.buffer.read(1 << 16):
                pass
        finally:
            os._exit(0)

    threading.Thread(target=watch, name="arm3dof-parent-watch", daemon=True).start()


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m arm3dof.viz.scene.bridge",
                                     description=__doc__.split("\n\n")[0])
    parser.add_argument("--host", default=LOOPBACK,
                        help=f"the address to listen on (default {LOOPBACK})")
    args = parser.parse_args(argv)
    bridge = _bridge_class()(host=args.host)
    _exit_when_stdin_closes()
    print(f"zmq_url={bridge.zmq_url}", flush=True)
    print(f"web_url={bridge.web_url}", flush=True)
    try:
        bridge.run()
    except KeyboardInterrupt:
        pass
    return 0


if __name__ == "__main__":  # pragma: no cover - run as a server process
    sys.exit(main())
