"""A scripted OpenAI-compatible chat server on 127.0.0.1, for testing LLM code with the real SDK.

Usage::

    with FakeOpenAIServer() as server:
        server.script([{"status": 429, "retry_after": 0}, {"content": "def f(): ..."}])
        config = LLMConfig(base_url=server.base_url, ...)   # and OPENAI_API_KEY=local
        ...
        assert len(server.requests) == 2

Each POST /v1/chat/completions takes the next scripted item; an item is a dict of

- ``content``: the reply text (a 200 chat.completion with usage);
- ``status`` (+ optional ``error``: the OpenAI error object, ``retry_after``: seconds for the
  Retry-After header): an error reply;
- ``delay``: seconds to wait before answering (combines with the others);
- ``drop``: True closes the connection without any response;
- ``raw``: a string sent as the 200 body verbatim (for malformed replies);
- ``trickle``: seconds between bytes: the 200 reply's body goes out one byte at a time (a
  server that defeats per-read timeouts);
- ``prompt_tokens`` / ``completion_tokens`` / ``finish_reason`` / ``model``: override the
  reply's fields.

When the script is empty the server answers ``default`` (an item, by default
``{"content": "ok"}``; None answers 500), or calls
``responder(request_body) -> item`` if given. ``GET /v1/models`` lists ``models``; with
``enforce_models`` other models get OpenAI's 404 ``model_not_found``; with ``api_key`` other
bearer tokens get 401. It binds loopback only, serves on daemon threads, and on exit stops,
wakes delayed handlers and closes every open connection.
"""

from __future__ import annotations

import contextlib
import json
import socket
import threading
import time
from collections import deque
from collections.abc import Callable, Iterable, Sequence
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from types import TracebackType
from typing import Any

Item = dict[str, Any]

DEFAULT_REPLY: Item = {"content": "ok"}

_ERROR_TYPES = {
    400: ("invalid_request_error", None),
    401: ("invalid_request_error", "invalid_api_key"),
    403: ("invalid_request_error", "permission_denied"),
    404: ("invalid_request_error", "not_found"),
    429: ("requests", "rate_limit_exceeded"),
}


def error_body(status: int, message: str | None = None, code: str | None = None) -> Item:
    """An OpenAI-style error body for ``status``."""
    kind, default_code = _ERROR_TYPES.get(status, ("server_error", None))
    return {
        "error": {
            "message": message or f"scripted error {status}",
            "type": kind,
            "param": None,
            "code": code if code is not None else default_code,
        }
    }


def _count_tokens(messages: Any) -> int:
    """A stand-in tokenizer: words of text parts, 85 per image (OpenAI's low-detail cost)."""
    total = 0
    for message in messages if isinstance(messages, list) else []:
        content = message.get("content") if isinstance(message, dict) else None
        parts = [{"type": "text", "text": content}] if isinstance(content, str) else content
        for part in parts or []:
            if not isinstance(part, dict):
                continue
            if part.get("type") == "text":
                total += len(str(part.get("text", "")).split())
            else:
                total += 85
    return total


class _Server(ThreadingHTTPServer):
    daemon_threads = True
    fake: FakeOpenAIServer


class _Handler(BaseHTTPRequestHandler):
    protocol_version = "HTTP/1.1"
    timeout = 30  # an idle keep-alive connection is closed after this
    server: _Server

    def log_message(self, format: str, *args: Any) -> None:  # keep test output clean
        pass

    def setup(self) -> None:
        super().setup()
        # headers and body go out in two writes; without this, Nagle adds ~40 ms per reply
        self.connection.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        self.server.fake._register(self.connection)

    def finish(self) -> None:
        try:
            super().finish()
        finally:
            self.server.fake._unregister(self.connection)

    def _send_json(self, status: int, body: Any, headers: dict[str, str] | None = None) -> None:
        data = body if isinstance(body, bytes) else json.dumps(body).encode()
        try:
            self.send_response(status)
            self.send_header("Content-Type", "application/json")
            self.send_header("Content-Length", str(len(data)))
            for name, value in (headers or {}).items():
                self.send_header(name, value)
            self.end_headers()
            self.wfile.write(data)
            self.wfile.flush()
        except OSError:  # the client gave up (e.g. timed out) before the reply
            self.close_connection = True

    def do_GET(self) -> None:
        fake = self.server.fake
        if self.path.rstrip("/") != "/v1/models":
            self._send_json(404, error_body(404, f"unknown path {self.path}"))
            return
        if fake.models_delay:
            fake._stopping.wait(fake.models_delay)
        data = [{"id": m, "object": "model", "created": 0, "owned_by": "fake"} for m in fake.models]
        self._send_json(200, {"object": "list", "data": data})

    def do_POST(self) -> None:
        fake = self.server.fake
        length = int(self.headers.get("Content-Length") or 0)
        raw = self.rfile.read(length)
        if self.path.rstrip("/") != "/v1/chat/completions":
            self._send_json(404, error_body(404, f"unknown path {self.path}"))
            return
        try:
            body = json.loads(raw)
        except json.JSONDecodeError:
            self._send_json(400, error_body(400, "request body is not JSON"))
            return
        item = fake._next(body, {k.lower(): v for k, v in self.headers.items()})
        if item.get("delay"):
            fake._stopping.wait(float(item["delay"]))
        if item.get("drop"):
            self.close_connection = True
            with contextlib.suppress(OSError):
                self.connection.shutdown(socket.SHUT_RDWR)
            return
        auth = self.headers.get("Authorization", "")
        if fake.api_key is not None and auth != f"Bearer {fake.api_key}":
            self._send_json(401, error_body(401, "Incorrect API key provided."))
            return
        model = body.get("model")
        if fake.enforce_models and model not in fake.models:
            message = f"The model `{model}` does not exist or you do not have access to it."
            self._send_json(404, error_body(404, message, "model_not_found"))
            return
        if body.get("stream"):
            self._send_json(400, error_body(400, "streaming is not supported by the fake"))
            return
        if "status" in item and int(item["status"]) != 200:
            status = int(item["status"])
            headers = {}
            if item.get("retry_after") is not None:
                headers["Retry-After"] = str(item["retry_after"])
            err = item.get("error")
            payload = (
                {"error": {**error_body(status)["error"], **err}} if err else error_body(status)
            )
            self._send_json(status, payload, headers)
            return
        if "raw" in item:
            self._send_json(200, str(item["raw"]).encode())
            return
        if item.get("trickle"):
            self._trickle(json.dumps(fake._completion(body, item)).encode(), float(item["trickle"]))
            return
        self._send_json(200, fake._completion(body, item))

    def _trickle(self, data: bytes, gap: float) -> None:
        fake = self.server.fake
        try:
            self.send_response(200)
            self.send_header("Content-Type", "application/json")
            self.send_header("Content-Length", str(len(data)))
            self.end_headers()
            self.wfile.flush()
            for i in range(len(data)):
                if fake._stopping.wait(gap):
                    break
                self.wfile.write(data[i : i + 1])
                self.wfile.flush()
        except OSError:  # the client gave up, as it should
            pass
        self.close_connection = True


