"""NearestApple: an agent eats apples, always the nearest one first.

Distance is Manhattan distance (rows plus columns); the layouts make the nearest apple unique
at every step of the expert's play. Eating a farther apple loses, so clicking apples at random
does not win. Trees are distractors. The training layouts hold two or three apples on boards
of 5 to 8 cells a side; the test layouts three to six on boards of 6 to 12.
"""

from __future__ import annotations

from typing import ClassVar, cast

import numpy as np

from twolip.errors import ExpertError, InvalidGridError
from twolip.games import Action, CodeGrid, Sprite, Symmetry
from twolip.games.symmetry import TRANSFORMS, Transform
from twolip_suite.base import SuiteGame

EMPTY, AGENT, APPLE, TREE = range(4)


def _agent(codes: CodeGrid) -> Action:
    cells = np.argwhere(codes == AGENT)
    if len(cells) != 1:
        raise InvalidGridError(f"NearestApple: expected one 'agent', found {len(cells)}")
    return int(cells[0][0]), int(cells[0][1])


def _nearest(codes: CodeGrid) -> list[Action]:
    """The apples nearest the agent (Manhattan distance), in reading order."""
    r, c = _agent(codes)
    apples = np.argwhere(codes == APPLE)
    if len(apples) == 0:
        return []
    dist = np.abs(apples[:, 0] - r) + np.abs(apples[:, 1] - c)
    return [(int(i), int(j)) for i, j in apples[dist == dist.min()]]


class NearestApple(SuiteGame):
    """Eat every apple, nearest first: clicking the apple nearest the agent (counting rows plus
    columns between them) moves the agent there and eats it; clicking any other apple loses the
    game; clicking an empty cell, a tree or the agent does nothing. You win when no apple is
    left."""

    person_rule: ClassVar[str] = "Click the apple nearest the agent."

    tokens: ClassVar[tuple[str, ...]] = ("empty", "agent", "apple", "tree")
    required_pieces: ClassVar[dict[str, tuple[int, int | None]]] = {
        "agent": (1, 1),
        "apple": (0, None),
    }
    symmetries: ClassVar[tuple[Symmetry, ...]] = tuple(
        Symmetry(cast(Transform, t)) for t in TRANSFORMS
    )
    styles: ClassVar[dict[str, Sprite]] = {
        "agent": Sprite.of("person", "#f08a1c", edge="#b65a00"),
        "apple": Sprite.of("circle", "#d62728", edge="#7a1010"),
        "tree": Sprite.of("triangle", "#2ca02c", edge="#14561a"),
    }
    symbols: ClassVar[dict[str, str]] = {"agent": "A", "apple": "o", "tree": "T"}

    def step_codes(self, codes: CodeGrid, action: Action) -> tuple[CodeGrid, float, bool]:
        grid = codes.copy()
        if grid[action] != APPLE:
            return grid, 0.0, False
        if action not in _nearest(codes):
            return grid, 0.0, True
        grid[_agent(codes)] = EMPTY
        grid[action] = AGENT
        won = not (grid == APPLE).any()
        return grid, float(won), won

    def expert_codes(self, codes: CodeGrid) -> Action:
        nearest = _nearest(codes)
        if not nearest:
            raise ExpertError("NearestApple expert: there is no apple left")
        return nearest[0]

    def expert_options_codes(self, codes: CodeGrid) -> list[Action]:
        return _nearest(codes) or [self.expert_codes(codes)]

    def draw_layout(self, rng: np.random.Generator, full: bool) -> CodeGrid | None:
        lo, hi = (6, 12) if full else (5, 8)
        h, w = int(rng.integers(lo, hi + 1)), int(rng.integers(lo, hi + 1))
        n = int(rng.integers(3, 7)) if full else int(rng.integers(2, 4))
        trees = int(rng.integers(2, 9)) if full else int(rng.integers(1, 4))
        # Redraw the cells (not the counts) until the nearest apple is unique at every step, so
        # that large counts are not drawn less often than small ones.
        for _ in range(50):
            cells = rng.choice(h * w, size=1 + n + trees, replace=False)
            flat = np.full(h * w, EMPTY, dtype=np.int8)
            flat[cells[0]] = AGENT
            flat[cells[1 : 1 + n]] = APPLE
            flat[cells[1 + n :]] = TREE
            grid = flat.reshape(h, w)
            if self._nearest_unique(grid):
                return grid
        return None

    def _nearest_unique(self, codes: CodeGrid) -> bool:
        """Whether one apple is strictly nearest at every step of the expert's play."""
        state = codes
        while (state == APPLE).any():
            nearest = _nearest(state)
            if len(nearest) != 1:
                return False
            state, _, _ = self.step_codes(state, nearest[0])
        return True
