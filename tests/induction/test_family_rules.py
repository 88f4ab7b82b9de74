"""Each program family the default strategy adds finds the rule a person would write on a small
task of the development suite from 3 demonstrations, and the same learner without that family
does not: success on 50 generated layouts with it, failure without it."""

from __future__ import annotations

import sys

import numpy as np
import pytest

from tests.conftest import REPO
from twolip.data import choose_demonstrations
from twolip.evaluation import evaluate
from twolip.games import get_game
from twolip.induction.strategies import DEFAULT_STRATEGIES, STRATEGIES
from twolip.pipeline import LearnSettings, learn_policy

sys.path.insert(0, str(REPO / "suite" / "src"))
import twolip_suite  # noqa: F401  (registers the suite)


def _learn(task: str, seed: int, strategy: str) -> tuple[float, str]:
    """Success on 50 generated layouts, and the programs of the MAP rule."""
    game = get_game(task)
    layouts = game.generate_codes(50, np.random.default_rng(4242))
    settings = LearnSettings(guided_strategies=(strategy,))
    policy = learn_policy(task, choose_demonstrations(3, seed), settings).policy
    try:
        report = evaluate(
            game, policy.act, layouts, list(range(len(layouts))), split="g", seed=seed
        )
    finally:
        policy.close()
    used = " ".join(policy.library[i].source for i in policy.particles[0].features)
    return report.rate, used


@pytest.mark.parametrize(
    ("family", "task", "seed", "rule"),
    [
        ("nearest", "NearestApple", 0, "nearest"),
        ("patterns", "SquareCompletion", 1, "pattern"),
        ("symmetries", "ArrowTargets", 0, "any_symmetry"),
        ("counts", "SproutThree", 3, "around"),
    ],
)
def test_a_family_finds_the_rule_and_its_absence_does_not(
    family: str, task: str, seed: int, rule: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    (name,) = DEFAULT_STRATEGIES
    full = STRATEGIES[name]
    assert family in full.families
    without = full.__class__(
        f"{name}-without-{family}",
        full.per_round,
        full.screen_particles,
        full.about,
        full.initial,
        tuple(f for f in full.families if f != family),
    )
    monkeypatch.setitem(STRATEGIES, without.name, without)
    rate, used = _learn(task, seed, name)
    assert rate >= 0.9 and f"{rule}(" in used, used
    assert _learn(task, seed, without.name)[0] < 0.8
