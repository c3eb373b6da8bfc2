"""The app's HTTP server: the page, its assets and the JSON API (:mod:`.api`).

**Why the standard library.** The app serves one page, three small files, Plotly.js and a
dozen JSON endpoints to one user on the same machine; ``http.server.ThreadingHTTPServer``
does that with no dependency beyond Plotly's wheel (for ``plotly.min.js``), starts in
milliseconds, and is tested by binding port 0 in a thread of the test process and talking
to it with ``urllib``. A simulation answer is about 0.3 MB of JSON made in about 20 ms on
the native loop, so the framework's per-request cost (well under a millisecond here) does
not set the latency; an ASGI stack (Starlette + uvicorn) would add two dependencies and an
event loop around calls that block anyway (each simulation runs in its request's thread,
at most :class:`~.api.AppAPI`'s ``slots`` at a time).

Every error is a JSON answer ``{"error": "one line"}``: 400 for a bad request (the text of
the library's :class:`~arm3dof.exceptions.Arm3dofError`, as the CLI prints it), 404, 405,
409 (a tune is already running), 413 (a body over 1 MB), 503 (busy), and 500 with the
exception's class and message (never a traceback) for a bug; the server keeps serving.

It binds ``127.0.0.1`` by default: anyone who can reach the port can run simulations and
write tune directories, so :func:`exposure_warning` says so for any other address.
"""

from __future__ import annotations

import ipaddress
import json
import logging
import threading
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from importlib import resources
from pathlib import Path
from typing import Any
from urllib.parse import parse_qs, urlsplit

from ..exceptions import Arm3dofError
from .api import AppAPI, Busy
from .tunes import TuneRunning, Tunes

__all__ = ["AppServer", "exposure_warning", "make_server", "plotly_js"]

log = logging.getLogger(__name__)

#: Largest request body accepted [bytes].
MAX_BODY = 1_000_000
#: The page's own files (app/static).
STATIC = {"index.html": "text/html; charset=utf-8", "app.js": "text/javascript; charset=utf-8",
          "app.css": "text/css; charset=utf-8"}


def plotly_js() -> Path | None:
    """``plotly.min.js`` of the installed ``plotly`` wheel (the ``app`` extra), or None."""
    try:
        import plotly
    except ImportError:
        return None
    path = Path(plotly.__file__).parent / "package_data" / "plotly.min.js"
    return path if path.is_file() else None


def exposure_warning(host: str) -> str | None:
    """A warning line when ``host`` is not a loopback address, else None."""
    if host == "localhost":
        return None
    try:
        if ipaddress.ip_address(host).is_loopback:
            return None
    except ValueError:
        pass
    return (f"arm3dof: warning: the app listens on {host}, not on 127.0.0.1: anyone who can "
            "reach this machine on that network can use it (run simulations and tunes, "
            "write tune directories)")


