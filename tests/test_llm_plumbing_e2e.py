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
import logging
from pathlib import Path

import numpy as np
import pytest

from tests.features.shortcut_corpus import CORPUS
from tests.llm_libraries import LIBRARIES, SCENARIO
from tests.llm_server import FakeOpenAIServer
from twolip.data import collect_demonstrations
from twolip.evaluation import evaluate
from twolip.games import get_game
from twolip.induction.llm_proposer import LLMProposer
from twolip.llm.client import LLMClient
from twolip.llm.config import LLMConfig
from twolip.pipeline import LearnResult, LearnSettings, learn_policy

pytestmark = pytest.mark.usefixtures("llm_env")

DEMOS = {
    "TwoPileNim": [0, 1, 2, 3, 4],
    "CheckmateTactic": [0, 1, 2, 3, 4],
    "StopTheFall": [0, 1, 2, 3, 4],
    "ReachForTheStar": list(range(10)),
    "Chase": [0, 1, 2, 3, 4],
}
SLOW = {"StopTheFall", "ReachForTheStar", "Chase"}
"""Their 100 evaluation episodes run source features on every cell of large boards (minutes)."""


def library_reply(task: str, names: tuple[str, ...] | None = None) -> str:
    """A reply holding ``names`` (default: the task's whole scripted library)."""
    sources = {c.name: c.source for c in CORPUS if c.task == task} | LIBRARIES[task]
    chosen = names if names is not None else tuple(LIBRARIES[task])
    return json.dumps(
        {
            "features": [
                {"id": f"x{i}", "name": n, "description": n.replace("_", " "), "source": sources[n]}
                for i, n in enumerate(chosen)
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
        proposer = LLMProposer(client, collect_demonstrations(get_game(task), demos))
        settings = LearnSettings(proposer="llm", workers=2)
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
        library_reply("StopTheFall"),
        lines,
    )
    assert any(line.startswith("initial library: 5 of 5 kept") for line in lines), lines
    assert [f.name for f in result.policy.library] == list(SCENARIO)
    assert result.policy.stats["refused"] == []
    wins = solved(result, 30, seed=2026)
    print(f"StopTheFall scenario: {wins} of 30 generated instances solved")
    assert wins >= 27


def test_plumbing_refusals_are_shown_everywhere(
    silent_server: FakeOpenAIServer,
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    caplog: pytest.LogCaptureFixture,
) -> None:
    """Shortcuts and a duplicate in a reply: the progress line counts them by kind, one debug
    line each (``-v``) says why, and the saved model, `twolip show` and the HTML report list
    them."""
    from twolip.cli import main
    from twolip.experiments.report import render_report
    from twolip.policy.learned import LearnedPolicy

    names = (*SCENARIO, "first_empty", "row_seven")
    data = json.loads(library_reply("StopTheFall", names))
    data["features"].append({**data["features"][0], "id": "again", "name": "advance_again"})
    lines: list[str] = []
    with caplog.at_level(logging.DEBUG, logger="twolip"):
        result = learn_with_reply(
            silent_server, tmp_path, "StopTheFall", [0, 1, 2, 3, 4], json.dumps(data), lines
        )
    head = next(line for line in lines if line.startswith("initial library"))
    assert head.startswith("initial library: 5 of 8 kept (3 refused: 2 shortcut, 1 duplicate)")
    assert not [line for line in lines if line.startswith("  refused ")]  # details: -v only
    shown = [r.getMessage() for r in caplog.records if r.getMessage().startswith("  refused ")]
    assert len(shown) == 3
    assert any("first_empty" in s and "[shortcut]" in s and "scan-order-anchor" in s for s in shown)
    assert any("row_seven" in s and "coordinate-constant" in s for s in shown)
    assert any("advance_again" in s and "[duplicate]" in s for s in shown)
    refused = result.policy.stats["refused"]
    assert sorted(r["kind"] for r in refused) == ["duplicate", "shortcut", "shortcut"]
    model = tmp_path / "m.json"
    result.policy.save(model)
    assert main(["show", str(model)]) == 0
    out = capsys.readouterr().out
    assert "refused proposals: 3" in out and "first_empty" in out and "row_seven" in out
    page = render_report(
        title="t",
        game=get_game("StopTheFall"),
        policy=LearnedPolicy.load(model),
        demonstrations=[],
        evaluations=[],
        rounds=[],
        verdicts=[],
        settings={},
        usage=None,
        results=[],
    )
    assert "Refused proposals" in page and "3 proposals did not enter the library" in page
    assert "first_empty" in page and "scan-order-anchor" in page
    result.policy.close()


@pytest.mark.parametrize(
    "task",
    [pytest.param(t, marks=pytest.mark.slow) if t in SLOW else t for t in DEMOS],
)
def test_plumbing_relational_library_becomes_a_good_policy(
    task: str, silent_server: FakeOpenAIServer, tmp_path: Path
) -> None:
    """The whole LLM path on each task: every scripted feature that is not constant on the
    demonstrations is kept, and the policy solves >= 0.9 of 100 generated instances."""
    lines: list[str] = []
    result = learn_with_reply(
        silent_server, tmp_path, task, DEMOS[task], library_reply(task), lines
    )
    refused = result.policy.stats["refused"]
    assert all(r["kind"] == "constant" for r in refused), refused
    wins = solved(result, 100, seed=2026)
    print(f"{task}: {wins} of 100 generated instances solved")
    assert wins >= 90
