"""A loopback HTTP server speaking the OpenAI chat API, scripted per request."""

from __future__ import annotations

import json
import sys
import threading
import time
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer


class Script:
    """What the server does per request, in order: ("ok", text) | ("status", code) | ("slow", s, text) | ("garbage",)."""

    def __init__(self, steps):
        self.steps = list(steps)
        self.requests: list[dict] = []
        self.headers: list[dict] = []


class _Server(ThreadingHTTPServer):
    def handle_error(self, request, client_address):
        # A client that gave up on a "slow" answer (its timeout is what the test checks)
        # closed the socket the answer is written to: expected, not worth a traceback.
        if not isinstance(sys.exc_info()[1], (BrokenPipeError, ConnectionResetError)):
            super().handle_error(request, client_address)


def serve_script(script: Script) -> ThreadingHTTPServer:
    """Serve ``script`` on a loopback port in a daemon thread (``server.shutdown()`` stops it)."""

    class Handler(BaseHTTPRequestHandler):
        def log_message(self, *args):  # keep test output clean
            pass

        def do_POST(self):  # noqa: N802 (http.server's naming)
            body = json.loads(self.rfile.read(int(self.headers["Content-Length"])))
            script.requests.append(body)
            script.headers.append(dict(self.headers))
            step = script.steps.pop(0) if script.steps else ("status", 500)
            if step[0] == "status":
                self.send_response(step[1])
                self.end_headers()
                self.wfile.write(b"server error")
                return
            if step[0] == "slow":
                time.sleep(step[1])
                step = ("ok", step[2])
            payload = (
                b"<html>not json"
                if step[0] == "garbage"
                else json.dumps({"choices": [{"message": {"role": "assistant", "content": step[1]}}]}).encode()
            )
            self.send_response(200)
            self.send_header("Content-Type", "application/json")
            self.send_header("Content-Length", str(len(payload)))
            self.end_headers()
            self.wfile.write(payload)

    server = _Server(("127.0.0.1", 0), Handler)
    threading.Thread(target=server.serve_forever, daemon=True).start()
    return server