class FakeOpenAIServer:
    """A scripted chat-completions server on 127.0.0.1 (context manager; see the module doc)."""

    def __init__(
        self,
        *,
        models: Sequence[str] = ("gpt-4.1",),
        enforce_models: bool = False,
        api_key: str | None = None,
        default: Item | None = DEFAULT_REPLY,
        responder: Callable[[Item], Item] | None = None,
        models_delay: float = 0.0,
    ) -> None:
        self.models = tuple(models)
        self.models_delay = models_delay  # seconds before GET /v1/models answers
        self.enforce_models = enforce_models
        self.api_key = api_key
        self.default: Item = (
            dict(default)
            if default is not None
            else {"status": 500, "error": {"message": "the fake server's script is used up"}}
        )
        self.responder = responder
        self.requests: list[Item] = []  # every chat request body, in arrival order
        self.headers: list[dict[str, str]] = []  # their HTTP headers, names in lower case
        self._queue: deque[Item] = deque()
        self._lock = threading.Lock()
        self._stopping = threading.Event()
        self._connections: set[socket.socket] = set()
        self._httpd: _Server | None = None
        self._thread: threading.Thread | None = None
        self._ids = 0

    # -- scripting --

    def script(self, items: Iterable[Item]) -> None:
        """Queue replies for the next requests, in order."""
        items = list(items)
        for item in items:
            if not isinstance(item, dict):
                raise TypeError(f"script items must be dicts, got {item!r}")
        with self._lock:
            self._queue.extend(items)

    @property
    def pending(self) -> int:
        """Scripted replies not yet used."""
        with self._lock:
            return len(self._queue)

    def _next(self, body: Item, headers: dict[str, str]) -> Item:
        with self._lock:
            self.requests.append(body)
            self.headers.append(headers)
            if self._queue:
                return self._queue.popleft()
        if self.responder is not None:
            return self.responder(body)
        return self.default

    def _completion(self, body: Item, item: Item) -> Item:
        with self._lock:
            self._ids += 1
            n = self._ids
        content = str(item.get("content", ""))
        prompt = int(item.get("prompt_tokens", _count_tokens(body.get("messages"))))
        completion = int(item.get("completion_tokens", len(content.split())))
        return {
            "id": f"chatcmpl-fake{n}",
            "object": "chat.completion",
            "created": int(time.time()),
            "model": item.get("model", body.get("model", "fake")),
            "system_fingerprint": "fp_fake",
            "choices": [
                {
                    "index": 0,
                    "message": {"role": "assistant", "content": content, "refusal": None},
                    "logprobs": None,
                    "finish_reason": item.get("finish_reason", "stop"),
                }
            ],
            "usage": {
                "prompt_tokens": prompt,
                "completion_tokens": completion,
                "total_tokens": prompt + completion,
            },
        }

    # -- lifetime --

    def _register(self, conn: socket.socket) -> None:
        with self._lock:
            self._connections.add(conn)

    def _unregister(self, conn: socket.socket) -> None:
        with self._lock:
            self._connections.discard(conn)

    @property
    def port(self) -> int:
        if self._httpd is None:
            raise RuntimeError("the server is not running; use it as a context manager")
        return int(self._httpd.server_address[1])

    @property
    def base_url(self) -> str:
        return f"http://127.0.0.1:{self.port}/v1"

    def start(self) -> FakeOpenAIServer:
        self._stopping.clear()
        self._httpd = _Server(("127.0.0.1", 0), _Handler)
        self._httpd.fake = self
        self._thread = threading.Thread(
            target=self._httpd.serve_forever, kwargs={"poll_interval": 0.05}, daemon=True
        )
        self._thread.start()
        return self

    def stop(self) -> None:
        self._stopping.set()
        if self._httpd is not None:
            self._httpd.shutdown()
            self._httpd.server_close()
        with self._lock:
            connections, self._connections = self._connections, set()
        for conn in connections:
            with contextlib.suppress(OSError):
                conn.shutdown(socket.SHUT_RDWR)
        if self._thread is not None:
            self._thread.join(timeout=5)
        self._httpd = None
        self._thread = None

    def __enter__(self) -> FakeOpenAIServer:
        return self.start()

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.stop()


def closed_port() -> int:
    """A loopback port nothing listens on (bound, read, released), for refused connections."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as sock:
        sock.bind(("127.0.0.1", 0))
        return int(sock.getsockname()[1])
