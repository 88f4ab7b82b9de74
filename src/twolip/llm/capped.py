"""A cap on the bytes of one HTTP response, so a hostile or broken server cannot fill memory.

The wall-clock limit of an attempt (:mod:`twolip.llm.deadline`) bounds a slow reply, not a fast
one: a server on a fast link can send gigabytes within it. :class:`CappedTransport` wraps the
SDK's HTTP transport: it asks for an uncompressed reply, refuses a compressed one (whose
decoded size the cap could not bound), refuses one whose ``Content-Length`` is over the cap,
and otherwise reads the body itself, stopping once it passes the cap. The SDK buffers every
non-streaming reply anyway, so reading it here costs nothing.

The transport is duck-typed (``handle_request``, ``close`` and the context manager) and builds
its response with the inner response's own class, so it serves whichever httpx-style library
the installed SDK is built on.
"""

from __future__ import annotations

from types import TracebackType
from typing import Any


class ResponseRefusedError(Exception):
    """A response body over the cap, or compressed; the SDK wraps it, so callers look for it
    among the exception's causes (:func:`refused_cause`)."""


class CappedTransport:
    """``inner`` (an httpx-style transport) with every response body limited to ``limit``
    bytes."""

    def __init__(self, inner: Any, limit: int) -> None:
        if limit < 1:
            raise ValueError(f"the response cap must be >= 1 byte, got {limit}")
        self._inner, self._limit = inner, limit

    def handle_request(self, request: Any) -> Any:
        request.headers["accept-encoding"] = "identity"
        response = self._inner.handle_request(request)
        try:
            encoding = response.headers.get("content-encoding", "identity").strip().lower()
            if encoding not in ("", "identity"):
                raise ResponseRefusedError(
                    f"the response is compressed ({encoding}) although an uncompressed one was "
                    "asked for, so its size cannot be bounded"
                )
            declared = response.headers.get("content-length", "")
            if declared.isdigit() and int(declared) > self._limit:
                raise ResponseRefusedError(
                    f"the response body has {int(declared):,} bytes, over the cap of "
                    f"{self._limit:,}"
                )
            chunks, seen = [], 0
            for chunk in response.stream:
                seen += len(chunk)
                if seen > self._limit:
                    raise ResponseRefusedError(
                        f"the response body has more than the cap of {self._limit:,} bytes"
                    )
                chunks.append(chunk)
        finally:
            response.close()
        return type(response)(
            status_code=response.status_code,
            headers=response.headers,
            content=b"".join(chunks),
            request=request,
            extensions=response.extensions,
        )

    def close(self) -> None:
        self._inner.close()

    def __enter__(self) -> CappedTransport:
        self._inner.__enter__()
        return self

    def __exit__(
        self,
        kind: type[BaseException] | None,
        value: BaseException | None,
        traceback: TracebackType | None,
    ) -> None:
        self._inner.__exit__(kind, value, traceback)


def refused_cause(exc: BaseException) -> ResponseRefusedError | None:
    """The :class:`ResponseRefusedError` among ``exc`` and its causes, if any."""
    seen: set[int] = set()
    node: BaseException | None = exc
    while node is not None and id(node) not in seen:
        if isinstance(node, ResponseRefusedError):
            return node
        seen.add(id(node))
        node = node.__cause__ or node.__context__
    return None
