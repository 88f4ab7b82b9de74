"""The line family: "click the top of the stack with an odd number of crates" is a count along
the clicked cell's column, which neither a neighbourhood count nor a board-wide parity says.
From 3 demonstrations the learner writes the person's rule; without the family it writes a
rule about the training boards that fails on new ones."""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import replace
from typing import ClassVar

import numpy as np
import pytest

from twolip.data import choose_demonstrations
from twolip.errors import ExpertError
from twolip.evaluation import evaluate
from twolip.features.dsl import families
from twolip.games import Action, CodeGrid, Game, Symmetry, mirror_lr, register, unregister
from twolip.induction import guided, strategies
from twolip.pipeline import LearnSettings, learn_policy

EMPTY, CRATE = 0, 1


def _odd_top(codes: CodeGrid) -> Action:
    odd = np.flatnonzero((codes == CRATE).sum(axis=0) % 2 == 1)
    if len(odd) != 1:
        raise ExpertError(f"OddStack: expected one stack of odd height, got {len(odd)}")
    column = int(odd[0])
    return int(np.flatnonzero(codes[:, column] == CRATE)[0]), column


class OddStack(Game):
    """Stacks of crates stand on the floor, one per column; exactly one has an odd number of
    crates. Clicking its top crate wins, any other crate loses. Training boards are narrow and
    low; test boards are wider and taller, with stacks of up to nine crates."""

    tokens = ("empty", "crate")
    symmetries: ClassVar[tuple[Symmetry, ...]] = (mirror_lr(),)

    def step_codes(self, codes: CodeGrid, action: Action) -> tuple[CodeGrid, float, bool]:
        if codes[action] != CRATE:
            return codes.copy(), 0.0, False
        return codes.copy(), float(tuple(action) == _odd_top(codes)), True

    def expert_codes(self, codes: CodeGrid) -> Action:
        return _odd_top(codes)

    def _layout(self, rng: np.random.Generator, width: int, height: int) -> CodeGrid:
        tallest = height - 1
        heights = [int(rng.choice(range(2, tallest + 1, 2))) for _ in range(width)]
        heights[int(rng.integers(width))] = int(rng.choice(range(1, tallest + 1, 2)))
        grid = np.zeros((height, width), dtype=np.int8)
        for column, k in enumerate(heights):
            grid[height - k :, column] = CRATE
        return grid

    def draw_codes(self, rng: np.random.Generator) -> CodeGrid:
        return self._layout(rng, int(rng.integers(5, 11)), int(rng.integers(6, 11)))

    def canonical_codes(self) -> list[CodeGrid]:
        train, test = np.random.default_rng(1), np.random.default_rng(2)
        grids = [self._layout(train, int(train.integers(3, 6)), 5) for _ in range(10)]
        return grids + [self.draw_codes(test) for _ in range(10)]


@pytest.fixture
def odd_stack() -> Iterator[None]:
    register("OddStack", OddStack)
    yield
    unregister("OddStack")
    guided._pool_programs.cache_clear()


PERSON = "(click = crate and up(click) = empty and an even number of crate down from click)"
"""The person's rule, as twolip writes it: a crate with nothing on it and an even number of
crates under it."""


def _learn(seed: int) -> tuple[float, str]:
    """Success on 30 generated layouts and the MAP rule."""
    game = OddStack()
    layouts = game.generate_codes(30, np.random.default_rng(4242))
    policy = learn_policy("OddStack", choose_demonstrations(3, seed), LearnSettings()).policy
    try:
        rate = evaluate(game, policy.act, layouts, list(range(30)), split="g", seed=seed).rate
        return rate, str(policy)
    finally:
        policy.close()


def test_a_count_along_the_column_finds_the_top_of_the_odd_stack(
    odd_stack: None, monkeypatch: pytest.MonkeyPatch
) -> None:
    assert "lines" in families.FAMILIES
    rate, rule = _learn(0)
    assert rate == 1.0 and rule == PERSON, rule
    default = strategies.STRATEGIES[strategies.DEFAULT_STRATEGIES[0]]
    without = tuple(f for f in default.families if f != "lines")
    monkeypatch.setitem(strategies.STRATEGIES, default.name, replace(default, families=without))
    guided._pool_programs.cache_clear()
    rate, rule = _learn(0)
    assert rule != PERSON and rate < 0.8, (rate, rule)
