"""The LLM client: one chat-completion call at a time, cached, retried, budgeted and counted.

It talks to any OpenAI-compatible chat endpoint through the ``openai`` SDK: OpenAI itself
(the default, model gpt-4.1) or a local vLLM / Ollama / llama.cpp server given by
``LLMConfig.base_url`` (e.g. ``http://127.0.0.1:8000/v1``). Local servers accept any non-empty
key, so set e.g. ``OPENAI_API_KEY=local`` for them.

Every reply is stored in a :class:`~twolip.llm.cache.ResponseCache` under a key that
covers everything that shapes it (model, messages, sampling settings), so a rerun of an
experiment makes no request and ``offline=True`` reproduces it with no network or key at all.
The SDK's own retries are switched off: retries happen here (with tenacity) so they are
counted in :class:`Usage`, bounded by the run's time budget, and their backoff is reproducible
(jitter from a seeded numpy Generator).
"""

from __future__ import annotations

import functools
import importlib
import logging
import os
import ssl
import threading
import time
from contextlib import AbstractContextManager, nullcontext
from dataclasses import dataclass, field
from types import EllipsisType, TracebackType
from typing import TYPE_CHECKING, Any, cast

import numpy as np

from twolip.errors import (
    BudgetExhaustedError,
    LLMConfigError,
    LLMConnectionError,
    LLMResponseError,
    MissingAPIKeyError,
    OfflineCacheMissError,
)
from twolip.llm.cache import ResponseCache
from twolip.llm.capped import CappedTransport, ResponseRefusedError
from twolip.llm.config import LLMConfig, LLMReply, Usage, url_problem
from twolip.llm.deadline import DeadlineError, call_within, token_count
from twolip.llm.failures import Attempt, classify, timeout_error
from twolip.llm.messages import cache_key, check_messages, describe_messages

if TYPE_CHECKING:
    import openai
    import tenacity

__all__ = ["LLMClient"]

log = logging.getLogger(__name__)

MAX_RETRY_AFTER_S = 60.0  # a longer Retry-After is ignored in favour of our own backoff
MAX_BACKOFF_S = 60.0
MODEL_LIST_TIMEOUT_S = 10.0  # the model list only decorates an unknown-model message


# --- client -----------------------------------------------------------------------------------


class _RetryableError(Exception):
    """A failed attempt worth another (raised inside the retry loop only)."""

    def __init__(self, failure: Attempt) -> None:
        super().__init__(str(failure.error))
        self.failure = failure


def _failure_of(outcome: tenacity.Future | None) -> Attempt | None:
    """The failure a retried attempt's ``outcome`` holds, or None."""
    error = outcome.exception() if outcome is not None else None
    return error.failure if isinstance(error, _RetryableError) else None


