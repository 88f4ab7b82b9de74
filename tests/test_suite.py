"""The development suite (suite/, outside the package): each task passes the game contract, and
its canonical training instances show less than its test instances (a learner that only
reproduces the demonstrations fails the test split)."""

from __future__ import annotations

import sys
import warnings

import pytest

from tests.conftest import REPO

sys.path.insert(0, str(REPO / "suite" / "src"))
import twolip_suite
from twolip.games import check_game, get_game
from twolip.games.checker import GameContractWarning

SUITE = list(twolip_suite.TASKS)


def test_the_suite_has_at_least_eight_tasks_each_with_a_rule_in_one_sentence() -> None:
    assert len(SUITE) >= 8
    for task in SUITE:
        rule = type(get_game(task)).person_rule  # type: ignore[attr-defined]
        assert rule.endswith(".") and rule.count(".") == 1, task


@pytest.mark.parametrize("task", SUITE)
def test_a_suite_task_passes_the_game_contract(task: str) -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("error", GameContractWarning)
        check_game(task, generated=30, seed=3)


@pytest.mark.parametrize("task", SUITE)
def test_training_instances_are_not_the_test_instances(task: str) -> None:
    canonical = get_game(task).canonical_codes()
    train = {(c.shape, c.tobytes()) for c in canonical[:10]}
    test = {(c.shape, c.tobytes()) for c in canonical[10:]}
    assert len(canonical) == 20 and not train & test
