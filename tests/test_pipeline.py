"""Contract tests over the proposer and strategy registries: each one, as registered, learns a
policy that is the same from the same seed and survives a JSON round trip acting the same.
A new proposer or strategy is tested the day it is registered. The LLM proposer gets a
scripted loopback reply (plumbing, not results)."""

from __future__ import annotations

import json
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from tests.experiments.test_sweep_llm import FEATURES
from tests.llm_server import FakeOpenAIServer
from twolip.data import collect_demonstrations
from twolip.errors import InvalidSettingsError
from twolip.games import get_game
from twolip.induction.llm_proposer import LLMProposer
from twolip.induction.loop import Proposer
from twolip.induction.strategies import STRATEGIES
from twolip.llm.client import LLMClient
from twolip.llm.config import LLMConfig
from twolip.pipeline import PROPOSERS, LearnSettings, learn_policy
from twolip.policy.learned import LearnedPolicy
from twolip.splits import canonical_split

TASK, DEMOS = "TwoPileNim", [0, 1]


def _model(policy: LearnedPolicy) -> dict[str, Any]:
    """The model as its file holds it: no field left out (a timing would make two runs
    differ; the file keeps none)."""
    data: dict[str, Any] = json.loads(json.dumps(policy.to_json()))
    assert "learn_seconds" not in data["stats"]
    return data


def _acts(policy: LearnedPolicy) -> list[Any]:
    split = canonical_split(get_game(TASK), "test")
    return [policy.act(codes, np.random.default_rng(0)) for codes in split.codes]


def _check(policy: LearnedPolicy, again: LearnedPolicy) -> None:
    assert _model(policy) == _model(again), "the same seed and settings give the same model"
    back = LearnedPolicy.from_json(json.loads(json.dumps(policy.to_json())))
    assert _model(back) == _model(policy)
    assert _acts(back) == _acts(policy)
    for p in (policy, again, back):
        p.close()


@pytest.fixture
def llm_proposers(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Iterator[Any]:
    """Builds LLM proposers that talk to one scripted loopback server through one cache."""
    monkeypatch.setenv("OPENAI_API_KEY", "test")
    with FakeOpenAIServer(default={"content": FEATURES}) as server:
        clients: list[LLMClient] = []

        def build() -> Proposer:
            config = LLMConfig(base_url=server.base_url, cache_path=tmp_path / "cache.sqlite")
            clients.append(LLMClient(config))
            return LLMProposer(clients[-1], collect_demonstrations(get_game(TASK), DEMOS))

        yield build
        for client in clients:
            client.close()


@pytest.mark.parametrize("name", sorted(PROPOSERS))
def test_every_proposer_learns_deterministically(name: str, llm_proposers: Any) -> None:
    settings = LearnSettings(proposer=name, programs=300, rounds=2)  # type: ignore[arg-type]
    if name == "llm":
        with pytest.raises(InvalidSettingsError, match="built by the caller"):
            learn_policy(TASK, DEMOS, settings)
        runs = [learn_policy(TASK, DEMOS, settings, proposer=llm_proposers()) for _ in "ab"]
    else:
        runs = [learn_policy(TASK, DEMOS, settings) for _ in "ab"]
    _check(runs[0].policy, runs[1].policy)
    learning = runs[0].policy.settings["learning"]
    assert (learning["guided_strategies"] is not None) == (name == "guided"), "what ran"


@pytest.mark.parametrize("name", sorted(STRATEGIES))
def test_every_guided_strategy_learns_deterministically(name: str) -> None:
    settings = LearnSettings(guided_strategies=(name,), rounds=2)
    first, second = (learn_policy(TASK, DEMOS, settings) for _ in "ab")
    assert first.policy.stats["strategy"] == name
    _check(first.policy, second.policy)


def test_unknown_names_are_typed_errors() -> None:
    with pytest.raises(InvalidSettingsError, match="unknown proposer"):
        LearnSettings(proposer="telepathy")  # type: ignore[arg-type]
    with pytest.raises(InvalidSettingsError, match="guided strategies"):
        LearnSettings(guided_strategies=("split", "bogus"))


@pytest.mark.parametrize(
    ("fields", "match"),
    [
        ({"rounds": -1}, r"rounds must be an integer in 0\.\.100 \(repair rounds\)"),
        ({"rounds": 101}, "rounds must be an integer in 0..100"),
        ({"programs": 0}, "programs must be an integer in 1..100000"),
        ({"programs": 10**8}, "programs must be an integer in 1..100000"),
        ({"queries": 2.5}, "queries must be an integer in 0..100000"),
        ({"workers": 0}, "workers must be an integer in 1..64"),
        ({"r_star_threshold": 2.0}, r"r_star_threshold must be a finite number in \[0, 1\]"),
        ({"few_shot_max_demos": -1}, "few_shot_max_demos must be an integer >= 0"),
        ({"cv_folds": 1}, "cv_folds must be an integer >= 2"),
        ({"pair_features_above": -1}, "pair_features_above must be None or an integer >= 0"),
    ],
)
def test_learn_settings_are_checked_when_made(fields: dict[str, Any], match: str) -> None:
    with pytest.raises(InvalidSettingsError, match=match):
        LearnSettings(**fields)


def test_learn_settings_check_their_learner_before_any_demonstration_is_collected() -> None:
    from twolip.learner import PolicyLearner

    with pytest.raises(InvalidSettingsError, match=r"backoff must be a finite number in \[0, 1\)"):
        LearnSettings(learner=PolicyLearner(backoff=2.0))
