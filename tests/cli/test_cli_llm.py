"""`twolip learn --proposer llm` end to end against a loopback OpenAI-compatible server.

The server's replies are scripted: this checks the plumbing (client, cache, offline mode, usage
stored with the model, transcripts), never what an LLM would propose.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from tests.llm_server import FakeOpenAIServer
from twolip.cli import main

FEATURES = {
    "features": [
        {
            "id": "a",
            "name": "bottom_row",
            "description": "the click is on the bottom row",
            "source": "def f(s, a):\n    r, c = a\n    return r == len(s) - 1\n",
        },
        {
            "id": "b",
            "name": "levels_with_other_pile",
            "description": "clicked token is level with the top of the other pile",
            "source": (
                "def f(s, a):\n    r, c = a\n    o = 1 - c\n    return s[r][c] == 'token' and "
                "s[r][o] == 'empty' and (r + 1 == len(s) or s[r + 1][o] == 'token')\n"
            ),
        },
    ]
}


def _learn(server: FakeOpenAIServer, tmp_path: Path, *extra: str) -> int:
    return main(
        [
            "learn",
            "TwoPileNim",
            "--demos",
            "0,1",
            "--proposer",
            "llm",
            "--base-url",
            server.base_url,
            "--model",
            "gpt-4.1",
            "--rounds",
            "1",
            "--llm-cache",
            str(tmp_path / "cache.sqlite"),
            "--out",
            str(tmp_path / "m.json"),
            "--quiet",
            *extra,
        ]
    )


def test_llm_learn_caches_and_records_usage(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("OPENAI_API_KEY", "test")
    reply = json.dumps(FEATURES)
    with FakeOpenAIServer(default={"content": reply}) as server:
        assert _learn(server, tmp_path) == 0
        first = len(server.requests)
        assert first >= 1
        model = json.loads((tmp_path / "m.json").read_text())
        usage = model["stats"]["llm_usage"]
        assert usage["requests"] == first
        assert usage["prompt_tokens"] > 0
        assert any(f["origin"] == "initial" for f in model["features"])
        assert (tmp_path / "m-llm").is_dir()
        # the same run again is answered from the cache: no request reaches the server
        assert _learn(server, tmp_path) == 0
        assert len(server.requests) == first
        model = json.loads((tmp_path / "m.json").read_text())
        assert model["stats"]["llm_usage"]["requests"] == 0
        assert model["stats"]["llm_usage"]["cache_hits"] == first


def test_offline_miss_names_the_request(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    with FakeOpenAIServer() as server:
        assert _learn(server, tmp_path, "--offline") == 2
        assert server.requests == []
    assert "cache" in capsys.readouterr().err


def test_missing_key_is_a_clear_error(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.delenv("OPENAI_API_KEY", raising=False)
    with FakeOpenAIServer() as server:
        assert _learn(server, tmp_path) == 2
    err = capsys.readouterr().err
    assert "OPENAI_API_KEY" in err
    assert "Traceback" not in err


def test_an_offline_miss_in_a_later_round_is_an_error_naming_the_key(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    """The cache holds the initial reply only: the first repair round misses. Offline, that is
    exit 2 naming the request's key, not a model learned from the initial library alone."""
    monkeypatch.setenv("OPENAI_API_KEY", "test")
    one_feature = json.dumps({"features": FEATURES["features"][:1]})
    with FakeOpenAIServer(default={"content": one_feature}) as server:
        assert _learn(server, tmp_path, "--rounds", "0") == 0  # fills the cache: initial only
        asked = len(server.requests)
        (tmp_path / "m.json").unlink()
        capsys.readouterr()
        assert _learn(server, tmp_path, "--rounds", "1", "--offline") == 2
        assert len(server.requests) == asked
    err = capsys.readouterr().err
    assert "offline mode and no cached reply" in err and "key " in err
    assert not (tmp_path / "m.json").exists()