class _Handler(BaseHTTPRequestHandler):
    server: AppServer
    protocol_version = "HTTP/1.1"

    def log_message(self, format: str, *args: Any) -> None:  # noqa: A002 (the base's name)
        log.debug("%s %s", self.address_string(), format % args)

    # -- answers ----------------------------------------------------------------------------
    def _send(self, status: int, body: bytes, ctype: str,
              headers: dict[str, str] | None = None) -> None:
        self.send_response(status)
        self.send_header("Content-Type", ctype)
        self.send_header("Content-Length", str(len(body)))
        self.send_header("Cache-Control", "no-store")
        for k, v in (headers or {}).items():
            self.send_header(k, v)
        self.end_headers()
        if self.command != "HEAD":
            self.wfile.write(body)

    def _json(self, status: int, payload: Any) -> None:
        body = json.dumps(payload, allow_nan=False, separators=(",", ":")).encode()
        self._send(status, body, "application/json")

    def _error(self, status: int, message: str) -> None:
        self._json(status, {"error": " ".join(str(message).split())})

    def _body(self) -> Any:
        length = int(self.headers.get("Content-Length") or 0)
        if length > MAX_BODY:
            raise _HTTPError(413, f"the request body is {length} bytes; at most {MAX_BODY}")
        raw = self.rfile.read(length) if length else b""
        if not raw:
            return {}
        try:
            return json.loads(raw)
        except (UnicodeDecodeError, json.JSONDecodeError) as exc:
            raise _HTTPError(400, f"the request body is not JSON: {exc}") from None

    def _query_request(self, query: str) -> Any:
        text = parse_qs(query).get("request", ["{}"])[0]
        try:
            return json.loads(text)
        except json.JSONDecodeError as exc:
            raise _HTTPError(400, f"?request= is not JSON: {exc}") from None

    # -- dispatch ---------------------------------------------------------------------------
    def do_GET(self) -> None:
        self._dispatch("GET")

    def do_HEAD(self) -> None:
        self._dispatch("GET")

    def do_POST(self) -> None:
        self._dispatch("POST")

    def do_DELETE(self) -> None:
        self._dispatch("DELETE")

    def _dispatch(self, method: str) -> None:
        url = urlsplit(self.path)
        try:
            body = self._body() if method == "POST" else None
            if method == "GET" and "request" in parse_qs(url.query):
                body = self._query_request(url.query)
            self._route(method, url.path, body)
        except _HTTPError as exc:
            self._error(exc.status, exc.message)
        except TuneRunning as exc:
            self._error(409, str(exc))
        except Busy as exc:
            self._error(503, str(exc))
        except Arm3dofError as exc:
            self._error(400, str(exc).splitlines()[0] if str(exc) else type(exc).__name__)
        except (BrokenPipeError, ConnectionResetError):
            pass
        except Exception as exc:  # a bug: one line to the client and the log, keep serving
            log.exception("app request %s %s failed", method, url.path)
            self._error(500, f"internal error: {type(exc).__name__}: {exc}")

    def _route(self, method: str, path: str, body: Any) -> None:
        api, tunes = self.server.api, self.server.tunes
        if method == "GET" and path in ("/", "/index.html"):
            return self._static("index.html")
        if method == "GET" and path.startswith("/static/"):
            return self._static(path[len("/static/"):])
        posts = {"/api/setup": api.setup, "/api/simulate": api.simulate,
                 "/api/tune": tunes.start, "/api/certificate": self._certificate}
        files = {"/api/gains.toml": self._gains, "/api/run.zip": self._zip,
                 "/api/scene.html": self._scene}
        if path == "/api/meta" and method == "GET":
            return self._json(200, api.meta())
        if path in files and method in ("GET", "POST"):
            return files[path](body or {})
        if path in posts:
            if method != "POST":
                raise _HTTPError(405, f"{path} takes POST with a JSON body")
            return self._json(202 if path == "/api/tune" else 200, posts[path](body))
        if path == "/api/tunes" and method == "GET":
            return self._json(200, [t.report() for t in tunes.tunes.values()])
        if path.startswith("/api/tune/"):
            tune_id = path[len("/api/tune/"):]
            if method == "GET":
                return self._json(200, tunes.get(tune_id).report())
            if method == "DELETE":
                return self._json(200, tunes.cancel(tune_id))
            raise _HTTPError(405, f"{path} takes GET or DELETE")
        raise _HTTPError(404, f"no such page or endpoint: {path} (the API is under /api/: "
                              "meta, setup, simulate, tune, certificate, gains.toml, "
                              "run.zip, scene.html)")

    def _static(self, name: str) -> None:
        if name == "plotly.min.js":
            path = plotly_js()
            if path is None:
                raise _HTTPError(404, "plotly is not installed: pip install 'arm3dof[app]'")
            return self._send(200, path.read_bytes(), "text/javascript; charset=utf-8",
                              {"Cache-Control": "max-age=86400"})
        if name not in STATIC:
            raise _HTTPError(404, f"no such file: /static/{name}")
        data = resources.files(__package__).joinpath("static", name).read_bytes()
        self._send(200, data, STATIC[name])

    def _certificate(self, body: Any) -> Any:
        from .certificate import certificate

        return certificate(self.server.api, body)

    def _gains(self, body: Any) -> None:
        from .downloads import gains_file

        text = gains_file(self.server.api, body)
        self._send(200, text.encode(), "application/toml; charset=utf-8",
                   {"Content-Disposition": 'attachment; filename="gains.toml"'})

    def _zip(self, body: Any) -> None:
        from .downloads import run_zip

        data = run_zip(self.server.api, body)
        self._send(200, data, "application/zip",
                   {"Content-Disposition": 'attachment; filename="run.zip"'})

    def _scene(self, body: Any) -> None:
        from .downloads import scene_html

        self._send(200, scene_html(self.server.api, body).encode(),
                   "text/html; charset=utf-8")


class _HTTPError(Exception):
    def __init__(self, status: int, message: str) -> None:
        super().__init__(message)
        self.status, self.message = status, message


class AppServer(ThreadingHTTPServer):
    """The app's server: :class:`~.api.AppAPI` and :class:`~.tunes.Tunes` behind the
    routes of the module docstring. ``url`` is where it listens."""

    daemon_threads = True

    def __init__(self, api: AppAPI, host: str = "127.0.0.1", port: int = 8050) -> None:
        self.api = api
        self.tunes = Tunes(api)
        super().__init__((host, port), _Handler)

    @property
    def url(self) -> str:
        host, port = self.server_address[:2]
        text = host.decode() if isinstance(host, bytes) else str(host)
        shown = f"[{text}]" if ":" in text else text
        return f"http://{shown}:{port}/"

    def start(self) -> threading.Thread:
        """Serve in a daemon thread (tests, the screenshot script); ``shutdown()`` stops it."""
        thread = threading.Thread(target=self.serve_forever, name="arm3dof-app", daemon=True)
        thread.start()
        return thread


def make_server(robot: Any = "arm3dof", host: str = "127.0.0.1", port: int = 8050,
                runs_dir: Path = Path("runs")) -> AppServer:
    """The app's server, bound (not yet serving): ``serve_forever()`` or ``start()``.

    Raises:
        OSError: the address is in use or cannot be bound.
    """
    return AppServer(AppAPI(robot, runs_dir=runs_dir), host, port)
