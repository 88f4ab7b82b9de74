"""What a failed chat-completion attempt means: our typed error, and whether to retry it.

The ``openai`` SDK raises its own exception types; this module maps each to a
:class:`~twolip.errors.LLMError` whose message says what was expected and how to fix it, and
reads the server's Retry-After, so :class:`~twolip.llm.client.LLMClient` only decides when to
try again.
"""

from __future__ import annotations

import email.utils
import math
from collections.abc import Callable
from dataclasses import dataclass
from datetime import UTC, datetime
from typing import Any

from twolip.errors import (
    LLMAuthenticationError,
    LLMConnectionError,
    LLMError,
    LLMResponseError,
    UnknownModelError,
)
from twolip.llm.config import LLMConfig

RETRYABLE_STATUS = frozenset({408, 409, 429})  # and every 5xx


@dataclass
class Attempt:
    """Why one HTTP attempt failed, and whether another is worth making."""

    error: LLMError
    retryable: bool
    retry_after: float | None = None


def timeout_error(cfg: LLMConfig, seconds: float) -> LLMConnectionError:
    """The error for a reply that did not arrive in time."""
    return LLMConnectionError(
        f"no complete reply from {cfg.resolved_base_url()} within {seconds:g} s (model "
        f"{cfg.model!r}; the whole reply must arrive within timeout_s={cfg.timeout_s:g} s); "
        "raise --llm-timeout (LLMConfig.timeout_s) for slow (local) models, or check that "
        "the server is not overloaded"
    )


def classify(exc: Exception, cfg: LLMConfig, served_models: Callable[[], str]) -> Attempt:
    """Our typed error for an SDK error, and whether to retry it (``served_models`` lists
    the server's models for an unknown-model message)."""
    import openai

    from twolip.llm.capped import refused_cause

    url = cfg.resolved_base_url()
    refused = refused_cause(exc)
    if refused is not None:  # the same request would get the same reply: no retry
        error: LLMError = LLMResponseError(
            f"the reply from {url} was refused: {refused}; expected an uncompressed chat "
            f"completion of at most max_response_bytes={cfg.max_response_bytes:,} bytes; check "
            "the server, or raise LLMConfig.max_response_bytes if such replies are expected"
        )
        error.__cause__ = exc
        return Attempt(error, retryable=False)
    if isinstance(exc, openai.APITimeoutError):
        error = timeout_error(cfg, cfg.timeout_s)
        error.__cause__ = exc
        return Attempt(error, retryable=True)
    if isinstance(exc, openai.APIConnectionError):
        cause = exc.__cause__ or exc
        what = "cannot connect to" if "Connect" in type(cause).__name__ else "lost the reply of"
        error = LLMConnectionError(
            f"{what} the LLM server at {url}: {type(cause).__name__}: {cause}; "
            "expected an OpenAI-compatible server there; check --base-url (LLMConfig.base_url) "
            "(e.g. http://127.0.0.1:8000/v1) and that the server is running"
        )
        error.__cause__ = exc
        return Attempt(error, retryable=True)
    if not isinstance(exc, openai.APIStatusError):
        error = LLMResponseError(f"unexpected reply from {url}: {exc}")
        error.__cause__ = exc
        return Attempt(error, retryable=False)

    status = exc.status_code
    message = server_message(exc)
    code = str(exc.code or "")
    said = f"(HTTP {status}, {code + ': ' if code else ''}{message})"
    retryable = False
    retry_after = None
    if status in (401, 403):
        verb = "rejected" if status == 401 else "denied access to"
        error = LLMAuthenticationError(
            f"the server at {url} {verb} the API key in ${cfg.api_key_env} {said}; "
            f"expected a valid key; set {cfg.api_key_env} to a current key "
            "(local servers: check the key the server was started with)"
        )
    elif code == "model_not_found" or (status == 404 and "model" in message.lower()):
        error = UnknownModelError(
            f"the server at {url} does not serve model {cfg.model!r} {said}; expected one of "
            f"{served_models()}; pass --model (LLMConfig.model) a model the server "
            "serves (local servers: the name it was started with or pulled)"
        )
    elif status == 404:
        error = LLMResponseError(
            f"{url}/chat/completions was not found {said}; expected an OpenAI-compatible "
            "base URL, which usually ends with /v1; check --base-url (LLMConfig.base_url)"
        )
    elif status == 429 and code == "insufficient_quota":
        error = LLMResponseError(
            f"the account behind ${cfg.api_key_env} has no quota left at {url} {said}; "
            "add credit or use another key; waiting will not help"
        )
    else:
        retryable = status in RETRYABLE_STATUS or status >= 500
        hint = (
            "the server is busy or failing; retried with backoff"
            if retryable
            else "the server refused the request; check the message and the LLMConfig"
        )
        error = LLMResponseError(f"request to {url} (model {cfg.model!r}) failed {said}; {hint}")
        if retryable:
            retry_after = retry_after_seconds(exc)
    error.__cause__ = exc
    return Attempt(error, retryable=retryable, retry_after=retry_after)


def server_message(exc: Any) -> str:
    body = getattr(exc, "body", None)
    if isinstance(body, dict) and isinstance(body.get("message"), str):
        return str(body["message"])
    if isinstance(body, str) and body.strip():
        return body.strip()[:300]
    return str(getattr(exc, "message", exc))


def retry_after_seconds(exc: Any) -> float | None:
    """The wait a 429/503 asks for, in seconds (Retry-After-Ms, Retry-After seconds or date)."""
    headers = getattr(getattr(exc, "response", None), "headers", None)
    if headers is None:
        return None
    ms = headers.get("retry-after-ms")
    if ms is not None:
        try:
            value = float(ms) / 1000.0
        except ValueError:
            value = math.nan
        if math.isfinite(value):
            return value
    raw = headers.get("retry-after")
    if raw is None:
        return None
    try:
        value = float(raw)
    except ValueError:
        try:
            when = email.utils.parsedate_to_datetime(raw)
        except (TypeError, ValueError):
            return None
        if when.tzinfo is None:
            when = when.replace(tzinfo=UTC)
        return max(0.0, (when - datetime.now(UTC)).total_seconds())
    return value if math.isfinite(value) else None
