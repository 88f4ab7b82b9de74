"""LLM replies and feature faults: unusable replies say so, fields from a reply are
capped, parse bombs in a reply do not end `twolip learn`, feature failures while acting are
counted per episode, and control characters never reach the terminal raw."""

from __future__ import annotations

import json
import logging
from pathlib import Path

import numpy as np
import pytest

from tests.llm_server import FakeOpenAIServer
from twolip.cli import main
from twolip.evaluation import evaluate
from twolip.features.library import Feature, FeatureLibrary
from twolip.games import get_game
from twolip.induction.reply_json import MAX_DESCRIPTION_CHARS, MAX_NAME_CHARS, parse_reply
from twolip.policy.dnf import DNF
from twolip.policy.learned import LearnedPolicy
from twolip.safe_io import terminal_safe

GOOD_SOURCE = "def f(s, a):\n    r, c = a\n    return r == len(s) - 1\n"
OTHER_SOURCE = "def f(s, a):\n    r, c = a\n    return s[r][c] == 'token'\n"
BOMB = "def f(s, a):\n    return " + "not " * 4000 + "True\n"


def _learn(server: FakeOpenAIServer, tmp_path: Path) -> int:
    argv = ["learn", "TwoPileNim", "--demos", "0,1", "--proposer", "llm"]
    argv += ["--base-url", server.base_url, "--model", "m", "--rounds", "1", "--llm-retries", "0"]
    argv += ["--llm-cache", str(tmp_path / "c.sqlite"), "--out", str(tmp_path / "m.json")]
    return main([*argv, "--quiet"])


@pytest.mark.parametrize(
    "content",
    ["", "I cannot help with that.", '{"features": "none"}', '{"features": [{"id": 3}]}'],
    ids=["empty", "plain-text", "schema-features-string", "schema-bad-item"],
)
def test_unusable_replies_say_so(
    content: str,
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
) -> None:
    monkeypatch.setenv("OPENAI_API_KEY", "local")
    with FakeOpenAIServer(default={"content": content}) as server:
        assert _learn(server, tmp_path) == 2
    err = capsys.readouterr().err.strip()
    assert "replies were unusable" in err and "survived filtering" not in err
    assert len(err.splitlines()) == 1 and "Traceback" not in err


def test_a_parse_bomb_in_a_reply_is_one_refused_feature(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("OPENAI_API_KEY", "local")
    reply = {
        "features": [
            {"id": "bomb", "name": "bomb", "source": BOMB},
            {
                "id": "deep",
                "name": "deep",
                "source": "def f(s, a):\n    return " + "lambda: " * 2000 + "1\n",
            },
            {"id": "a", "name": "bottom", "source": GOOD_SOURCE},
            {"id": "b", "name": "token", "source": OTHER_SOURCE},
        ]
    }
    with FakeOpenAIServer(default={"content": json.dumps(reply)}) as server:
        assert _learn(server, tmp_path) == 0
    model = json.loads((tmp_path / "m.json").read_text())
    assert {f["name"] for f in model["features"]} <= {"bottom", "token"}


def test_fields_from_a_reply_are_capped() -> None:
    huge = "x" * 5_000_000
    reply = {"features": [{"id": "a", "name": huge, "source": GOOD_SOURCE, "description": huge}]}
    (spec,) = parse_reply(json.dumps(reply))
    assert len(spec.name) <= MAX_NAME_CHARS and len(spec.description) <= MAX_DESCRIPTION_CHARS
    long_source = {"features": [{"id": "a", "name": "a", "source": GOOD_SOURCE + "#" * 30_000}]}
    with pytest.raises(ValueError, match="limit"):
        parse_reply(json.dumps(long_source))


def test_feature_failures_are_counted_per_episode(caplog: pytest.LogCaptureFixture) -> None:
    game = get_game("TwoPileNim")
    boom = "def f(s, a):\n    raise ValueError('boom')\n"
    library = FeatureLibrary([Feature("boom", "boom", "source", boom)])
    policy = LearnedPolicy(
        "TwoPileNim", library, [DNF([[(0, True)]])], np.array([1.0]), [0], seed=0
    )
    codes = game.canonical_codes()[10:12]
    try:
        with caplog.at_level(logging.WARNING, logger="twolip.evaluation"):
            report = evaluate(
                game,
                policy.act,
                codes,
                [10, 11],
                split="test",
                horizon=3,
                failures=policy.feature_failures,
            )
        count, first = policy.feature_failures()
    finally:
        policy.close()
    assert all(e.feature_failures >= 1 for e in report.episodes)
    assert sum(e.feature_failures for e in report.episodes) == count
    assert "boom" in str(first)
    warnings = [r for r in caplog.records if "failed or timed out" in r.getMessage()]
    assert len(warnings) == 1, "one warning per evaluation, not one per episode"
    assert "in 2 of 2 episodes" in warnings[0].getMessage()
    assert "instances 10, 11" in warnings[0].getMessage()
    assert report.to_json()["instances"][0]["feature_failures"] >= 1


def test_control_characters_are_escaped_on_the_terminal(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    evil = "\x1b[2J\x1b]0;pwned\x07name\r\u202e"
    lib = {
        "features": [
            {
                "id": "e",
                "name": evil,
                "source": "def f(s, a):\n    raise ValueError('\x1b[31mred')\n",
            },
            {"id": "ok", "name": "ok", "source": GOOD_SOURCE},
        ]
    }
    path = tmp_path / "lib.json"
    path.write_text(json.dumps(lib))
    assert main(["features", "check", str(path), "--task", "TwoPileNim", "--demos", "0"]) == 0
    captured = capsys.readouterr()
    for text in (captured.out, captured.err):
        assert "\x1b" not in text and "\u202e" not in text and "\x07" not in text
    assert "\\x1b" in captured.out
    assert terminal_safe("a\tb\nc") == "a\tb\nc"


def test_learn_against_a_trickling_server_ends_at_llm_timeout(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    import time

    monkeypatch.setenv("OPENAI_API_KEY", "local")
    reply = json.dumps({"features": [{"id": "a", "name": "a", "source": GOOD_SOURCE}]})
    argv = ["learn", "TwoPileNim", "--demos", "0", "--proposer", "llm", "--model", "m"]
    argv += ["--llm-timeout", "1", "--llm-retries", "1", "--rounds", "1", "--quiet"]
    argv += ["--llm-cache", str(tmp_path / "c.sqlite"), "--out", str(tmp_path / "m.json")]
    with FakeOpenAIServer(default={"content": reply, "trickle": 0.2}) as server:
        t0 = time.monotonic()
        assert main([*argv, "--base-url", server.base_url]) == 2
        took = time.monotonic() - t0
    lines = capsys.readouterr().err.strip().splitlines()
    errors = [line for line in lines if line.startswith("twolip: error:")]
    assert len(errors) == 1 and "--llm-timeout" in errors[0] and "--llm-retries" in errors[0]
    # the rest is the retry's warning (--quiet shows warnings), one line each
    assert all(line.startswith("twolip: warning: LLM request failed") for line in lines[:-1])
    assert lines[-1] == errors[0]
    assert took < 10, f"two 1 s attempts took {took:.1f} s"
