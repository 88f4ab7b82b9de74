"""Plumbing tests: scripted libraries of relational features through the whole LLM path.

For each paper task the loopback server answers the feature-generation prompt with a library
of the kind a capable model writes (whole-grid scans that find the one agent or faller and
return from inside the loop, rays, counts, list-based BFS). The reply goes through parsing, the
shortcut checks, the sandbox, the repair loop, the held-out check and the posterior, and the
policy is evaluated on 100 generated instances. These tests prove that good features survive
the LLM path and become good policies; the features are hand-written, so nothing here measures
an LLM.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from tests.features.shortcut_corpus import CORPUS
from tests.llm_server import FakeOpenAIServer
from twolip.evaluation import evaluate
from twolip.games import get_game
from twolip.induction.llm import LLMClient, LLMConfig
from twolip.induction.llm_proposer import LLMProposer
from twolip.learner import PolicyLearner
from twolip.pipeline import LearnResult, LearnSettings, learn_policy

pytestmark = pytest.mark.usefixtures("llm_env")

SCENARIO = (
    "click_advance",
    "rest_cell",
    "fire_beside_click",
    "faller_lands_beside_fire",
    "click_empty",
)
"""Issue 10's StopTheFall library: click the advance token; the cell where the faller comes to
rest; fire beside the click; the faller would land beside fire; the click is empty."""


def corpus_reply(task: str, names: tuple[str, ...]) -> str:
    cases = {c.name: c for c in CORPUS if c.task == task}
    return json.dumps(
        {
            "features": [
                {
                    "id": f"x{i}",
                    "name": n,
                    "description": n.replace("_", " "),
                    "source": cases[n].source,
                }
                for i, n in enumerate(names)
            ]
        }
    )


def learn_with_reply(
    server: FakeOpenAIServer,
    tmp_path: Path,
    task: str,
    demos: list[int],
    reply: str,
    lines: list[str],
) -> LearnResult:
    server.script([{"content": reply}])
    config = LLMConfig(
        base_url=server.base_url,
        cache_path=tmp_path / "cache.sqlite",
        timeout_s=10.0,
        max_retries=0,
    )
    with LLMClient(config) as client:
        from twolip.data import collect_demonstrations

        proposer = LLMProposer(client, collect_demonstrations(get_game(task), demos))
        settings = LearnSettings(proposer="llm", learner=PolicyLearner(workers=2))
        return learn_policy(task, demos, settings, proposer=proposer, progress=lines.append)


def solved(result: LearnResult, n: int, seed: int) -> int:
    game = get_game(result.policy.task)
    instances = game.generate_codes(n, np.random.default_rng(seed))
    try:
        report = evaluate(game, result.policy.act, instances, list(range(n)), split="generated")
    finally:
        result.policy.close()
    return sum(e.success for e in report.episodes)


def test_plumbing_stopthefall_scenario_keeps_all_five_features(
    silent_server: FakeOpenAIServer, tmp_path: Path
) -> None:
    lines: list[str] = []
    result = learn_with_reply(
        silent_server,
        tmp_path,
        "StopTheFall",
        [0, 1, 2, 3, 4],
        corpus_reply("StopTheFall", SCENARIO),
        lines,
    )
    assert any(line.startswith("initial library: 5 of 5 kept") for line in lines), lines
    assert [f.name for f in result.policy.library] == list(SCENARIO)
    assert result.policy.stats["refused"] == []
    wins = solved(result, 30, seed=2026)
    print(f"StopTheFall scenario: {wins} of 30 generated instances solved")
    assert wins >= 27
