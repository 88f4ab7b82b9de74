"""The VLM-Imitation baseline's plumbing against a loopback fake server: prompt, parsing, cache.

These tests check the plumbing only (what is sent, how replies are read, what is cached); the
fake server's replies are scripted, so nothing here says how well a real model imitates.
"""

from __future__ import annotations

import base64
import io
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from tests.llm_server import FakeOpenAIServer
from twolip.baselines.vlm import VLMPolicy, allocate_frames, encode_png, parse_click
from twolip.data import Demonstration, collect_demonstrations
from twolip.evaluation import evaluate
from twolip.games import get_game, rollout_codes
from twolip.llm.client import LLMClient
from twolip.llm.config import LLMConfig

GAME = get_game("TwoPileNim")


pytestmark = pytest.mark.usefixtures("llm_env")


@pytest.fixture(scope="module")
def demos() -> list[Demonstration]:
    return collect_demonstrations(GAME, [0, 1])  # 9 and 2 clicks


def make_client(server: FakeOpenAIServer, tmp_path: Path, **changes: Any) -> LLMClient:
    options: dict[str, Any] = {
        "base_url": server.base_url,
        "cache_path": tmp_path / "cache.sqlite",
        "backoff_s": 0.001,
        "timeout_s": 5.0,
        "max_retries": 1,
    }
    options.update(changes)
    return LLMClient(LLMConfig(**options))


def parts_of(body: dict[str, Any]) -> list[dict[str, Any]]:
    user = body["messages"][-1]
    assert user["role"] == "user"
    parts: list[dict[str, Any]] = user["content"]
    return parts


def images_of(body: dict[str, Any]) -> list[str]:
    return [p["image_url"]["url"] for p in parts_of(body) if p["type"] == "image_url"]


def text_of(body: dict[str, Any]) -> str:
    return "\n".join(p["text"] for p in parts_of(body) if p["type"] == "text")


def state() -> np.ndarray:
    return GAME.canonical_codes()[10]  # 16 x 2


# ---------------------------------------------------------------------------- pure helpers
def test_allocate_frames_spreads_round_robin() -> None:
    assert allocate_frames([10, 3], 5) == [3, 2]
    assert allocate_frames([10, 3], 12) == [9, 3]
    assert allocate_frames([10, 3], 100) == [10, 3]
    assert allocate_frames([2, 0, 2], 3) == [2, 0, 1]
    assert allocate_frames([4, 4], 0) == [0, 0]
    assert allocate_frames([], 5) == []


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ('{"row": 3, "col": 1}', (3, 1)),
        ('```json\n{"row": 3, "col": 1}\n```', (3, 1)),
        ('The expert takes from the right pile.\n{"row": 4, "col": 0}', (4, 0)),
        ('Seen {"row": 1, "col": 1} in demo 0; I answer {"row": 2, "col": 0}.', (2, 0)),
        ('{"row": "5", "column": 1.0}', (5, 1)),
        ('{"click": [6, 1]}', (6, 1)),
        ("[7, 0]", (7, 0)),
        ("I would click (2, 1).", (2, 1)),
        ("Row 3, column 0.", (3, 0)),
        ("Row 0 is the top, so row 3 and column 1; that is (3, 1), not (2, 0) again.", (2, 0)),
        ("I pick (2, 0), i.e. row 4, col 1.", (4, 1)),
        # a JSON answer outranks prose; within a form the one that ends last wins
        ('First: ```json {"row":1,"col":1}``` On reflection: ```json {"row":2,"col":3}```', (2, 3)),
        ('Draft: ```{"row":1,"col":1}``` Final answer: {"row": 4, "col": 5}', (4, 5)),
        ('```json\n{"row": 1, "col": 2}\n```\nThis avoids the wall at (0, 0).', (1, 2)),
        ('{"row": 1, "col": 2} (row 3, column 4 is a wall)', (1, 2)),
        ('(1, 0), or rather ```json\n{"click": {"row": 2, "col": 3}}\n```', (2, 3)),
        ('{"row": -1, "col": 0}', (-1, 0)),
        ("no idea", None),
        ('{"row": true, "col": 1}', None),
        ('{"row": 1.5, "col": 1}', None),
        ("", None),
    ],
)
def test_parse_click(text: str, expected: tuple[int, int] | None) -> None:
    assert parse_click(text) == expected


