"""The LLM client: one chat-completion call at a time, cached, retried, budgeted and counted.

It talks to any OpenAI-compatible chat endpoint through the ``openai`` SDK: OpenAI itself
(the default, model gpt-4.1) or a local vLLM / Ollama / llama.cpp server given by
``LLMConfig.base_url`` (e.g. ``http://127.0.0.1:8000/v1``). Local servers accept any non-empty
key, so set e.g. ``OPENAI_API_KEY=local`` for them.

Every reply is stored in a :class:`~twolip.llm.cache.ResponseCache` under a key that
covers everything that shapes it (model, messages, sampling settings), so a rerun of an
experiment makes no request and ``offline=True`` reproduces it with no network or key at all.
The SDK's own retries are switched off: retries happen here so they are counted in
:class:`Usage` and their backoff is reproducible (jitter from a seeded numpy Generator).
"""

from __future__ import annotations

import email.utils
import functools
import logging
import math
import os
import ssl
import threading
import time
from contextlib import AbstractContextManager, nullcontext
from dataclasses import dataclass, field
from datetime import UTC, datetime
from types import EllipsisType, TracebackType
from typing import TYPE_CHECKING, Any

import numpy as np

from twolip.errors import (
    BudgetExhaustedError,
    LLMAuthenticationError,
    LLMConnectionError,
    LLMError,
    LLMResponseError,
    MissingAPIKeyError,
    OfflineCacheMissError,
    UnknownModelError,
)
from twolip.llm.cache import ResponseCache
from twolip.llm.config import LLMConfig, LLMReply, Usage
from twolip.llm.messages import cache_key, check_messages, describe_messages

if TYPE_CHECKING:
    import openai

__all__ = ["LLMClient"]

log = logging.getLogger(__name__)

MAX_RETRY_AFTER_S = 60.0  # a longer Retry-After is ignored in favour of our own backoff
MAX_BACKOFF_S = 60.0
_RETRYABLE_STATUS = frozenset({408, 409, 429})  # and every 5xx


# --- client -----------------------------------------------------------------------------------


@dataclass
class _Attempt:
    """Why one HTTP attempt failed, and whether another is worth making."""

    error: LLMError
    retryable: bool
    retry_after: float | None = None


@dataclass
class _State:
    sdk: openai.OpenAI | None = None
    cache: ResponseCache | None = None
    sent: int = 0  # requests sent to the server, for the budget
    lock: threading.Lock = field(default_factory=threading.Lock)


