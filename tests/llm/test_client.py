"""The LLM client against a real loopback HTTP server, through the real openai SDK."""

from __future__ import annotations

import dataclasses
import threading
import time
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import pytest

from tests.llm_server import FakeOpenAIServer, closed_port
from twolip.errors import (
    BudgetExhaustedError,
    InvalidMessagesError,
    LLMAuthenticationError,
    LLMConfigError,
    LLMConnectionError,
    LLMError,
    LLMResponseError,
    MissingAPIKeyError,
    OfflineCacheMissError,
    TwolipError,
    UnknownModelError,
)
from twolip.llm.client import LLMClient
from twolip.llm.config import LLMConfig, Usage, default_cache_path
from twolip.llm.failures import retry_after_seconds
from twolip.llm.messages import cache_key

HELLO = [{"role": "user", "content": "Write a feature."}]
PNG = "data:image/png;base64,iVBORw0KGgoAAAANSUhEUgAAAAEAAAABCAYAAAAfFcSJAAAADUlEQVR42mP8z8Bg"


pytestmark = pytest.mark.usefixtures("llm_env")


def make_config(base_url: str, tmp_path: Path, **changes: Any) -> LLMConfig:
    options: dict[str, Any] = {
        "base_url": base_url,
        "cache_path": tmp_path / "cache.sqlite",
        "backoff_s": 0.001,
        "timeout_s": 2.0,
        "max_retries": 2,
    }
    options.update(changes)
    return LLMConfig(**options)


def test_well_formed_reply(server: FakeOpenAIServer, tmp_path: Path) -> None:
    server.script([{"content": "def f(grid):\n    return True", "prompt_tokens": 11}])
    with LLMClient(make_config(server.base_url, tmp_path)) as client:
        reply = client.complete(HELLO)
    assert reply.text == "def f(grid):\n    return True"
    assert not reply.cached
    assert (reply.prompt_tokens, reply.completion_tokens) == (11, 4)
    assert len(reply.key) == 64
    (body,) = server.requests
    assert body["model"] == "gpt-4.1"
    assert body["messages"] == HELLO
    assert (body["temperature"], body["top_p"], body["seed"], body["max_tokens"]) == (
        0.0,
        1.0,
        0,
        4096,
    )
    assert server.headers[0]["authorization"] == "Bearer local"
    assert client.usage == Usage(requests=1, prompt_tokens=11, completion_tokens=4)


