"""LLMProposer against a loopback OpenAI-compatible server, through the real openai SDK.

Every reply here is scripted by the test: these tests check plumbing (prompting, re-prompting,
parsing, transcripts, the repair loop's acceptance rule), and nothing in them is what an LLM
said or a measure of how well an LLM proposes features.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from tests.llm_server import FakeOpenAIServer
from twolip.data import ContrastiveDataset, Demonstration, build_dataset, collect_demonstrations
from twolip.errors import LLMResponseError, OfflineCacheMissError, TwolipError, UnusableRepliesError
from twolip.features.collisions import find_collisions
from twolip.features.library import Feature, FeatureLibrary
from twolip.games import Game, get_game
from twolip.induction.evidence import encode_collisions, representatives
from twolip.induction.llm_proposer import LLMProposer
from twolip.induction.loop import RepairRequest, induce_library
from twolip.induction.prompting import initial_prompt, library_text, source_excerpt
from twolip.llm.client import LLMClient
from twolip.llm.config import LLMConfig

NIM = get_game("TwoPileNim")
TOKEN_SRC = "def f(s, a):\n    r, c = a\n    return s[r][c] == ${TOKEN}\n"
# Scripted features for TwoPileNim demos 0 and 1 (chosen by hand for these tests).
BOTTOM = "def f(s, a):\n    r, c = a\n    return r == len(s) - 1\n"
OTHER_EMPTY = "def f(s, a):\n    r, c = a\n    return s[r][1 - c] == 'empty'\n"
LEVEL = (
    "def f(s, a):\n    r, c = a\n    o = 1 - c\n    return s[r][c] == 'token' and "
    "s[r][o] == 'empty' and (r + 1 == len(s) or s[r + 1][o] == 'token')\n"
)


def reply(*features: tuple[str, str, str]) -> str:
    """A reply JSON from (name, description, source) triples."""
    return json.dumps(
        {
            "features": [
                {"id": f"x{i}", "name": n, "description": d, "source": s}
                for i, (n, d, s) in enumerate(features)
            ]
        }
    )


GOOD = reply(("clicked_token", "The clicked cell holds TOKEN.", TOKEN_SRC))


pytestmark = pytest.mark.usefixtures("llm_env")


@pytest.fixture
def server(silent_server: FakeOpenAIServer) -> FakeOpenAIServer:
    return silent_server


@pytest.fixture(scope="module")
def demos() -> list[Demonstration]:
    return collect_demonstrations(NIM, [0, 1])


@pytest.fixture(scope="module")
def data(demos: list[Demonstration]) -> ContrastiveDataset:
    return build_dataset(NIM, demos)


def make_client(server: FakeOpenAIServer, tmp_path: Path, **changes: Any) -> LLMClient:
    options: dict[str, Any] = {
        "base_url": server.base_url,
        "cache_path": tmp_path / "cache.sqlite",
        "backoff_s": 0.001,
        "timeout_s": 5.0,
        "max_retries": 0,
    }
    options.update(changes)
    return LLMClient(LLMConfig(**options))


def user_text(body: dict[str, Any], index: int = -1) -> str:
    return str(body["messages"][index]["content"])


# ------------------------------------------------------------------------------ initial
def test_initial_prompt_is_messages_with_the_demonstrations(demos: list[Demonstration]) -> None:
    messages = initial_prompt(NIM, demos, prompt_chars=24_000)
    assert [m["role"] for m in messages] == ["system", "user"]
    user = messages[1]["content"]
    for section in (
        "# ENVIRONMENT",
        "# TEMPLATE CONSTRAINTS",
        "# DEMONSTRATIONS",
        "# OUTPUT FORMAT",
    ):
        assert section in user
    assert NIM.rules in user
    assert "the expert clicks (5, 1), which holds token" in user
    assert "${TOKEN_A}" in user and "coordinate-constant" in user
    assert "$" not in user.replace("${", "")  # every template placeholder was filled
    assert sum(len(m["content"]) for m in messages) <= 24_000
    small = initial_prompt(NIM, demos, prompt_chars=9_000)
    assert sum(len(m["content"]) for m in small) <= 9_000
    assert "Omitted to fit the prompt budget" in small[1]["content"]


def test_well_formed_reply(
    server: FakeOpenAIServer, tmp_path: Path, demos: list[Demonstration], data: ContrastiveDataset
) -> None:
    server.script([{"content": GOOD}])
    with make_client(server, tmp_path) as client:
        proposer = LLMProposer(client, demos, transcript_dir=tmp_path / "tr")
        features = proposer.initial(NIM, data)
        assert client.usage.requests == 1
    assert [f.name for f in features] == [
        "clicked_token[token=empty]",
        "clicked_token[token=token]",
    ]
    assert [f.id for f in features] == ["f1", "f2"]
    assert {f.origin for f in features} == {"initial"}
    assert features[1].source == "def f(s, a):\n    r, c = a\n    return s[r][c] == 'token'\n"
    assert features[0].description == "The clicked cell holds TOKEN."
    (body,) = server.requests
    assert body["messages"] == initial_prompt(NIM, demos, prompt_chars=24_000)
    assert [p.status for p in proposer.proposals] == ["kept", "kept"]


def test_fenced_reply(
    server: FakeOpenAIServer, tmp_path: Path, demos: list[Demonstration], data: ContrastiveDataset
) -> None:
    server.script([{"content": f"Here are the templates.\n```json\n{GOOD}\n```\nThanks."}])
    with make_client(server, tmp_path) as client:
        features = LLMProposer(client, demos).initial(NIM, data)
    assert len(features) == 2


def test_malformed_then_good_reprompts_with_the_error(
    server: FakeOpenAIServer, tmp_path: Path, demos: list[Demonstration], data: ContrastiveDataset
) -> None:
    bad = '{"features": [{"id": "f1", "name": "x"}]}'
    server.script([{"content": bad}, {"content": GOOD}])
    transcripts = tmp_path / "tr"
    with make_client(server, tmp_path) as client:
        features = LLMProposer(client, demos, transcript_dir=transcripts).initial(NIM, data)
    assert len(features) == 2
    assert len(server.requests) == 2
    second = server.requests[1]["messages"]
    assert [m["role"] for m in second] == ["system", "user", "assistant", "user"]
    assert second[2]["content"] == bad
    assert "features[0].source must be a non-empty string" in second[3]["content"]
    records = [
        json.loads(line) for line in (transcripts / "transcript.jsonl").read_text().splitlines()
    ]
    assert [(r["round"], r["attempt"]) for r in records] == [(0, 1), (0, 2)]
    assert "features[0].source" in records[0]["error"] and records[1]["error"] is None
    assert records[1]["reply"] == GOOD
    assert set(records[0]) >= {"round", "attempt", "messages", "reply", "error"}
    text = (transcripts / "round-00-attempt-2.txt").read_text()
    assert "--- system ---" in text and "--- reply ---" in text and "f1\tkept" in text


def test_malformed_every_time_gives_up_cleanly(
    server: FakeOpenAIServer, tmp_path: Path, demos: list[Demonstration], data: ContrastiveDataset
) -> None:
    server.script([{"content": "I cannot help with that."}] * 3)
    transcripts = tmp_path / "tr"
    with make_client(server, tmp_path) as client:
        proposer = LLMProposer(client, demos, max_attempts=3, transcript_dir=transcripts)
        with pytest.raises(UnusableRepliesError, match="replies were unusable") as info:
            proposer.initial(NIM, data)
    assert "no valid JSON" in str(info.value) and str(transcripts) in str(info.value)
    assert len(server.requests) == 3
    lines = (transcripts / "transcript.jsonl").read_text().splitlines()
    assert "gave up after 3 attempt(s)" in json.loads(lines[-1])["error"]
    assert sorted(p.name for p in transcripts.glob("*.txt")) == [
        f"round-00-attempt-{i}.txt" for i in (1, 2, 3)
    ]


def test_only_shortcuts_is_a_malformed_reply(
    server: FakeOpenAIServer, tmp_path: Path, demos: list[Demonstration], data: ContrastiveDataset
) -> None:
    shortcut = reply(("row_three", "", "def f(s, a):\n    return a[0] == 3\n"))
    server.script([{"content": shortcut}, {"content": GOOD}])
    with make_client(server, tmp_path) as client:
        proposer = LLMProposer(client, demos)
        assert len(proposer.initial(NIM, data)) == 2
    assert "coordinate-constant" in user_text(server.requests[1])
    assert proposer.proposals[-1].status == "kept"  # the rejected attempt is not a proposal
    ids = [p.feature.id for p in proposer.proposals]
    assert len(ids) == 3 and len(set(ids)) == 3, ids  # the refused one keeps its own id


def test_llm_errors_propagate(
    server: FakeOpenAIServer, tmp_path: Path, demos: list[Demonstration], data: ContrastiveDataset
) -> None:
    server.script([{"status": 500}])
    transcripts = tmp_path / "tr"
    with make_client(server, tmp_path) as client, pytest.raises(LLMResponseError):
        LLMProposer(client, demos, transcript_dir=transcripts).initial(NIM, data)
    lines = (transcripts / "transcript.jsonl").read_text().splitlines()
    (record,) = [json.loads(x) for x in lines]
    assert record["error"].startswith("LLMResponseError")
    offline = LLMClient(LLMConfig(cache_path=tmp_path / "empty.sqlite", offline=True))
    with offline, pytest.raises(OfflineCacheMissError):
        LLMProposer(offline, demos).initial(NIM, data)


def test_constructor_checks_arguments_and_has_no_side_effects(
    tmp_path: Path, demos: list[Demonstration]
) -> None:
    client = LLMClient(LLMConfig(cache_path=tmp_path / "c.sqlite"))
    LLMProposer(client, demos, transcript_dir=tmp_path / "tr")
    assert not (tmp_path / "tr").exists() and not (tmp_path / "c.sqlite").exists()
    with pytest.raises(ValueError, match="max_attempts"):
        LLMProposer(client, demos, max_attempts=0)
    with pytest.raises(ValueError, match="at least one demonstration"):
        LLMProposer(client, [])


# ------------------------------------------------------------------------------ repair
def token_feature(fid: str, token: str) -> Feature:
    return Feature(
        id=fid,
        name=f"clicked_token[token={token}]",
        kind="source",
        source=TOKEN_SRC.replace("${TOKEN}", repr(token)),
        description="The clicked cell holds TOKEN.",
    )


def nim_request(game: Game, data: ContrastiveDataset, round_no: int = 1) -> RepairRequest:
    """A repair request under a one-feature library, evaluated by hand (no sandbox needed)."""
    library = FeatureLibrary([token_feature("f1", "token")])
    clicked = np.array(
        [data.states[s][r, c] for s, (r, c) in zip(data.state_of, data.cells, strict=True)]
    )
    X = (clicked == game.code["token"])[:, None]
    return RepairRequest(round_no, game, data, library, X, find_collisions(X, data.y), 3)


def test_representatives_prefer_same_state_negatives(data: ContrastiveDataset) -> None:
    request = nim_request(NIM, data)
    bucket = request.collisions.mixed[0]
    pos, neg = representatives(data, bucket)
    assert len(pos) == 2 and len(neg) == 3
    assert all(data.y[pos]) and not any(data.y[neg])
    s0 = data.state_of[pos[0]]
    assert data.state_of[pos[1]] != s0  # the second positive comes from another state
    same_state = [r for r in neg if data.state_of[r] in set(data.state_of[pos])]
    assert len(same_state) == 2
    gaps = [int(np.abs(data.cells[r] - data.cells[pos[0]]).sum()) for r in neg]
    candidates = [
        int(np.abs(data.cells[r] - data.cells[pos[0]]).sum())
        for r in bucket.rows
        if not data.y[r] and data.state_of[r] == s0
    ]
    assert gaps[0] == min(candidates)  # the nearest click in the positive's state comes first
    assert representatives(data, bucket) == (pos, neg)


def test_repair_prompt_shows_examples_library_and_memory(
    server: FakeOpenAIServer, tmp_path: Path, demos: list[Demonstration], data: ContrastiveDataset
) -> None:
    request = nim_request(NIM, data)
    server.script([{"content": reply(("other_empty", "Other pile is empty here.", OTHER_EMPTY))}])
    with make_client(server, tmp_path) as client:
        proposer = LLMProposer(client, demos, transcript_dir=tmp_path / "tr")
        (feature,) = proposer.repair(request)
    assert (feature.id, feature.origin, feature.name) == ("r1f1", "repair-1", "other_empty")
    prompt = user_text(server.requests[0])
    assert "# COLLISION EVIDENCE" in prompt and "This is repair round 1" in prompt
    assert "## Bucket 1:" in prompt
    assert "P1 (positive: the expert's click)" in prompt and "N3 (negative" in prompt
    pos, neg = representatives(data, request.collisions.mixed[0])
    for row in [*pos, *neg]:
        r, c = (int(v) for v in data.cells[row])
        assert f"click ({r}, {c}), which holds" in prompt
    assert "compared with P1: same state as P1" in prompt
    assert "Features true on every example of this bucket: clicked_token[token=token]" in prompt
    assert "clicked_token[token=token]: The clicked cell holds TOKEN." in prompt
    assert "return s[r][c] == 'token'" in prompt  # the code excerpt
    assert "This is the first repair round." in prompt
    assert "local view" in prompt and "rays: up=" in prompt
    assert (tmp_path / "tr" / "round-01-attempt-1.txt").exists()


def test_next_repair_prompt_says_why_a_shortcut_was_refused(
    server: FakeOpenAIServer, tmp_path: Path, demos: list[Demonstration], data: ContrastiveDataset
) -> None:
    """The round memory carries the refused feature's rule and evidence (for the moved-board
    check: the move, the state, the click and both verdicts), so the model can act on it."""
    bad = "def f(s, a):\n    r, c = a\n    return r * len(s[0]) + c == 11\n"
    first = reply(("other_empty", "", OTHER_EMPTY), ("flat_eleven", "", bad))
    server.script([{"content": first}, {"content": reply(("level", "", LEVEL))}])
    with make_client(server, tmp_path) as client:
        proposer = LLMProposer(client, demos)
        proposer.repair(nim_request(NIM, data, 1))
        proposer.repair(nim_request(NIM, data, 2))
    memory = user_text(server.requests[1])
    assert "rejected by the anti-shortcut rules: flat_eleven" in memory
    assert "(flat_eleven: coordinate-constant at line 3: `r * len(s[0]) + c == 11`)" in memory


def test_collision_evidence_respects_its_budget(
    demos: list[Demonstration], data: ContrastiveDataset
) -> None:
    request = nim_request(NIM, data)
    full, notes = encode_collisions(request, demos, 10**6)
    assert notes == [] and full.count("|01") == full.count("\nState ") >= 2  # grid per state
    for budget in (len(full) - 1, 3_000, 1_500, 200):
        text, notes = encode_collisions(request, demos, budget)
        assert len(text) <= budget and notes, budget
    text, notes = encode_collisions(request, demos, 3_000)
    assert "no full grids shown" in notes and "Omitted to fit the prompt budget" in text
    assert "at most 1 positive and 2 negative example(s) per bucket" in notes


def test_repair_prompt_fits_prompt_chars(
    server: FakeOpenAIServer, tmp_path: Path, demos: list[Demonstration], data: ContrastiveDataset
) -> None:
    server.script([{"content": GOOD}] * 2)
    with make_client(server, tmp_path) as client:
        for chars in (24_000, 14_000):
            LLMProposer(client, demos, prompt_chars=chars).repair(nim_request(NIM, data))
            size = sum(len(m["content"]) for m in server.requests[-1]["messages"])
            assert size <= chars


def test_library_text_groups_families_and_fits_its_budget() -> None:
    lib = [token_feature(f"f{i}", t) for i, t in enumerate(("empty", "token"))]
    text = library_text(lib, 2000)
    assert text.startswith("2 feature(s) in 1 family")
    assert "clicked_token[token=empty|token=token] (2 variants): The clicked cell holds" in text
    many = [
        Feature(f"g{i}", f"fam{i}", "source", "def f(s, a):\n    return True\n", "d")
        for i in range(200)
    ]
    short = library_text(many, 1000)
    assert len(short) <= 1000 and "more families not shown" in short
    assert source_excerpt('def f(s, a):\n    """Doc."""\n    r, c = a\n    return r > c\n') == (
        "r, c = a; return r > c"
    )


def test_induce_library_with_scripted_llm_replies(
    server: FakeOpenAIServer, tmp_path: Path, demos: list[Demonstration], data: ContrastiveDataset
) -> None:
    """The loop's acceptance rule, driven by scripted replies (plumbing, not an LLM's work)."""
    marker = tmp_path / "pwned"
    hostile = f"def f(s, a):\n    return __import__('os').system('touch {marker}') == 0\n"
    server.script(
        [
            {"content": GOOD},
            {"content": reply(("bottom_row", "Click in the bottom row.", BOTTOM))},
            {"content": "```json\n" + reply(("other_empty", "Other pile empty.", OTHER_EMPTY))},
            {"content": reply(("escape", "Runs a shell.", hostile))},
            {"content": reply(("level", "Click levels the piles.", LEVEL))},
        ]
    )
    with make_client(server, tmp_path) as client:
        proposer = LLMProposer(client, demos, transcript_dir=tmp_path / "tr")
        result = induce_library(NIM, data, proposer, rounds=6, workers=1)
    r1, r2, r3, r4 = result.rounds
    assert r1.accepted == [] and r1.rejected["r1f1"].startswith("did not lower R* (judged per")
    kinds = {(r.stage, r.feature_id): r.kind for r in result.refusals}
    assert kinds[("round 1", "r1f1")] == "repair rule"
    assert kinds[("round 3", "r3f1")] == "sandbox"
    assert r2.accepted == ["r2f1"] and r2.r_star_after < r2.r_star_before
    assert r3.accepted == [] and "__" in r3.rejected["r3f1"]  # refused by the sandbox
    assert not marker.exists()
    assert r4.accepted == ["r4f1"] and r4.r_star_after == 0.0
    assert result.stopped_because == "no collisions remain"
    assert [f.id for f in result.library][-2:] == ["r2f1", "r4f1"]
    assert {f.origin for f in result.library} == {"initial", "repair-2", "repair-4"}
    prompt2, prompt3 = user_text(server.requests[2]), user_text(server.requests[3])
    assert "Round 1: proposed 1 feature(s) (bottom_row); not accepted: R* stayed at" in prompt2
    assert "Round 2: proposed 1 feature(s) (other_empty); accepted: R* fell from" in prompt3
    assert "other_empty: Other pile empty." in prompt3  # now part of the library listing


def test_proposer_errors_stop_the_loop_cleanly(
    server: FakeOpenAIServer, tmp_path: Path, demos: list[Demonstration], data: ContrastiveDataset
) -> None:
    """A failing LLM call in a repair round ends the loop with what it has (scripted 500)."""
    initial = FeatureLibrary([token_feature("f1", "token")])
    server.script([{"status": 500}])
    with make_client(server, tmp_path) as client:
        result = induce_library(
            NIM, data, LLMProposer(client, demos), initial=initial, rounds=3, workers=1
        )
    assert result.stopped_because.startswith("proposer failed in round 1")
    assert [f.id for f in result.library] == ["f1"]
    assert issubclass(LLMResponseError, TwolipError)
