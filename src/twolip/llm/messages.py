"""Chat messages: the check of their shape, the cache key that covers everything shaping a reply,
and a one-line digest for error messages."""

from __future__ import annotations

import hashlib
import json
from typing import Any

from twolip.errors import InvalidMessagesError

CACHE_KEY_VERSION = 1


def _canonical_json(value: Any) -> str:
    try:
        return json.dumps(
            value, sort_keys=True, separators=(",", ":"), ensure_ascii=False, allow_nan=False
        )
    except (TypeError, ValueError) as exc:
        raise InvalidMessagesError(
            f"messages must be plain JSON (dicts, lists, strings, numbers): {exc}"
        ) from exc


def cache_key(
    model: str,
    messages: list[dict[str, Any]],
    temperature: float,
    top_p: float,
    seed: int | None,
    max_tokens: int,
) -> str:
    """sha256 (hex) of the canonical JSON of everything that shapes the reply.

    Dict key order does not matter and ``0`` equals ``0.0``; anything else that differs
    (a single character of a message, an image's bytes, the seed) gives another key.
    """
    payload = {
        "v": CACHE_KEY_VERSION,
        "model": model,
        "messages": messages,
        "temperature": float(temperature),
        "top_p": float(top_p),
        "seed": seed,
        "max_tokens": int(max_tokens),
    }
    # surrogatepass: a re-prompt may quote a reply holding a lone surrogate (a JSON "\\ud800"
    # from the server); any other text encodes exactly as UTF-8, so keys are unchanged.
    return hashlib.sha256(_canonical_json(payload).encode("utf-8", "surrogatepass")).hexdigest()


MAX_REPROMPT_ERROR_CHARS = 8000
"""The problem a re-prompt states is cut to this length (it quotes the reply's own notes, one
per refused feature), so the conversation cannot grow by the reply's size on every attempt."""


def clip(text: str, limit: int) -> str:
    """``text`` cut to ``limit`` characters, saying how many were cut: what a prompt quotes
    back to the LLM (its own reply, the problems found in it) must not grow with it."""
    if len(text) <= limit:
        return text
    return text[:limit] + f"\n[... {len(text) - limit} more characters cut]"


def check_messages(messages: Any) -> None:
    if not isinstance(messages, list) or not messages:
        raise InvalidMessagesError(
            f"expected a non-empty list of chat messages, got {type(messages).__name__} "
            f"{messages!r:.80}; pass e.g. [{{'role': 'user', 'content': 'hello'}}]"
        )
    for i, message in enumerate(messages):
        if (
            not isinstance(message, dict)
            or not isinstance(message.get("role"), str)
            or not isinstance(message.get("content"), str | list)
        ):
            raise InvalidMessagesError(
                f"message {i} is {message!r:.120}: expected a dict with a string 'role' and a "
                "'content' that is a string or a list of parts "
                "(e.g. {'type': 'text', 'text': ...} or {'type': 'image_url', ...})"
            )


def _message_text(message: dict[str, Any]) -> str:
    content = message.get("content")
    if isinstance(content, str):
        return content
    parts = []
    for part in content or []:
        if isinstance(part, dict) and part.get("type") == "text":
            parts.append(str(part.get("text", "")))
        elif isinstance(part, dict):
            parts.append(f"<{part.get('type', 'part')}>")
    return " ".join(parts)


def describe_messages(messages: list[dict[str, Any]], width: int = 60) -> str:
    """A one-line digest of a conversation for error messages: roles and the last message."""
    roles = ",".join(str(m.get("role")) for m in messages)
    last = " ".join(_message_text(messages[-1]).split())
    if len(last) > width:
        last = last[: width - 3] + "..."
    return f"{len(messages)} message(s) [{roles}], last: {last!r}"
