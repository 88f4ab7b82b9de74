"""A wall-clock deadline for a blocking call that per-read timeouts cannot bound.

The SDK's timeout applies to each socket read, so a server that sends a byte now and then keeps
a request alive forever. :func:`call_within` runs the call on a helper thread and gives up at
the deadline; ``abandon`` then releases what the stuck call holds (the LLM client closes its
HTTP client, which ends the stuck read).
"""

from __future__ import annotations

import math
import threading
from collections.abc import Callable
from typing import Any, TypeVar

T = TypeVar("T")

MAX_TOKEN_COUNT = 10**9
"""A token count above this (far beyond any context window) is a server's error, read as 0."""


class DeadlineError(Exception):
    """The call ran past its deadline (internal: the client turns it into a typed error)."""


def call_within(fn: Callable[[], T], seconds: float, abandon: Callable[[], None]) -> T:
    """``fn()``, or :class:`DeadlineError` once ``seconds`` have passed (after ``abandon()``)."""
    box: dict[str, Any] = {}
    finished = threading.Event()

    def call() -> None:
        try:
            box["value"] = fn()
        except BaseException as exc:  # handed to the caller's thread below
            box["error"] = exc
        finally:
            finished.set()

    threading.Thread(target=call, name="twolip-deadline-call", daemon=True).start()
    if not finished.wait(seconds):
        threading.Thread(target=abandon, name="twolip-deadline-abandon", daemon=True).start()
        raise DeadlineError
    if "error" in box:
        raise box["error"]
    value: T = box["value"]
    return value


def token_count(value: Any, name: str, warn: Callable[[str], None]) -> int:
    """A usage count from a server as a sane int: missing, negative, non-integer or absurd
    values (``10**30`` would overflow the cache's SQLite integers) count as 0, with a warning."""
    if value is None:
        return 0
    if isinstance(value, bool) or not isinstance(value, int | float):
        warn(f"the server reported usage.{name}={value!r:.40}, not a number; counted as 0")
        return 0
    if not (math.isfinite(value) and 0 <= value <= MAX_TOKEN_COUNT):
        warn(f"the server reported usage.{name}={value!r:.40}, impossible; counted as 0")
        return 0
    return int(value)
