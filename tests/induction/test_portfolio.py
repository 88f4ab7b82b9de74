"""Choosing a repair strategy by held-out demonstrations."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from twolip.data import ContrastiveDataset, build_dataset, collect_demonstrations
from twolip.games import Game, get_game
from twolip.induction import portfolio
from twolip.induction.guided import GuidedProposer
from twolip.induction.portfolio import induce_validated
from twolip.learner import PolicyLearner
from twolip.pipeline import LearnSettings
from twolip.validation import HeldOutScore


def _nim(ids: list[int]) -> tuple[Game, ContrastiveDataset]:
    game = get_game("TwoPileNim")
    return game, build_dataset(game, collect_demonstrations(game, ids))


def _scripted(
    monkeypatch: pytest.MonkeyPatch, by_size: dict[int, float | tuple[float, float]]
) -> list[int]:
    """Score each library by its size (an accuracy, or (instances solved, accuracy)); returns
    the sizes it was asked about."""
    asked: list[int] = []

    def fake(
        _learner: Any,
        _data: Any,
        X: np.ndarray,
        _priors: Any,
        *,
        folds: int,
        by_states: bool,
        partitions: Any,
        rollouts: Any,
    ) -> HeldOutScore:
        asked.append(X.shape[1])
        got = by_size[X.shape[1]]
        if isinstance(got, tuple):
            assert rollouts is not None
            return HeldOutScore(accuracy=got[1], success=got[0])
        return HeldOutScore(accuracy=got)

    monkeypatch.setattr(portfolio, "held_out_check", fake)
    return asked


def _strategies() -> list[tuple[str, GuidedProposer]]:
    return [
        ("first20", GuidedProposer(initial_programs=20)),
        ("tokens", GuidedProposer()),
    ]


def _sizes(game: Game, data: ContrastiveDataset) -> list[int]:
    return [
        len(induce_validated(game, data, [s], PolicyLearner(), rounds=0).induced.library)
        for s in _strategies()
    ]


def test_the_best_held_out_score_wins_and_ties_go_to_the_earlier(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    game, data = _nim([0, 1, 2])
    a, b = _sizes(game, data)
    assert a != b
    for scores, winner in (
        ((0.2, 0.9), "tokens"),
        ((0.9, 0.2), "first20"),
        ((0.5, 0.5), "first20"),
    ):
        _scripted(monkeypatch, {a: scores[0], b: scores[1]})
        out = induce_validated(game, data, _strategies(), PolicyLearner(), rounds=0)
        assert out.chosen == winner
        assert [t.held_out_accuracy for t in out.trials] == list(scores)
        assert len(out.induced.library) == (a if winner == "first20" else b)


def test_one_demonstration_runs_only_the_first_strategy(monkeypatch: pytest.MonkeyPatch) -> None:
    game, data = _nim([4])
    asked = _scripted(monkeypatch, {})
    out = induce_validated(game, data, _strategies(), PolicyLearner(), rounds=0)
    assert out.chosen == "first20" and asked == []
    assert [t.strategy for t in out.trials] == ["first20"]
    assert out.trials[0].held_out_accuracy is None
    assert out.skipped == ["tokens"] and "nothing to hold out" in out.skip_reason


def test_one_demonstration_holds_out_its_states_when_asked(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    game, data = _nim([8])  # 15 steps: several states to hold out
    assert len(data.states) >= 2
    a, b = _sizes(game, data)
    asked = _scripted(monkeypatch, {a: 0.25, b: 0.5})
    out = induce_validated(game, data, _strategies(), PolicyLearner(), rounds=0, by_states=True)
    assert asked == [a, b]
    assert out.chosen == "tokens"
    assert [t.held_out_accuracy for t in out.trials] == [0.25, 0.5]


def test_settings_name_known_strategies() -> None:
    with pytest.raises(ValueError, match="screen-map-1000-all, split, screen-map, screen-map-wide"):
        LearnSettings(guided_strategies=("split", "nope"))
    with pytest.raises(ValueError, match="non-empty"):
        LearnSettings(guided_strategies=())
    with pytest.raises(ValueError, match="cv_folds"):
        LearnSettings(cv_folds=1)
    game, data = _nim([0, 1])
    with pytest.raises(ValueError, match="at least one"):
        induce_validated(game, data, [], PolicyLearner())


def test_a_perfect_held_out_score_ends_the_search(monkeypatch: pytest.MonkeyPatch) -> None:
    game, data = _nim([0, 1, 2])
    a, b = _sizes(game, data)
    asked = _scripted(monkeypatch, {a: 1.0, b: 1.0})
    out = induce_validated(game, data, _strategies(), PolicyLearner(), rounds=0)
    assert out.chosen == "first20" and asked == [a]
    assert [t.strategy for t in out.trials] == ["first20"] and out.skipped == ["tokens"]
    assert out.skip_reason == "an earlier one scored 1.0"


def test_with_rollouts_solved_instances_rank_before_accuracy(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    game, data = _nim([0, 1, 2])
    a, b = _sizes(game, data)
    for scores, winner in (
        (((1.0, 0.2), (0.5, 0.9)), "first20"),
        (((0.5, 0.9), (1.0, 0.2)), "tokens"),
        (((0.5, 0.2), (0.5, 0.9)), "tokens"),
    ):
        _scripted(monkeypatch, {a: scores[0], b: scores[1]})
        out = induce_validated(game, data, _strategies(), PolicyLearner(), rounds=0, rollouts=True)
        assert out.chosen == winner
        assert [(t.held_out_success, t.held_out_accuracy) for t in out.trials] == list(scores)


def test_a_perfect_accuracy_does_not_end_the_search_while_instances_fail(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    game, data = _nim([0, 1, 2])
    a, b = _sizes(game, data)
    asked = _scripted(monkeypatch, {a: (0.5, 1.0), b: (1.0, 1.0)})
    out = induce_validated(game, data, _strategies(), PolicyLearner(), rounds=0, rollouts=True)
    assert asked == [a, b] and out.chosen == "tokens"
