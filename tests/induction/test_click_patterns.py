"""The pattern family's clicked-cell shapes: "the clicked thing with a neighbour holding
another", closed under the game's symmetries with the tokens renamed, learns the person's
one-literal rule about an oriented piece from 3 demonstrations that show one orientation; the
same learner without those shapes writes a longer rule, one clause per orientation."""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from typing import ClassVar

import numpy as np
import pytest

from twolip.data import choose_demonstrations
from twolip.errors import ExpertError
from twolip.evaluation import evaluate
from twolip.features.dsl import families
from twolip.features.dsl.syntax import CellIsValue, Pattern
from twolip.games import Action, CodeGrid, Game, Symmetry, register, square_symmetries, unregister
from twolip.induction import guided
from twolip.pipeline import LearnSettings, learn_policy

EMPTY, BELL, UP, DOWN, LEFT, RIGHT = range(6)
STEP = {UP: (-1, 0), DOWN: (1, 0), LEFT: (0, -1), RIGHT: (0, 1)}


class RingTheBell(Game):
    """Hammers (one per direction) lie about with bells; a hammer rings the bell just ahead of
    its head. Clicking a hammer with a bell ahead rings and removes both; clicking any other
    hammer loses. Win when no hammer has a bell ahead. Training layouts show only hammers that
    point up; the others point every way."""

    tokens = ("empty", "bell", "up_hammer", "down_hammer", "left_hammer", "right_hammer")
    symmetries: ClassVar[tuple[Symmetry, ...]] = square_symmetries(
        {"up_hammer": "up", "down_hammer": "down", "left_hammer": "left", "right_hammer": "right"}
    )

    def _ringing(self, codes: CodeGrid) -> list[Action]:
        h, w = codes.shape
        out = []
        for r, c in np.argwhere(codes >= UP):
            dr, dc = STEP[int(codes[r, c])]
            if 0 <= r + dr < h and 0 <= c + dc < w and codes[r + dr, c + dc] == BELL:
                out.append((int(r), int(c)))
        return sorted(out)

    def step_codes(self, codes: CodeGrid, action: Action) -> tuple[CodeGrid, float, bool]:
        grid = codes.copy()
        if grid[action] < UP:
            return grid, 0.0, False
        if action not in self._ringing(codes):
            return grid, 0.0, True
        dr, dc = STEP[int(grid[action])]
        grid[action] = EMPTY
        grid[action[0] + dr, action[1] + dc] = EMPTY
        won = not self._ringing(grid)
        return grid, float(won), won

    def expert_codes(self, codes: CodeGrid) -> Action:
        ringing = self._ringing(codes)
        if not ringing:
            raise ExpertError("RingTheBell: no hammer has a bell ahead")
        return ringing[0]

    def expert_options_codes(self, codes: CodeGrid) -> list[Action]:
        return self._ringing(codes)

    def _layout(self, rng: np.random.Generator, kinds: tuple[int, ...]) -> CodeGrid:
        side = int(rng.integers(6, 10))
        grid = np.zeros((side, side), dtype=np.int8)
        for where in ("ahead", "ahead", "behind", "beside", "beside"):
            for _ in range(50):
                r, c = (int(x) for x in rng.integers(1, side - 1, size=2))
                kind = int(rng.choice(kinds if where == "ahead" else (UP, DOWN, LEFT, RIGHT)))
                dr, dc = STEP[kind]
                bell = {
                    "ahead": (r + dr, c + dc),
                    "behind": (r - dr, c - dc),  # decoys: the bell behind or beside the hammer
                    "beside": (r + dc, c + dr),
                }[where]
                if grid[r - 1 : r + 2, c - 1 : c + 2].any():
                    continue
                grid[r, c], grid[bell] = kind, BELL
                break
        return grid

    def draw_codes(self, rng: np.random.Generator) -> CodeGrid:
        return self._layout(rng, (UP, DOWN, LEFT, RIGHT))

    def canonical_codes(self) -> list[CodeGrid]:
        train, test = np.random.default_rng(1), np.random.default_rng(2)
        grids = [self._layout(train, (UP,)) for _ in range(10)]
        return grids + [self._layout(test, (UP, DOWN, LEFT, RIGHT)) for _ in range(10)]


@pytest.fixture
def ring_the_bell() -> Iterator[None]:
    register("RingTheBell", RingTheBell)
    yield
    unregister("RingTheBell")
    _forget_programs()


def _forget_programs() -> None:
    families._pattern_programs.cache_clear()
    guided._pool_programs.cache_clear()


PERSON = "(any symmetry of (click = up_hammer and up(click) = bell))"
"""The person's rule, as twolip writes it: a hammer with a bell just ahead of its head."""


def _learn(seed: int) -> tuple[float, str, int]:
    """Success on 30 generated layouts, the MAP rule, and its literals."""
    game = RingTheBell()
    layouts = game.generate_codes(30, np.random.default_rng(4242))
    policy = learn_policy("RingTheBell", choose_demonstrations(3, seed), LearnSettings()).policy
    try:
        rate = evaluate(game, policy.act, layouts, list(range(30)), split="g", seed=seed).rate
        return rate, str(policy), policy.map_particle.num_literals
    finally:
        policy.close()


def test_the_clicked_cell_and_its_neighbour_make_one_pattern_in_every_orientation(
    ring_the_bell: None, monkeypatch: pytest.MonkeyPatch
) -> None:
    rate, rule, _ = _learn(0)
    assert rate >= 0.9 and rule == PERSON, rule
    every = families.pattern_shapes

    def without_the_click(things: Sequence[str]) -> list[Pattern]:
        return [
            s
            for s in every(things)
            if not any(isinstance(p.local_program, CellIsValue) for p in s.parts)
        ]

    monkeypatch.setattr(families, "pattern_shapes", without_the_click)
    _forget_programs()
    _, rule, literals = _learn(0)
    assert rule != PERSON and literals > 1, rule
