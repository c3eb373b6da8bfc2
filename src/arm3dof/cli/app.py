"""``arm3dof app``: serve the interactive page (:mod:`arm3dof.app`) until Ctrl-C."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ..exceptions import OutputError
from .common import add_robot_arguments, load_robot_from

__all__ = ["add_parser"]


def _port(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a port number, got {text!r}") from None
    if not 0 <= value <= 65535:
        raise argparse.ArgumentTypeError(f"the port must be in [0, 65535], got {value}")
    return value


def cmd_app(args: argparse.Namespace) -> int:
    from ..app import exposure_warning, make_server
    from ..app.server import plotly_js

    robot = load_robot_from(args)
    if plotly_js() is None:
        print("arm3dof: warning: plotly is not installed, so the page cannot draw its plots: "
              "pip install 'arm3dof[app]'", file=sys.stderr)
    try:
        server = make_server(robot, args.host, args.port, runs_dir=args.runs)
    except OSError as exc:
        raise OutputError(f"cannot listen on {args.host}:{args.port}: {exc.strerror or exc} "
                          "(choose another --port)") from None
    warning = exposure_warning(args.host)
    if warning:
        print(warning, file=sys.stderr)
    print(f"arm3dof app for {robot.name} at {server.url} (Ctrl-C stops it)", flush=True)
    try:
        server.serve_forever()
    except KeyboardInterrupt:
        print("\narm3dof app stopped")
    finally:
        server.server_close()
    return 0


def add_parser(sub: argparse._SubParsersAction) -> None:
    """Add ``app`` to the command's subparsers."""
    p = sub.add_parser(
        "app", help="serve an interactive page: drag a gain, see the arm re-simulate",
        description="Serve a local page where every gain is a slider and the run is "
                    "re-simulated as you drag it: q(t), e(t), u(t), s(t), the metrics beside "
                    "the published figures, two gain sets overlaid, a PSO tune with live "
                    "progress, the certificate and the 3-D scene; downloads gains.toml and "
                    "the run directory. Binds 127.0.0.1 unless --host says otherwise.",
        epilog="examples:\n  arm3dof app\n  arm3dof app --robot ur5 --port 8060",
        formatter_class=argparse.RawDescriptionHelpFormatter)
    add_robot_arguments(p)
    p.add_argument("--host", default="127.0.0.1",
                   help="address to listen on (default 127.0.0.1, this machine only)")
    p.add_argument("--port", type=_port, default=8050, help="port (default 8050; 0: any free)")
    p.add_argument("--runs", type=Path, default=Path("runs"), metavar="DIR",
                   help="where tunes write their directories and are listed as presets "
                        "(default runs)")
    p.set_defaults(func=cmd_app)
