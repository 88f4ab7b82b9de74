"""The LLM client: a wall-clock deadline per attempt and per run that a server
trickling bytes cannot stretch, and usage counts that cannot overflow the cache."""

from __future__ import annotations

import time
from pathlib import Path

import pytest

from tests.llm_server import FakeOpenAIServer
from twolip.errors import LLMConnectionError, LLMResponseError
from twolip.llm.cache import ResponseCache
from twolip.llm.client import LLMClient
from twolip.llm.config import LLMConfig

HELLO = [{"role": "user", "content": "Write a feature."}]

pytestmark = pytest.mark.usefixtures("llm_env")


def _config(server: FakeOpenAIServer, tmp_path: Path, **changes: object) -> LLMConfig:
    options: dict[str, object] = {
        "base_url": server.base_url,
        "cache_path": tmp_path / "cache.sqlite",
        "backoff_s": 0.001,
        "timeout_s": 1.0,
        "max_retries": 0,
    }
    options.update(changes)
    return LLMConfig(**options)  # type: ignore[arg-type]


def test_trickling_server_is_cut_off_by_the_attempt_deadline(
    server: FakeOpenAIServer, tmp_path: Path
) -> None:
    # one byte every 0.2 s: each read is far within the 1 s timeout, the whole reply is not
    server.script([{"content": "x" * 200, "trickle": 0.2}])
    with LLMClient(_config(server, tmp_path)) as client:
        t0 = time.monotonic()
        with pytest.raises(LLMConnectionError, match="--llm-timeout") as info:
            client.complete(HELLO)
        took = time.monotonic() - t0
    assert took < 3.0, f"the deadline did not hold: {took:.1f} s"
    assert "whole reply" in str(info.value)
    assert client.usage.failures == 1 and client.usage.requests == 0


def test_retry_after_a_trickle_uses_a_fresh_connection(
    server: FakeOpenAIServer, tmp_path: Path
) -> None:
    server.script([{"content": "x" * 200, "trickle": 0.2}, {"content": "fine"}])
    with LLMClient(_config(server, tmp_path, max_retries=1)) as client:
        assert client.complete(HELLO).text == "fine"
    assert client.usage.failures == 1 and client.usage.requests == 1


def test_run_deadline_bounds_all_attempts(server: FakeOpenAIServer, tmp_path: Path) -> None:
    server.script([{"content": "x" * 200, "trickle": 0.2} for _ in range(10)])
    config = _config(server, tmp_path, timeout_s=5.0, max_retries=8, total_timeout_s=1.5)
    with LLMClient(config) as client:
        t0 = time.monotonic()
        with pytest.raises(LLMConnectionError, match=r"llm-total-timeout|llm-timeout"):
            client.complete(HELLO)
        assert time.monotonic() - t0 < 4.0
        with pytest.raises(LLMConnectionError, match="budget is spent"):
            client.complete([{"role": "user", "content": "again"}])


@pytest.mark.parametrize("count", [10**30, -5, 1e300])
def test_absurd_usage_counts_do_not_overflow_the_cache(
    count: float, server: FakeOpenAIServer, tmp_path: Path
) -> None:
    server.script([{"content": "ok", "completion_tokens": count, "prompt_tokens": count}])
    config = _config(server, tmp_path)
    with LLMClient(config) as client:
        reply = client.complete(HELLO)
    assert reply.text == "ok" and reply.completion_tokens == 0 and reply.prompt_tokens == 0
    with ResponseCache(tmp_path / "cache.sqlite") as cache:
        assert len(cache) == 1
    with LLMClient(config) as again:
        assert again.complete(HELLO).cached


@pytest.mark.parametrize(
    "raw",
    ["[" * 100_000 + "]" * 100_000, '{"choices": ' + "[" * 100_000 + "]" * 100_000 + "}"],
    ids=["deep-body", "deep-choices"],
)
def test_deeply_nested_http_body_is_a_malformed_reply(
    raw: str, silent_server: FakeOpenAIServer, tmp_path: Path
) -> None:
    silent_server.script([{"raw": raw}])
    with (
        LLMClient(_config(silent_server, tmp_path)) as client,
        pytest.raises(LLMResponseError, match="malformed reply"),
    ):
        client.complete(HELLO)