@dataclass
class _State:
    sdk: openai.OpenAI | None = None
    cache: ResponseCache | None = None
    sent: int = 0  # requests sent to the server, for the budget
    deadline: float | None = None  # monotonic end of the run's time budget, from the first send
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
        problem = url_problem(url)
        if problem:  # $OPENAI_BASE_URL: LLMConfig checks only a base_url given to it
            raise LLMConfigError(f"the endpoint URL {problem}; set --base-url or OPENAI_BASE_URL")
        # Plain HTTP (a local server) needs no TLS, but every SDK client would still load the
        # CA bundle (~0.1 s); share one verifying context for a redirect to https.
        verify = _shared_ssl_context() if url.startswith("http://") else True
        http = _http_library(openai)
        transport = CappedTransport(
            http.HTTPTransport(verify=verify), self.config.max_response_bytes
        )
        http_client = openai.DefaultHttpxClient(transport=cast(Any, transport))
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
                f"{cache.path}; run once without --offline (LLMConfig(offline=False)) to fill "
                "the cache, or point --llm-cache (LLMConfig.cache_path) at the cache that holds "
                "this request"
            )
        sdk = self._sdk()  # raises MissingAPIKeyError before any budget is spent
        cache.check_writable()  # a reply that could not be kept is not asked for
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
                    f"request(s), expected at most --max-requests {limit} "
                    f"(LLMConfig.max_requests={limit}); raise it (or leave it unset), or rerun "
                    "with the cache filled"
                )
            self._state.sent += 1

    def _send(self, sdk: openai.OpenAI, request: dict[str, Any]) -> tuple[str, int, int]:
        """One request, retried (tenacity); returns (text, prompt tokens, completion tokens)."""
        import tenacity

        attempts = self.config.max_retries + 1
        retrying = tenacity.Retrying(
            stop=tenacity.stop_after_attempt(attempts),
            wait=self._wait,
            retry=tenacity.retry_if_exception_type(_RetryableError),
            before_sleep=self._log_retry,
            sleep=self._sleep,
        )
        sdks = [sdk]
        try:
            return retrying(self._attempt, sdks, request)
        except tenacity.RetryError as exc:
            failure = _failure_of(exc.last_attempt)
            if failure is None:  # pragma: no cover (only these are retried)
                raise
            raise type(failure.error)(
                f"{failure.error} (gave up after {attempts} attempt(s); raise "
                "--llm-retries (LLMConfig.max_retries) to keep trying longer)"
            ) from failure.error.__cause__

    def _attempt(self, sdks: list[openai.OpenAI], request: dict[str, Any]) -> tuple[str, int, int]:
        """One HTTP attempt on ``sdks[-1]``, counted in :attr:`usage`; a failure worth another
        attempt is raised as :class:`_RetryableError`, any other as its typed error."""
        import openai

        budget = self._attempt_budget()
        try:
            response = self._create_within(sdks[-1], request, budget)
        except DeadlineError:
            failure = Attempt(timeout_error(self.config, budget), retryable=True)
            sdks.append(self._sdk())  # the stuck one was closed; later attempts use a fresh one
        except (openai.APIError, ResponseRefusedError) as exc:  # the SDK may wrap ours
            failure = classify(exc, self.config, self._served_models)
        except (ValueError, RecursionError) as exc:  # a 200 that is no chat.completion JSON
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
        raise _RetryableError(failure)

    def _wait(self, retry_state: tenacity.RetryCallState) -> float:
        """Seconds before the next attempt: a short Retry-After, else exponential backoff with
        seeded jitter, cut to what is left of the run's time budget."""
        failure = _failure_of(retry_state.outcome)
        retry_after = failure.retry_after if failure is not None else None
        delay = self._delay(retry_state.attempt_number - 1, retry_after)
        deadline = self._state.deadline
        if deadline is not None:
            delay = max(0.0, min(delay, deadline - time.monotonic()))
        return delay

    def _log_retry(self, retry_state: tenacity.RetryCallState) -> None:
        failure = _failure_of(retry_state.outcome)
        log.warning(
            "LLM request failed (%s); retry %d/%d in %.2f s",
            failure.error if failure is not None else "unknown",
            retry_state.attempt_number,
            self.config.max_retries,
            retry_state.upcoming_sleep,
        )

    def _attempt_budget(self) -> float:
        """Seconds the next attempt may take: ``timeout_s``, cut to what is left of the run's
        ``total_timeout_s`` (started by the first request); none left is an error."""
        cfg = self.config
        now = time.monotonic()
        with self._state.lock:
            if self._state.deadline is None and cfg.total_timeout_s is not None:
                self._state.deadline = now + cfg.total_timeout_s
            deadline = self._state.deadline
        if deadline is None:
            return cfg.timeout_s
        left = deadline - now
        if left <= 0:
            raise LLMConnectionError(
                f"the run's LLM time budget is spent: total_timeout_s={cfg.total_timeout_s:g} s "
                f"of requests to {cfg.resolved_base_url()} (model {cfg.model!r}); raise "
                "--llm-total-timeout (LLMConfig.total_timeout_s), or check the server"
            )
        return min(cfg.timeout_s, left)

    def _create_within(self, sdk: openai.OpenAI, request: dict[str, Any], seconds: float) -> Any:
        """``sdk.chat.completions.create`` under a wall-clock deadline (see
        :mod:`twolip.llm.deadline`); a stuck SDK client is dropped, closed and replaced."""

        return call_within(
            lambda: sdk.chat.completions.create(**request, timeout=seconds),
            seconds,
            lambda: self._abandon(sdk),
        )

    def _abandon(self, sdk: openai.OpenAI) -> None:
        """Drop and close an SDK client stuck in a call; the next call makes a fresh one."""
        with self._state.lock:
            if self._state.sdk is sdk:
                self._state.sdk = None
        sdk.close()

    def _delay(self, attempt: int, retry_after: float | None) -> float:
        if retry_after is not None and 0 <= retry_after <= MAX_RETRY_AFTER_S:
            return retry_after
        base = min(self.config.backoff_s * 2.0**attempt, MAX_BACKOFF_S)
        with self._state.lock:
            jitter = float(self._rng.uniform(0.5, 1.0))
        return base * jitter

    def _served_models(self) -> str:
        """The server's model list for an error message, best effort, within
        :data:`MODEL_LIST_TIMEOUT_S` and what is left of the run's budget (a server trickling
        the list must not hold the run past its deadlines)."""
        try:
            sdk = self._sdk()
            seconds = min(MODEL_LIST_TIMEOUT_S, self._attempt_budget())

            def listed() -> list[str]:
                return sorted(m.id for m in sdk.models.list(timeout=seconds))

            names = call_within(listed, seconds, lambda: self._abandon(sdk))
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
        prompt_tokens = token_count(
            getattr(usage, "prompt_tokens", 0), "prompt_tokens", log.warning
        )
        completion_tokens = token_count(
            getattr(usage, "completion_tokens", 0), "completion_tokens", log.warning
        )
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


def _http_library(openai_module: Any) -> Any:
    """The httpx-style library the installed SDK's HTTP client is built on."""
    base = next(c for c in openai_module.DefaultHttpxClient.__mro__[1:] if c.__name__ == "Client")
    return importlib.import_module(base.__module__.partition(".")[0])


@functools.cache
def _shared_ssl_context() -> ssl.SSLContext:
    return ssl.create_default_context()