def test_construction_has_no_side_effects(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv("OPENAI_API_KEY")
    client = LLMClient(LLMConfig())  # no key, default cache folder, OpenAI URL: nothing happens
    client.close()
    assert not (tmp_path / "xdg").exists()


def test_sdk_client_for_openai_is_built_without_network(tmp_path: Path) -> None:
    client = LLMClient(LLMConfig(cache_path=tmp_path / "c.sqlite"))
    sdk = client._sdk()
    assert str(sdk.base_url).rstrip("/") == "https://api.openai.com/v1"
    assert sdk.max_retries == 0
    client.close()


def test_base_url_from_environment(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("OPENAI_BASE_URL", "http://127.0.0.1:8000/v1/")
    assert LLMConfig().resolved_base_url() == "http://127.0.0.1:8000/v1"
    assert (
        LLMConfig(base_url="http://127.0.0.1:1/v1").resolved_base_url() == "http://127.0.0.1:1/v1"
    )


def test_default_cache_path(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    assert default_cache_path() == tmp_path / "xdg" / "twolip" / "llm-cache.sqlite"
    monkeypatch.delenv("XDG_CACHE_HOME")
    assert default_cache_path() == Path.home() / ".cache" / "twolip" / "llm-cache.sqlite"
    assert LLMConfig().resolved_cache_path() == default_cache_path()


def test_a_cache_in_the_plain_folder_is_kept_where_the_platform_has_another(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    import platformdirs

    monkeypatch.setattr(platformdirs, "user_cache_path", lambda app: tmp_path / "Caches" / app)
    platform = tmp_path / "Caches" / "twolip" / "llm-cache.sqlite"
    assert default_cache_path() == platform  # nothing cached yet: the platform's folder
    plain = tmp_path / "xdg" / "twolip" / "llm-cache.sqlite"
    plain.parent.mkdir(parents=True)
    plain.write_bytes(b"")
    assert default_cache_path() == plain
    platform.parent.mkdir(parents=True)
    platform.write_bytes(b"")
    assert default_cache_path() == platform


@pytest.mark.parametrize(
    "first",
    [
        {"status": 429, "retry_after": 0},
        {"status": 500},
        {"status": 502},
        {"status": 503},
        {"drop": True},
    ],
    ids=["429", "500", "502", "503", "dropped"],
)
def test_transient_failure_then_success(
    server: FakeOpenAIServer, tmp_path: Path, first: dict[str, Any]
) -> None:
    server.script([first, {"content": "fine", "prompt_tokens": 5, "completion_tokens": 1}])
    with LLMClient(make_config(server.base_url, tmp_path)) as client:
        reply = client.complete(HELLO)
    assert reply.text == "fine"
    assert len(server.requests) == 2
    assert server.requests[0] == server.requests[1]
    assert client.usage == Usage(requests=1, failures=1, prompt_tokens=5, completion_tokens=1)


def test_retry_after_is_respected(server: FakeOpenAIServer, tmp_path: Path) -> None:
    server.script([{"status": 429, "retry_after": 0.3}, {"content": "fine"}])
    with LLMClient(make_config(server.base_url, tmp_path)) as client:
        start = time.monotonic()
        client.complete(HELLO)
    assert time.monotonic() - start >= 0.3


def test_long_retry_after_falls_back_to_backoff(server: FakeOpenAIServer, tmp_path: Path) -> None:
    server.script([{"status": 429, "retry_after": 3600}, {"content": "fine"}])
    with LLMClient(make_config(server.base_url, tmp_path)) as client:
        start = time.monotonic()
        client.complete(HELLO)
    assert time.monotonic() - start < 2.0


def test_backoff_is_exponential_and_reproducible(tmp_path: Path) -> None:
    def delays() -> list[float]:
        client = LLMClient(make_config("http://127.0.0.1:9/v1", tmp_path, backoff_s=1.0))
        return [client._delay(i, None) for i in range(4)]

    first = delays()
    assert first == delays()
    for i, delay in enumerate(first):
        assert 0.5 * 2**i <= delay <= 2**i


def test_slow_reply_times_out_after_retries(server: FakeOpenAIServer, tmp_path: Path) -> None:
    server.script([{"delay": 3.0, "content": "late"}] * 3)
    config = make_config(server.base_url, tmp_path, timeout_s=0.2, max_retries=2)
    with LLMClient(config) as client, pytest.raises(LLMConnectionError) as info:
        client.complete(HELLO)
    message = str(info.value)
    assert server.base_url in message
    assert "timeout_s=0.2" in message
    assert "3 attempt(s)" in message
    assert len(server.requests) == 3
    assert client.usage == Usage(failures=3)


def test_server_errors_exhaust_retries(server: FakeOpenAIServer, tmp_path: Path) -> None:
    server.script([{"status": 500, "error": {"message": "the GPU caught fire"}}] * 3)
    with LLMClient(make_config(server.base_url, tmp_path)) as client:
        with pytest.raises(LLMResponseError) as info:
            client.complete(HELLO)
        assert "HTTP 500" in str(info.value)
        assert "the GPU caught fire" in str(info.value)
        assert "3 attempt(s)" in str(info.value)
        assert client.usage == Usage(failures=3)
        assert len(client._cache()) == 0


def test_bad_request_is_not_retried(server: FakeOpenAIServer, tmp_path: Path) -> None:
    message = "max_tokens is too large: 99999999"
    server.script([{"status": 400, "error": {"message": message, "param": "max_tokens"}}])
    with LLMClient(make_config(server.base_url, tmp_path)) as client:
        with pytest.raises(LLMResponseError, match="max_tokens is too large"):
            client.complete(HELLO)
        assert client.usage == Usage(failures=1)
    assert len(server.requests) == 1


def test_insufficient_quota_is_not_retried(server: FakeOpenAIServer, tmp_path: Path) -> None:
    server.script([{"status": 429, "error": {"code": "insufficient_quota", "message": "pay up"}}])
    config = make_config(server.base_url, tmp_path)
    with LLMClient(config) as client, pytest.raises(LLMResponseError, match="no quota left"):
        client.complete(HELLO)
    assert len(server.requests) == 1


@pytest.mark.parametrize("value", [None, ""])
def test_missing_key(tmp_path: Path, monkeypatch: pytest.MonkeyPatch, value: str | None) -> None:
    if value is None:
        monkeypatch.delenv("OPENAI_API_KEY")
    else:
        monkeypatch.setenv("OPENAI_API_KEY", value)
    with LLMClient(make_config("http://127.0.0.1:9/v1", tmp_path)) as client:
        with pytest.raises(MissingAPIKeyError) as info:
            client.complete(HELLO)
        assert client.usage == Usage()
    message = str(info.value)
    assert "OPENAI_API_KEY" in message
    assert "export OPENAI_API_KEY=local" in message


def test_key_from_another_variable(
    server: FakeOpenAIServer, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("MY_VLLM_KEY", "secret-123")
    config = make_config(server.base_url, tmp_path, api_key_env="MY_VLLM_KEY")
    with LLMClient(config) as client:
        client.complete(HELLO)
    assert server.headers[0]["authorization"] == "Bearer secret-123"


def test_rejected_key(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("OPENAI_API_KEY", "sk-wrong-123")
    with FakeOpenAIServer(api_key="sk-right") as server:
        config = make_config(server.base_url, tmp_path)
        with LLMClient(config) as client, pytest.raises(LLMAuthenticationError) as info:
            client.complete(HELLO)
        assert len(server.requests) == 1  # not retried
    message = str(info.value)
    assert "rejected" in message
    assert "OPENAI_API_KEY" in message
    assert "401" in message
    assert "sk-wrong-123" not in message


def test_refused_connection(tmp_path: Path) -> None:
    url = f"http://127.0.0.1:{closed_port()}/v1"
    with LLMClient(make_config(url, tmp_path, max_retries=1)) as client:
        with pytest.raises(LLMConnectionError) as info:
            client.complete(HELLO)
        assert client.usage == Usage(failures=2)
    message = str(info.value)
    assert url in message
    assert "cannot connect" in message
    assert "base_url" in message


def test_base_url_without_v1(server: FakeOpenAIServer, tmp_path: Path) -> None:
    url = server.base_url.removesuffix("/v1")
    with (
        LLMClient(make_config(url, tmp_path)) as client,
        pytest.raises(LLMResponseError, match="/v1"),
    ):
        client.complete(HELLO)


def test_unknown_model_lists_served_models(tmp_path: Path) -> None:
    with FakeOpenAIServer(models=["gpt-4.1", "qwen2.5-coder"], enforce_models=True) as server:
        config = make_config(server.base_url, tmp_path, model="gpt-9")
        with LLMClient(config) as client, pytest.raises(UnknownModelError) as info:
            client.complete(HELLO)
        assert len(server.requests) == 1
    message = str(info.value)
    assert "'gpt-9'" in message
    assert "'qwen2.5-coder'" in message


def test_scripted_model_not_found(server: FakeOpenAIServer, tmp_path: Path) -> None:
    error = {"code": "model_not_found", "message": "The model `llama-9` does not exist"}
    server.script([{"status": 404, "error": error}])
    config = make_config(server.base_url, tmp_path, model="llama-9")
    with LLMClient(config) as client, pytest.raises(UnknownModelError, match="llama-9"):
        client.complete(HELLO)


def test_malformed_reply(server: FakeOpenAIServer, tmp_path: Path) -> None:
    server.script([{"raw": "<html>not json</html>"}, {"raw": '{"object": "list"}'}])
    with LLMClient(make_config(server.base_url, tmp_path)) as client:
        for _ in range(2):
            with pytest.raises(LLMResponseError, match="malformed reply"):
                client.complete(HELLO)
        assert len(client._cache()) == 0
        assert client.usage == Usage(failures=2)


def test_budget_exhausted(server: FakeOpenAIServer, tmp_path: Path) -> None:
    server.script([{"status": 500}, {"content": "one", "prompt_tokens": 3}])
    with LLMClient(make_config(server.base_url, tmp_path, max_requests=1)) as client:
        assert client.complete(HELLO).text == "one"  # the retry does not spend the budget
        with pytest.raises(BudgetExhaustedError, match="--max-requests 1"):
            client.complete([{"role": "user", "content": "another"}])
        assert client.complete(HELLO).cached  # cache hits are free
        assert client.usage == Usage(
            requests=1, cache_hits=1, failures=1, prompt_tokens=3, completion_tokens=1
        )
    assert len(server.requests) == 2


def test_zero_budget(server: FakeOpenAIServer, tmp_path: Path) -> None:
    config = make_config(server.base_url, tmp_path, max_requests=0)
    with LLMClient(config) as client, pytest.raises(BudgetExhaustedError):
        client.complete(HELLO)
    assert server.requests == []


def test_second_identical_call_is_cached(server: FakeOpenAIServer, tmp_path: Path) -> None:
    server.script([{"content": "first", "prompt_tokens": 7, "completion_tokens": 2}])
    with LLMClient(make_config(server.base_url, tmp_path)) as client:
        first = client.complete(HELLO)
        second = client.complete([dict(m) for m in HELLO])
    assert len(server.requests) == 1
    assert second == dataclasses.replace(first, cached=True)
    assert client.usage == Usage(requests=1, cache_hits=1, prompt_tokens=7, completion_tokens=2)
    with LLMClient(make_config(server.base_url, tmp_path)) as again:  # persists across clients
        assert again.complete(HELLO).cached
    assert len(server.requests) == 1


@pytest.mark.parametrize(
    ("changes", "call"),
    [
        ({"temperature": 0.7}, {}),
        ({"top_p": 0.9}, {}),
        ({"seed": 1}, {}),
        ({"seed": None}, {}),
        ({}, {"seed": 5}),
        ({"model": "qwen2.5-coder"}, {}),
        ({"max_tokens": 100}, {}),
        ({}, {"messages": [{"role": "user", "content": "Write a feature!"}]}),
        ({}, {"messages": [{"role": "system", "content": "Be brief."}, *HELLO]}),
    ],
    ids=[
        "temperature",
        "top_p",
        "seed",
        "no-seed",
        "call-seed",
        "model",
        "max_tokens",
        "text",
        "system",
    ],
)
def test_cache_miss_when_request_differs(
    filled_cache: Path, changes: dict[str, Any], call: dict[str, Any]
) -> None:
    # offline, a miss shows as an error instead of a request
    config = make_config("http://127.0.0.1:9/v1", filled_cache.parent, offline=True, **changes)
    messages = call.pop("messages", HELLO)
    with LLMClient(config) as client, pytest.raises(OfflineCacheMissError):
        client.complete(messages, **call)


@pytest.fixture
def filled_cache(server: FakeOpenAIServer, tmp_path: Path) -> Path:
    server.script([{"content": "filled"}])
    with LLMClient(make_config(server.base_url, tmp_path)) as client:
        client.complete(HELLO)
    return tmp_path / "cache.sqlite"


def test_identical_request_hits_filled_cache(filled_cache: Path) -> None:
    config = make_config("http://127.0.0.1:9/v1", filled_cache.parent, offline=True)
    with LLMClient(config) as client:
        assert client.complete([{"content": "Write a feature.", "role": "user"}]).text == "filled"
        assert client.complete(HELLO, seed=0).cached


@pytest.mark.parametrize(
    ("config_seed", "call_seed", "sent"), [(0, ..., 0), (3, 7, 7), (None, ..., None)]
)
def test_seed_sent(
    server: FakeOpenAIServer,
    tmp_path: Path,
    config_seed: int | None,
    call_seed: Any,
    sent: int | None,
) -> None:
    with LLMClient(make_config(server.base_url, tmp_path, seed=config_seed)) as client:
        client.complete(HELLO, seed=call_seed)
    assert server.requests[0].get("seed", "absent") == ("absent" if sent is None else sent)


def test_cache_key_is_canonical() -> None:
    base = cache_key("gpt-4.1", HELLO, 0.0, 1.0, 0, 4096)
    reordered = [{"content": "Write a feature.", "role": "user"}]
    assert cache_key("gpt-4.1", reordered, 0, 1, 0, 4096) == base
    assert cache_key("gpt-4.1", HELLO, 0.0, 1.0, None, 4096) != base
    assert cache_key("gpt-4.1", HELLO, 0.0, 1.0, 0, 4095) != base
    with pytest.raises(InvalidMessagesError):
        cache_key("gpt-4.1", [{"role": "user", "content": object()}], 0.0, 1.0, 0, 4096)


def test_offline_answers_from_cache_without_key_or_server(
    server: FakeOpenAIServer, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    server.script([{"content": "remembered"}])
    with LLMClient(make_config(server.base_url, tmp_path)) as client:
        key = client.complete(HELLO).key
    monkeypatch.delenv("OPENAI_API_KEY")
    url = f"http://127.0.0.1:{closed_port()}/v1"
    with LLMClient(make_config(url, tmp_path, offline=True)) as client:
        reply = client.complete(HELLO)
        assert (reply.text, reply.cached, reply.key) == ("remembered", True, key)
        question = [{"role": "user", "content": "A question never asked before, quite long " * 5}]
        with pytest.raises(OfflineCacheMissError) as info:
            client.complete(question)
        assert client.usage == Usage(cache_hits=1)
    message = str(info.value)
    missing = cache_key("gpt-4.1", question, 0.0, 1.0, 0, 4096)
    assert "'gpt-4.1'" in message
    assert missing in message
    assert "A question never asked" in message
    assert str(tmp_path / "cache.sqlite") in message
    assert "offline=False" in message
    assert len(server.requests) == 1


def test_cache_hit_needs_no_key(
    server: FakeOpenAIServer, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    with LLMClient(make_config(server.base_url, tmp_path)) as client:
        client.complete(HELLO)
    monkeypatch.delenv("OPENAI_API_KEY")
    with LLMClient(make_config(server.base_url, tmp_path)) as client:
        assert client.complete(HELLO).cached
        with pytest.raises(MissingAPIKeyError):
            client.complete([{"role": "user", "content": "new"}])


def test_image_content_is_sent_and_cached(server: FakeOpenAIServer, tmp_path: Path) -> None:
    messages: list[dict[str, Any]] = [
        {"role": "system", "content": "You see a grid game."},
        {
            "role": "user",
            "content": [
                {"type": "text", "text": "Where should I click?"},
                {"type": "image_url", "image_url": {"url": PNG}},
            ],
        },
    ]
    server.script([{"content": "click (1, 2)"}])
    with LLMClient(make_config(server.base_url, tmp_path)) as client:
        first = client.complete(messages)
        second = client.complete(messages)
        other = [messages[0], {**messages[1], "content": [messages[1]["content"][0]]}]
        assert not client.complete(other).cached
    assert server.requests[0]["messages"] == messages
    assert first.prompt_tokens == 5 + 4 + 85
    assert second.cached
    assert second.text == "click (1, 2)"
    assert len(server.requests) == 2


def test_concurrent_threads_share_one_client(server: FakeOpenAIServer, tmp_path: Path) -> None:
    errors: list[BaseException] = []
    with LLMClient(make_config(server.base_url, tmp_path)) as client:

        def ask(i: int) -> None:
            try:
                for _ in range(2):
                    client.complete([{"role": "user", "content": f"question {i}"}])
            except BaseException as exc:  # surfaced by the assertion below
                errors.append(exc)

        threads = [threading.Thread(target=ask, args=(i,)) for i in range(8)]
        for thread in threads:
            thread.start()
        for thread in threads:
            thread.join()
    assert errors == []
    assert len(server.requests) == 8
    assert client.usage.requests == 8
    assert client.usage.cache_hits == 8


def test_usage_json_and_add() -> None:
    total = Usage(requests=1, cache_hits=2, prompt_tokens=3, completion_tokens=4, failures=5)
    total.add(Usage(requests=10, failures=1))
    assert total.to_json() == {
        "requests": 11,
        "cache_hits": 2,
        "prompt_tokens": 3,
        "completion_tokens": 4,
        "failures": 6,
    }


@pytest.mark.parametrize(
    "changes",
    [
        {"temperature": -0.1},
        {"top_p": 0.0},
        {"max_tokens": 0},
        {"timeout_s": 0},
        {"max_retries": -1},
        {"backoff_s": -1},
        {"max_requests": -1},
        {"model": ""},
        {"api_key_env": ""},
    ],
)
def test_invalid_config(changes: dict[str, Any]) -> None:
    with pytest.raises(LLMConfigError, match="invalid LLMConfig"):
        LLMConfig(**changes)


@pytest.mark.parametrize(
    "messages",
    [[], "hello", [{"content": "no role"}], [{"role": "user", "content": 3}], ["text"]],
)
def test_invalid_messages(tmp_path: Path, messages: Any) -> None:
    config = make_config("http://127.0.0.1:9/v1", tmp_path)
    with LLMClient(config) as client, pytest.raises(InvalidMessagesError, match="expected"):
        client.complete(messages)


def test_errors_are_typed() -> None:
    for error in (
        MissingAPIKeyError,
        LLMConnectionError,
        UnknownModelError,
        BudgetExhaustedError,
        OfflineCacheMissError,
        LLMResponseError,
        LLMAuthenticationError,
    ):
        assert issubclass(error, LLMError)
    assert issubclass(LLMError, TwolipError)


@pytest.mark.parametrize(
    ("headers", "expected"),
    [
        ({}, None),
        ({"retry-after": "2"}, 2.0),
        ({"retry-after": "0.5"}, 0.5),
        ({"retry-after-ms": "250", "retry-after": "9"}, 0.25),
        ({"retry-after": "Thu, 01 Jan 1970 00:00:00 GMT"}, 0.0),
        ({"retry-after": "soon"}, None),
    ],
)
def test_retry_after_parsing(headers: dict[str, str], expected: float | None) -> None:
    response = SimpleNamespace(headers=headers)
    assert retry_after_seconds(SimpleNamespace(response=response)) == expected


def test_fake_server_lists_models_and_fails_when_idle(tmp_path: Path) -> None:
    import openai

    with FakeOpenAIServer(models=["a", "b"], default=None) as server:
        sdk = openai.OpenAI(api_key="local", base_url=server.base_url, max_retries=0)
        assert [m.id for m in sdk.models.list()] == ["a", "b"]
        with pytest.raises(openai.InternalServerError, match="script is used up"):
            sdk.chat.completions.create(model="a", messages=[{"role": "user", "content": "x"}])
        sdk.close()
        assert server.pending == 0


def test_fake_server_responder(tmp_path: Path) -> None:
    def echo(body: dict[str, Any]) -> dict[str, Any]:
        return {"content": body["messages"][-1]["content"].upper()}

    with FakeOpenAIServer(responder=echo) as server:
        server.script([{"content": "scripted first"}])
        with LLMClient(make_config(server.base_url, tmp_path)) as client:
            assert client.complete([{"role": "user", "content": "a"}]).text == "scripted first"
            assert client.complete([{"role": "user", "content": "b"}]).text == "B"


def test_a_reply_over_the_byte_cap_is_refused_without_retry(
    server: FakeOpenAIServer, tmp_path: Path
) -> None:
    server.script([{"content": "x" * 50_000}, {"content": "small"}])
    config = make_config(server.base_url, tmp_path, max_response_bytes=8192)
    with LLMClient(config) as client, pytest.raises(LLMResponseError) as caught:
        client.complete(HELLO)
    message = str(caught.value)
    assert "refused" in message and "50," in message and "8,192" in message
    assert "max_response_bytes" in message
    assert len(server.requests) == 1, "the same request would get the same reply: no retry"
    with LLMClient(config) as client:  # a reply under the cap is read as usual
        assert client.complete(HELLO).text == "small"


def test_the_byte_cap_stops_a_body_without_a_length_and_refuses_compression() -> None:
    import gzip

    import openai

    from twolip.llm.capped import CappedTransport, ResponseRefusedError, refused_cause
    from twolip.llm.client import _http_library

    http = _http_library(openai)  # the SDK's own httpx-style library

    def handler(request: Any) -> Any:
        n = int(request.url.params["n"])
        if request.url.params.get("gzip"):
            body = gzip.compress(b"z" * 100_000)
            return http.Response(200, content=body, headers={"content-encoding": "gzip"})
        assert request.headers["accept-encoding"] == "identity"
        return http.Response(200, content=iter([b"y" * 1000] * n))  # chunked: no length

    capped = CappedTransport(http.MockTransport(handler), 4500)
    with http.Client(transport=capped) as client:
        assert client.get("http://test/", params={"n": 4}).content == b"y" * 4000
        with pytest.raises(ResponseRefusedError, match="more than the cap of 4,500") as caught:
            client.get("http://test/", params={"n": 50})
        with pytest.raises(ResponseRefusedError, match="compressed"):
            client.get("http://test/", params={"n": 0, "gzip": 1})
    wrapped = RuntimeError("the SDK's wrapper")
    wrapped.__cause__ = caught.value
    assert refused_cause(wrapped) is caught.value
    assert refused_cause(RuntimeError("other")) is None


@pytest.mark.parametrize("bad", [0, 1023, True, 2.5, None])
def test_max_response_bytes_is_checked(bad: Any) -> None:
    with pytest.raises(LLMConfigError, match="max_response_bytes"):
        LLMConfig(max_response_bytes=bad)