def test_encode_png_round_trips() -> None:
    from PIL import Image

    img = GAME.render(state(), (8, 1), 16)
    url = encode_png(img)
    assert url.startswith("data:image/png;base64,")
    back = np.asarray(Image.open(io.BytesIO(base64.b64decode(url.split(",", 1)[1]))))
    assert np.array_equal(back, img)
    assert encode_png(img) == url  # deterministic, so identical states give identical requests


def test_constructor_has_no_side_effects_and_checks_arguments(
    tmp_path: Path, demos: list[Demonstration]
) -> None:
    client = LLMClient(LLMConfig(base_url="http://127.0.0.1:9/v1", cache_path=tmp_path / "c.db"))
    policy = VLMPolicy(client, GAME, demos)
    assert not (tmp_path / "c.db").exists()
    assert policy._demo_parts is None
    assert policy.requests_made == 0
    with pytest.raises(ValueError, match="max_demo_images"):
        VLMPolicy(client, GAME, demos, max_demo_images=-1)
    with pytest.raises(ValueError, match="cell_px"):
        VLMPolicy(client, GAME, demos, cell_px=2)
    with pytest.raises(TypeError, match="seed"):
        VLMPolicy(client, GAME, demos, seed=1.5)  # type: ignore[arg-type]
    broken = Demonstration(0, demos[0].states, demos[0].actions[:-1], True)
    with pytest.raises(ValueError, match="one action per state"):
        VLMPolicy(client, GAME, [broken])


# ---------------------------------------------------------------------------- requests
def test_request_holds_demo_images_and_the_state(
    server: FakeOpenAIServer, tmp_path: Path, demos: list[Demonstration]
) -> None:
    server.script([{"content": '{"row": 8, "col": 1}'}])
    with make_client(server, tmp_path) as client:
        policy = VLMPolicy(client, GAME, demos, max_demo_images=5)
        assert policy.act(state(), np.random.default_rng(0)) == (8, 1)
        assert policy.num_demo_images == 5
        assert policy.requests_made == 1
    (body,) = server.requests
    assert body["messages"][0]["role"] == "system"
    assert (body["temperature"], body["seed"]) == (0.0, 0)
    urls = images_of(body)
    assert len(urls) == 5 + 1
    assert all(u.startswith("data:image/png;base64,") for u in urls)
    # the last image is the current state, unoutlined, at cell_px=16
    assert urls[-1] == encode_png(GAME.render(state(), None, 16))
    text = text_of(body)
    assert "16 rows x 2 columns" in text
    assert "row 0 is the top row" in text
    assert GAME.rules in text
    assert '{"row": r, "col": c}' in text
    # round-robin: demo 0 gets steps 0-2, demo 1 steps 0-1, labelled with the expert's clicks
    for i, t in [(0, 0), (0, 1), (0, 2), (1, 0), (1, 1)]:
        r, c = demos[i].actions[t]
        assert f"demo {i} step {t}: clicked ({r}, {c})" in text
    assert "demo 0 step 3" not in text
    # a demo frame outlines the expert's click
    r, c = demos[0].actions[0]
    assert urls[0] == encode_png(GAME.render(demos[0].states[0], (r, c), 16))


def test_whole_short_demo_ends_with_its_final_state(
    server: FakeOpenAIServer, tmp_path: Path, demos: list[Demonstration]
) -> None:
    server.script([{"content": '{"row": 0, "col": 0}'}])
    with make_client(server, tmp_path) as client:
        policy = VLMPolicy(client, GAME, demos[1:], max_demo_images=12, include_text=True)
        policy.act(state(), np.random.default_rng(0))
    (body,) = server.requests
    assert len(images_of(body)) == len(demos[1].actions) + 1 + 1
    text = text_of(body)
    assert "demo 0 final state (after step 1)" in text
    assert GAME.to_text(state()) in text  # include_text adds the symbol grid
    assert "o = token" in text


def test_fenced_and_prose_replies_are_used(
    server: FakeOpenAIServer, tmp_path: Path, demos: list[Demonstration]
) -> None:
    server.script(
        [
            {"content": 'Sure.\n```json\n{"row": 9, "col": 0}\n```'},
            {"content": "The expert would click (3, 1) here."},
        ]
    )
    codes = state()
    other = GAME.canonical_codes()[12]
    with make_client(server, tmp_path) as client:
        policy = VLMPolicy(client, GAME, demos, max_demo_images=2)
        rng = np.random.default_rng(0)
        assert policy.act(codes, rng) == (9, 0)
        assert policy.act(other, rng) == (3, 1)