class LLMClient:
    """Chat completions with cache, retries, budget and usage counts; thread-safe.

    Construction has no side effects: the SDK client (and the key check) and the cache file
    are created on the first call that needs them.
    """

    def __init__(self, config: LLMConfig) -> None:
        self.config = config
        self.usage = Usage()
        self._state = _State()
        self._rng = np.random.default_rng(config.seed if config.seed is not None else 0)
        self._sleep = time.sleep

    # -- lazily created resources --

    def _cache(self) -> ResponseCache:
        with self._state.lock:
            if self._state.cache is None:
                self._state.cache = ResponseCache(self.config.resolved_cache_path())
            return self._state.cache

    def _sdk(self) -> openai.OpenAI:
        with self._state.lock:
            if self._state.sdk is None:
                self._state.sdk = self._make_sdk()
            return self._state.sdk

    def _make_sdk(self) -> openai.OpenAI:
        env = self.config.api_key_env
        key = os.environ.get(env, "").strip()
        if not key:
            raise MissingAPIKeyError(
                f"no API key: expected the environment variable {env} to hold the key for "
                f"{self.config.resolved_base_url()}, but it is unset or empty; set it "
                f"(export {env}=sk-...), or for a local vLLM/Ollama/llama.cpp server any "
                f"non-empty value (export {env}=local); replies already in the cache need no key "
                "(--offline, or LLMConfig(offline=True) in Python, answers from the cache only)"
            )
        import openai  # deferred: importing the SDK takes seconds and offline runs never need it

        url = self.config.resolved_base_url()
        http_client = None
        if url.startswith("http://"):
            # Plain HTTP (a local server) needs no TLS, but every SDK client would still load
            # the CA bundle (~0.1 s); share one verifying context for a redirect to https.
            http_client = openai.DefaultHttpxClient(verify=_shared_ssl_context())
        return openai.OpenAI(
            api_key=key,
            base_url=url,
            timeout=self.config.timeout_s,
            max_retries=0,
            http_client=http_client,
        )

    # -- the call --

    def complete(
        self, messages: list[dict[str, Any]], *, seed: int | EllipsisType | None = ...
    ) -> LLMReply:
        """The model's reply to ``messages`` (OpenAI chat format), from the cache if there.

        ``seed`` overrides ``LLMConfig.seed`` for this call (None sends no seed).
        """
        cfg = self.config
        check_messages(messages)
        call_seed = cfg.seed if isinstance(seed, EllipsisType) else seed
        key = cache_key(cfg.model, messages, cfg.temperature, cfg.top_p, call_seed, cfg.max_tokens)

        cache = self._cache()
        hit = cache.get(key)
        if hit is not None:
            with self._state.lock:
                self.usage.cache_hits += 1
            return LLMReply(hit.text, True, hit.prompt_tokens, hit.completion_tokens, key)

        if cfg.offline:
            raise OfflineCacheMissError(
                f"offline mode and no cached reply for model {cfg.model!r}, "
                f"{describe_messages(messages)}, key {key} in "
                f"{cache.path}; run once without --offline (LLMConfig(offline=False)) to fill the cache, or "
                "point --llm-cache (LLMConfig.cache_path) at the cache that holds this request"
            )
        sdk = self._sdk()  # raises MissingAPIKeyError before any budget is spent
        self._reserve_request()

        request: dict[str, Any] = {
            "model": cfg.model,
            "messages": messages,
            "temperature": cfg.temperature,
            "top_p": cfg.top_p,
            "max_tokens": cfg.max_tokens,
        }
        if call_seed is not None:
            request["seed"] = call_seed
        with self._endpoint_slot():
            text, prompt_tokens, completion_tokens = self._send(sdk, request)
        cache.put(key, request, text, prompt_tokens, completion_tokens)
        return LLMReply(text, False, prompt_tokens, completion_tokens, key)

    def _endpoint_slot(self) -> AbstractContextManager[object]:
        """A slot of the endpoint's shared concurrency limit (none without ``max_concurrent``)."""
        cfg = self.config
        if cfg.max_concurrent is None:
            return nullcontext()
        from twolip.llm.endpoint_limit import EndpointLimiter, dask_semaphore

        url = cfg.resolved_base_url()
        on_cluster = dask_semaphore(url, cfg.max_concurrent)
        if on_cluster is not None:  # a Dask worker: the limit spans the cluster
            return on_cluster
        folder = cfg.slots_dir or cfg.resolved_cache_path().parent / "llm-slots"
        return EndpointLimiter(url, cfg.max_concurrent, folder).slot()

    def _reserve_request(self) -> None:
        limit = self.config.max_requests
        with self._state.lock:
            if limit is not None and self._state.sent >= limit:
                raise BudgetExhaustedError(
                    f"request budget exhausted: this client already sent {self._state.sent} "
                    f"request(s), expected at most --max-requests {limit} (LLMConfig.max_requests); raise "
                    "it (or leave it unset for no limit), or rerun with the cache filled"
                )
            self._state.sent += 1

    def _send(self, sdk: openai.OpenAI, request: dict[str, Any]) -> tuple[str, int, int]:
        """One request, retried; returns (text, prompt tokens, completion tokens)."""
        import openai

        attempts = self.config.max_retries + 1
        for attempt in range(attempts):
            try:
                response = sdk.chat.completions.create(**request)
            except openai.APIError as exc:
                failure = self._classify(exc)
            except ValueError as exc:  # a 200 whose body is not JSON / not a chat.completion
                with self._state.lock:
                    self.usage.failures += 1
                raise LLMResponseError(
                    f"malformed reply from {self.config.resolved_base_url()}: {exc}; expected "
                    "chat.completion JSON; check that base_url points at an OpenAI-compatible "
                    "chat endpoint"
                ) from exc
            else:
                try:
                    text, prompt_tokens, completion_tokens = self._parse(response)
                except LLMResponseError:
                    with self._state.lock:
                        self.usage.failures += 1
                    raise
                with self._state.lock:
                    self.usage.requests += 1
                    self.usage.prompt_tokens += prompt_tokens
                    self.usage.completion_tokens += completion_tokens
                return text, prompt_tokens, completion_tokens
            with self._state.lock:
                self.usage.failures += 1
            if not failure.retryable:
                raise failure.error
            if attempt + 1 == attempts:
                raise type(failure.error)(
                    f"{failure.error} (gave up after {attempts} attempt(s); raise "
                    "LLMConfig.max_retries to keep trying longer)"
                ) from failure.error.__cause__
            delay = self._delay(attempt, failure.retry_after)
            log.warning(
                "LLM request failed (%s); retry %d/%d in %.2f s",
                failure.error,
                attempt + 1,
                attempts - 1,
                delay,
            )
            self._sleep(delay)
        raise AssertionError("unreachable")  # pragma: no cover

    def _delay(self, attempt: int, retry_after: float | None) -> float:
        if retry_after is not None and 0 <= retry_after <= MAX_RETRY_AFTER_S:
            return retry_after
        base = min(self.config.backoff_s * 2.0**attempt, MAX_BACKOFF_S)
        with self._state.lock:
            jitter = float(self._rng.uniform(0.5, 1.0))
        return base * jitter

    def _classify(self, exc: Exception) -> _Attempt:
        """Our typed error for an SDK error, and whether to retry it."""
        import openai

        cfg = self.config
        url = cfg.resolved_base_url()
        if isinstance(exc, openai.APITimeoutError):
            error: LLMError = LLMConnectionError(
                f"no reply from {url} within timeout_s={cfg.timeout_s:g} s (model {cfg.model!r}); "
                "expected a reply in time; raise LLMConfig.timeout_s for slow (local) models, "
                "or check that the server is not overloaded"
            )
            error.__cause__ = exc
            return _Attempt(error, retryable=True)
        if isinstance(exc, openai.APIConnectionError):
            cause = exc.__cause__ or exc
            what = "cannot connect to" if "Connect" in type(cause).__name__ else "lost the reply of"
            error = LLMConnectionError(
                f"{what} the LLM server at {url}: {type(cause).__name__}: {cause}; "
                "expected an OpenAI-compatible server there; check --base-url (LLMConfig.base_url) "
                "(e.g. http://127.0.0.1:8000/v1) and that the server is running"
            )
            error.__cause__ = exc
            return _Attempt(error, retryable=True)
        if not isinstance(exc, openai.APIStatusError):
            error = LLMResponseError(f"unexpected reply from {url}: {exc}")
            error.__cause__ = exc
            return _Attempt(error, retryable=False)

        status = exc.status_code
        message = _server_message(exc)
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
                f"{self._served_models()}; pass --model (LLMConfig.model) a model the server serves "
                "(local servers: the name it was started with or pulled)"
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
            retryable = status in _RETRYABLE_STATUS or status >= 500
            hint = (
                "the server is busy or failing; retried with backoff"
                if retryable
                else "the server refused the request; check the message and the LLMConfig"
            )
            error = LLMResponseError(
                f"request to {url} (model {cfg.model!r}) failed {said}; {hint}"
            )
            if retryable:
                retry_after = _retry_after(exc)
        error.__cause__ = exc
        return _Attempt(error, retryable=retryable, retry_after=retry_after)

    def _served_models(self) -> str:
        """The server's model list for an error message, best effort."""
        try:
            names = sorted(m.id for m in self._sdk().models.list())
        except Exception:  # the list is a hint only; the error being reported matters more
            return "the models it lists at /models (could not list them)"
        if not names:
            return "the models it serves (it lists none)"
        shown = ", ".join(repr(n) for n in names[:20])
        return shown + (f" and {len(names) - 20} more" if len(names) > 20 else "")

    def _parse(self, response: Any) -> tuple[str, int, int]:
        url = self.config.resolved_base_url()
        try:
            choice = response.choices[0]
            text = choice.message.content
            finish = getattr(choice, "finish_reason", None)
        except (AttributeError, IndexError, TypeError) as exc:
            raise LLMResponseError(
                f"malformed reply from {url}: expected a chat.completion with at least one "
                f"choice, got {response!r:.200}; check that base_url points at an "
                "OpenAI-compatible chat endpoint"
            ) from exc
        if not isinstance(text, str):
            raise LLMResponseError(
                f"the reply from {url} has no text content (finish_reason={finish!r}, "
                f"message {choice.message!r:.200}); expected a plain text answer"
            )
        if finish == "length":
            log.warning(
                "LLM reply was cut at max_tokens=%d (finish_reason=length); raise "
                "LLMConfig.max_tokens if the text is incomplete",
                self.config.max_tokens,
            )
        usage = getattr(response, "usage", None)
        prompt_tokens = int(getattr(usage, "prompt_tokens", 0) or 0)
        completion_tokens = int(getattr(usage, "completion_tokens", 0) or 0)
        return text, prompt_tokens, completion_tokens

    # -- lifetime --

    def close(self) -> None:
        """Release the HTTP connections and the cache file (idempotent)."""
        with self._state.lock:
            sdk, self._state.sdk = self._state.sdk, None
            cache, self._state.cache = self._state.cache, None
        if sdk is not None:
            sdk.close()
        if cache is not None:
            cache.close()

    def __enter__(self) -> LLMClient:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()

    def __repr__(self) -> str:
        return f"LLMClient(model={self.config.model!r}, base_url={self.config.base_url!r})"


@functools.cache
def _shared_ssl_context() -> ssl.SSLContext:
    return ssl.create_default_context()


def _server_message(exc: Any) -> str:
    body = getattr(exc, "body", None)
    if isinstance(body, dict) and isinstance(body.get("message"), str):
        return str(body["message"])
    if isinstance(body, str) and body.strip():
        return body.strip()[:300]
    return str(getattr(exc, "message", exc))


def _retry_after(exc: Any) -> float | None:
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
