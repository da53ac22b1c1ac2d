"""The drive's web server: one page, the dashcam and the numbers as a stream, the keys and the
questionnaire back. The standard library's threaded HTTP server on 127.0.0.1; nothing to install.

- ``GET /``: the page (dqn_btom/drive/page.html);
- ``GET /events``: Server-Sent Events, one per frame: the state and the dashcam as a JPEG data URL;
- ``POST /key``: ``{"key": "brake" | "accelerate" | "release"}``;
- ``POST /questionnaire``: ``{"answers": [nine boxes, 1-5], "comment": "..."}`` (questionnaire.py).

A request the server cannot take gets status 400 and one line of text.
"""

from __future__ import annotations

import base64
import json
import threading
from collections.abc import Callable
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from importlib import resources
from typing import Any

from dqn_btom.drive import questionnaire
from dqn_btom.drive.session import DriveSession

_BODY_LIMIT = 64 * 1024


class DriveServer(ThreadingHTTPServer):
    """Bound at once (a port taken fails here); serves ``session`` once it is set, and hands a
    questionnaire's record to ``on_answers``."""

    daemon_threads = True

    def __init__(self, host: str, port: int, show_belief: bool) -> None:
        super().__init__((host, port), _Handler)
        self.session: DriveSession | None = None
        self.on_answers: Callable[[dict[str, Any]], None] = lambda _record: None
        self.answered = threading.Event()
        self.closing = threading.Event()
        page = resources.files("dqn_btom.drive").joinpath("page.html").read_text(encoding="utf-8")
        settings = {"show_belief": show_belief, "items": questionnaire.ITEMS}
        self.page = page.replace("/*SETTINGS*/null", json.dumps(settings)).encode()

    @property
    def url(self) -> str:
        host, port = self.server_address[:2]
        return f"http://{host}:{port}/"


class _Handler(BaseHTTPRequestHandler):
    server: DriveServer

    def log_message(self, format: str, *args: Any) -> None:  # noqa: A002  (the base class's name)
        pass  # the session log is the record; no line per request on the terminal

    def do_GET(self) -> None:  # noqa: N802  (http.server's name)
        if self.path == "/":
            self._send(200, self.server.page, "text/html; charset=utf-8")
        elif self.path == "/events":
            self._events()
        else:
            self._send(404, b"not found\n", "text/plain")

    def do_POST(self) -> None:  # noqa: N802
        try:
            body = self._json()
            if self.path == "/key":
                self._key(body)
                self._send(204, b"", "text/plain")
            elif self.path == "/questionnaire":
                record = questionnaire.parse(body)
                self.server.on_answers(record)
                self.server.answered.set()
                reply = {k: record[k] for k in ("usefulness", "satisfying")}
                self._send(200, json.dumps(reply).encode(), "application/json")
            else:
                self._send(404, b"not found\n", "text/plain")
        except ValueError as error:
            self._send(400, f"{error}\n".encode(), "text/plain")

    def _json(self) -> Any:
        length = int(self.headers.get("Content-Length") or 0)
        if not 0 < length <= _BODY_LIMIT:
            raise ValueError(f"a JSON body of 1 to {_BODY_LIMIT} bytes is expected, got {length}")
        try:
            return json.loads(self.rfile.read(length))
        except (json.JSONDecodeError, UnicodeDecodeError) as error:
            raise ValueError(f"the body is not JSON: {error}") from None

    def _key(self, body: Any) -> None:
        key = body.get("key") if isinstance(body, dict) else None
        if key == "release":
            self.server.session.release()
        elif key in ("brake", "accelerate"):
            self.server.session.press(key)
        else:
            raise ValueError(f"key must be brake, accelerate or release, got {key!r}")

    def _events(self) -> None:
        self.send_response(200)
        self.send_header("Content-Type", "text/event-stream")
        self.send_header("Cache-Control", "no-store")
        self.end_headers()
        session, number = self.server.session, 0
        session.begin()
        try:
            while not self.server.closing.is_set():
                frame = session.frame_after(number, timeout=1.0)
                if frame is None:
                    self.wfile.write(b": waiting\n\n")  # a comment: finds a closed tab
                    self.wfile.flush()
                    continue
                number = frame.number
                image = "data:image/jpeg;base64," + base64.b64encode(frame.jpeg).decode()
                event = json.dumps({**frame.state, "frame": number, "image": image})
                self.wfile.write(f"data: {event}\n\n".encode())
                self.wfile.flush()
        except (BrokenPipeError, ConnectionResetError):
            session.release()  # the tab was closed: nobody holds a key any more

    def _send(self, status: int, body: bytes, kind: str) -> None:
        self.send_response(status)
        self.send_header("Content-Type", kind)
        self.send_header("Content-Length", str(len(body)))
        self.send_header("Cache-Control", "no-store")
        self.end_headers()
        self.wfile.write(body)
