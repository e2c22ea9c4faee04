"""The viewer's HTTP side: the page, its script, and the JSON and JPEG it polls (no build step).

    GET /               the page (static/index.html)      GET /viewer.js, /viewer.css
    GET /state.json     ``ViewerState.snapshot()``         GET /routes.json  both routes
    GET /frame.jpg      the latest camera frame (JPEG; ``X-Frame-Seq`` header)
    GET /healthz        "ok"

Read-only by construction: there is no handler for anything but GET, and the server holds no
publisher. Binds to the host it is given (127.0.0.1 by default).
"""

from __future__ import annotations

import json
import logging
import threading
from http import HTTPStatus
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from importlib.resources import files

from services.viewer.state import ViewerState

log = logging.getLogger("humanfollow.viewer")
_STATIC = {"/": ("index.html", "text/html; charset=utf-8"), "/index.html": ("index.html", "text/html; charset=utf-8"),
           "/viewer.js": ("viewer.js", "text/javascript; charset=utf-8"),
           "/viewer.css": ("viewer.css", "text/css; charset=utf-8")}


def _static(name: str) -> bytes:
    return files("services.viewer").joinpath("static", name).read_bytes()


class _Handler(BaseHTTPRequestHandler):
    state: ViewerState
    server_version = "humanfollow-viewer"

    def do_GET(self) -> None:  # noqa: N802 - the http.server API
        path = self.path.split("?", 1)[0]
        if path in _STATIC:
            name, kind = _STATIC[path]
            self._send(HTTPStatus.OK, kind, _static(name))
        elif path == "/state.json":
            self._send(HTTPStatus.OK, "application/json", json.dumps(self.state.snapshot()).encode())
        elif path == "/routes.json":
            self._send(HTTPStatus.OK, "application/json", json.dumps(self.state.routes()).encode())
        elif path == "/frame.jpg":
            latest = self.state.jpeg()
            if latest is None:
                self._send(HTTPStatus.NO_CONTENT, "text/plain", b"")
            else:
                self._send(HTTPStatus.OK, "image/jpeg", latest[1], {"X-Frame-Seq": str(latest[0])})
        elif path == "/healthz":
            self._send(HTTPStatus.OK, "text/plain", b"ok")
        else:
            self._send(HTTPStatus.NOT_FOUND, "text/plain", b"not found")

    def _send(self, status: HTTPStatus, kind: str, body: bytes, headers: dict[str, str] | None = None) -> None:
        self.send_response(status)
        self.send_header("Content-Type", kind)
        self.send_header("Content-Length", str(len(body)))
        self.send_header("Cache-Control", "no-store")
        for name, value in (headers or {}).items():
            self.send_header(name, value)
        self.end_headers()
        self.wfile.write(body)

    def log_message(self, format: str, *args: object) -> None:  # noqa: A002 - the http.server API
        log.debug("http: " + format, *args)


class PageServer:
    """A threaded HTTP server for the page, in a daemon thread; ``close()`` stops it."""

    def __init__(self, state: ViewerState, host: str, port: int) -> None:
        handler = type("Handler", (_Handler,), {"state": state})
        self.httpd = ThreadingHTTPServer((host, port), handler)
        self.httpd.daemon_threads = True
        self.port = self.httpd.server_address[1]
        self._thread = threading.Thread(target=self.httpd.serve_forever, kwargs={"poll_interval": 0.2},
                                        name="viewer-http", daemon=True)
        self._thread.start()
        log.info("viewer page on http://%s:%d/", host, self.port)

    def close(self) -> None:
        self.httpd.shutdown()
        self.httpd.server_close()
        self._thread.join(5)
