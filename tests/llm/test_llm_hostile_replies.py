"""What a hostile endpoint or a damaged cache can do, and that none of it ends or hangs a run:
lone surrogates, fence lines built to make a regular expression backtrack, template floods,
re-prompts that would grow with the reply, a model list that never comes, bad URLs, a cache
that cannot keep what was paid for."""

from __future__ import annotations

import json
import sqlite3
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from tests.llm.test_client import make_config
from tests.llm_server import FakeOpenAIServer
from twolip.errors import CacheFileError, LLMConfigError, UnknownModelError
from twolip.induction.reply_json import ReplyError, extract_json, parse_reply
from twolip.induction.templates import (
    MAX_FEATURES_PER_REPLY,
    count_expansions,
    expand_all,
)
from twolip.llm import client as client_module
from twolip.llm.cache import ResponseCache
from twolip.llm.client import LLMClient
from twolip.llm.config import LLMConfig
from twolip.llm.endpoint_limit import EndpointLimiter
from twolip.llm.messages import cache_key
from twolip.llm.transcripts import TranscriptWriter

pytestmark = pytest.mark.usefixtures("llm_env")

HELLO = [{"role": "user", "content": "Write a feature."}]
LONE = "x\ud800y"


def _config(server: FakeOpenAIServer, tmp_path: Path, **changes: Any) -> LLMConfig:
    return make_config(server.base_url, tmp_path, **{"max_retries": 0, **changes})


def test_a_reply_with_a_lone_surrogate_is_cached_exactly_and_read_back(
    server: FakeOpenAIServer, tmp_path: Path
) -> None:
    server.script([{"content": LONE}])
    with LLMClient(_config(server, tmp_path)) as client:
        assert client.complete(HELLO).text == LONE
    with LLMClient(_config(server, tmp_path, offline=True)) as client:
        reply = client.complete(HELLO)
    assert reply.cached and reply.text == LONE
    # a re-prompt quoting it has a key too (and one that differs from the same text without)
    quoting = [*HELLO, {"role": "assistant", "content": LONE}]
    assert cache_key("m", quoting, 0, 1, 0, 9) != cache_key("m", HELLO, 0, 1, 0, 9)


def test_a_transcript_keeps_a_lone_surrogate_as_its_json_escape(tmp_path: Path) -> None:
    writer = TranscriptWriter(tmp_path, "t.jsonl", "test")
    writer.record({"reply": LONE})
    writer.write_text("reply.txt", LONE)
    assert json.loads((tmp_path / "t.jsonl").read_text("utf-8"))["reply"] == LONE
    assert (tmp_path / "reply.txt").read_text("utf-8") == "x\\ud800y"


def test_a_damaged_cache_row_is_a_cache_error_naming_its_key(tmp_path: Path) -> None:
    path = tmp_path / "c.sqlite"
    with ResponseCache(path) as cache:
        cache.put("k1", {"model": "m"}, "reply", 1, 2)
    with sqlite3.connect(path) as conn:
        conn.execute("UPDATE responses SET request = '{not json' WHERE key = 'k1'")
    with (
        ResponseCache(path) as cache,
        pytest.raises(CacheFileError, match=r"under key k1.*damaged"),
    ):
        cache.get("k1")


def test_a_cache_that_cannot_keep_a_reply_stops_before_the_request(
    server: FakeOpenAIServer, tmp_path: Path
) -> None:
    config = _config(server, tmp_path)
    ResponseCache(config.resolved_cache_path()).close()  # the file exists, then is read-only
    with LLMClient(config) as client:
        cache = client._cache()
        cache._conn = sqlite3.connect(  # what a read-only file or folder gives
            f"file:{cache.path}?mode=ro", uri=True, isolation_level=None, check_same_thread=False
        )
        with pytest.raises(CacheFileError, match="no request was sent"):
            client.complete(HELLO)
    assert server.requests == []


def test_an_unknown_model_error_does_not_wait_for_a_model_list_that_never_comes(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr(client_module, "MODEL_LIST_TIMEOUT_S", 0.3)
    with FakeOpenAIServer(enforce_models=True, models_delay=30) as server:
        config = _config(server, tmp_path, model="gpt-9")
        with LLMClient(config) as client, pytest.raises(UnknownModelError) as info:
            client.complete(HELLO)
    assert "could not list them" in str(info.value)


@pytest.mark.parametrize(
    "url", ["http://[::1", "http://host:abc/v1", "localhost:8000/v1", "ftp://x", "http://x/v1\n"]
)
def test_a_base_url_no_request_could_reach_is_refused_when_configured(url: str) -> None:
    with pytest.raises(LLMConfigError, match="base_url"):
        LLMConfig(base_url=url)


def test_a_bad_base_url_in_the_environment_is_refused_before_any_request(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("OPENAI_BASE_URL", "http://host:abc/v1")
    config = LLMConfig(cache_path=tmp_path / "c.sqlite")
    with LLMClient(config) as client, pytest.raises(LLMConfigError, match="OPENAI_BASE_URL"):
        client.complete(HELLO)


def test_a_slots_folder_that_is_a_file_is_a_config_error(tmp_path: Path) -> None:
    blocker = tmp_path / "llm-slots"
    blocker.write_text("in the way")
    limiter = EndpointLimiter("http://x/v1", 2, blocker)
    with pytest.raises(LLMConfigError, match="slot files"), limiter.slot():
        pass


def test_fence_lines_of_many_blanks_are_read_in_linear_time() -> None:
    """``` followed by thousands of blanks and no newline once made the fence pattern try
    every split of the blanks (quadratic: a 1 MB reply held the run for minutes)."""
    hostile = ("```" + " " * 20000 + "!\n") * 20
    with pytest.raises(ReplyError, match="no valid JSON object"):
        extract_json(hostile)
    assert extract_json('see:\n```json   \n{"features": []}\n```') == {"features": []}


def test_a_flood_of_templates_is_counted_not_expanded() -> None:
    from twolip.games import get_game
    from twolip.induction.reply_json import FeatureSpec

    tokens = get_game("Chase").tokens
    source = "return ${TOKEN} == ${TOKEN_A} != ${TOKEN_B} and ${DIR} and ${K}"
    spec = FeatureSpec("f", "n", source)
    assert count_expansions(spec, tokens) == 9 * 9 * 8 * 8 * 5
    flood = [FeatureSpec(f"f{i}", "n", source) for i in range(3000)]
    out, notes = expand_all(flood, tokens, rng=np.random.default_rng(0))
    assert len(out) == MAX_FEATURES_PER_REPLY
    assert {e.spec.id for e in out} == {f"f{i}" for i in range(MAX_FEATURES_PER_REPLY)}
    assert "2600 templates after the first 400 were not expanded" in notes[-2]
    assert f"expands to {400 * 64 + 2600 * 64} features" in notes[-1]


def test_a_reply_problem_quoting_huge_ids_is_cut_for_the_reprompt() -> None:
    huge = "i" * 1_000_000
    reply = {"features": [{"id": huge, "name": "n", "source": "${NOPE}"} for _ in range(12)]}
    with pytest.raises(ReplyError) as info:
        parse_reply(json.dumps(reply))
    assert len(str(info.value)) < 12 * 600 and "unknown placeholder" in str(info.value)