def test_garbage_and_off_grid_replies_waste_the_step(
    server: FakeOpenAIServer, tmp_path: Path, demos: list[Demonstration]
) -> None:
    server.script(
        [{"content": "I cannot tell."}, {"content": '{"row": 16, "col": 0}'}]
    )  # 16 is one past the last row
    with make_client(server, tmp_path) as client:
        policy = VLMPolicy(client, GAME, demos, max_demo_images=2)
        rng = np.random.default_rng(0)
        assert policy.act(state(), rng) is None
        assert policy.act(GAME.canonical_codes()[12], rng) is None
    assert (policy.unparsed_replies, policy.off_grid_replies) == (1, 1)


def test_identical_state_is_answered_from_the_cache(
    server: FakeOpenAIServer, tmp_path: Path, demos: list[Demonstration]
) -> None:
    server.script([{"content": '{"row": 8, "col": 1}'}])
    rng = np.random.default_rng(0)
    with make_client(server, tmp_path) as client:
        policy = VLMPolicy(client, GAME, demos, max_demo_images=3)
        assert policy.act(state(), rng) == (8, 1)
        assert policy.act(state().copy(), rng) == (8, 1)
        assert (policy.usage.requests, policy.usage.cache_hits) == (1, 1)
    # a fresh policy and client on the same cache (a rerun) sends nothing either
    with make_client(server, tmp_path) as client:
        again = VLMPolicy(client, GAME, demos, max_demo_images=3)
        assert again.act(state(), rng) == (8, 1)
        assert again.requests_made == 0
    assert len(server.requests) == 1


def test_policy_seed_offsets_the_request_seed(
    server: FakeOpenAIServer, tmp_path: Path, demos: list[Demonstration]
) -> None:
    server.default = {"content": '{"row": 8, "col": 1}'}
    with make_client(server, tmp_path, seed=7) as client:
        VLMPolicy(client, GAME, demos, max_demo_images=1).act(state(), np.random.default_rng(0))
        VLMPolicy(client, GAME, demos, max_demo_images=1, seed=3).act(
            state(), np.random.default_rng(0)
        )
    assert [b["seed"] for b in server.requests] == [7, 10]


# ---------------------------------------------------------------------------- end to end
def test_evaluate_follows_the_replies(tmp_path: Path, demos: list[Demonstration]) -> None:
    """A responder that knows the expert's click for each rendered state: the episode is won."""
    instance = GAME.canonical_codes()[11]
    expert = rollout_codes(GAME, instance, GAME.expert_codes)
    answers = {
        encode_png(GAME.render(s, None, 16)): a
        for s, a in zip(expert.states, expert.actions, strict=False)
    }

    def responder(body: dict[str, Any]) -> dict[str, Any]:
        click = answers.get(images_of(body)[-1])
        if click is None:
            return {"content": "no idea"}
        return {"content": f'{{"row": {click[0]}, "col": {click[1]}}}'}

    with FakeOpenAIServer(responder=responder) as server:
        with make_client(server, tmp_path) as client:
            policy = VLMPolicy(client, GAME, demos, max_demo_images=4)
            report = evaluate(GAME, policy.act, [instance], [11], split="test", horizon=10)
        assert len(server.requests) == len(expert.actions)
    (episode,) = report.episodes
    assert episode.success
    assert (episode.steps, episode.wasted) == (len(expert.actions), 0)


def test_evaluate_counts_wasted_steps(tmp_path: Path, demos: list[Demonstration]) -> None:
    """An off-grid answer wastes every step; the unchanged state is then a cache hit."""
    off_grid = {"content": '{"row": 99, "col": 0}'}
    with FakeOpenAIServer(responder=lambda body: off_grid) as server:
        client = make_client(server, tmp_path)
        policy = VLMPolicy(client, GAME, demos, max_demo_images=2)
        report = evaluate(GAME, policy.act, [state()], [10], split="test", horizon=4)
        client.close()
    assert (policy.usage.requests, policy.usage.cache_hits) == (1, 3)
    (episode,) = report.episodes
    assert not episode.success
    assert (episode.steps, episode.wasted) == (4, 4)
    assert policy.off_grid_replies == 4


def test_parse_click_survives_deeply_nested_json() -> None:
    deep = "[" * 100_000 + "]" * 100_000
    assert parse_click(deep) is None
    assert parse_click('{"a": ' + deep + '} then {"row": 1, "col": 2}') == (1, 2)
