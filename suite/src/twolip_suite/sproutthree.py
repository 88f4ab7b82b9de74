"""SproutThree: sprout every empty cell that has exactly three plants around it.

A counting rule over the eight neighbours, with a distractor that looks like a plant but does
not count: the sprouts the player makes. The training layouts are small boards with one or two
cells to sprout; the full ones are larger boards with up to five.
"""

from __future__ import annotations

from typing import ClassVar, cast

import numpy as np
import numpy.typing as npt

from twolip.errors import ExpertError
from twolip.games import Action, CodeGrid, Sprite, Symmetry
from twolip.games.symmetry import TRANSFORMS, Transform
from twolip_suite.base import SuiteGame

EMPTY, PLANT, SPROUT = range(3)

_SEARCH_STEPS = 400
"""Toggles the generator's local search may make before it gives up on a draw."""


def _plant_counts(codes: CodeGrid) -> npt.NDArray[np.int16]:
    """Each cell's number of plants among its eight neighbours."""
    h, w = codes.shape
    p = np.pad((codes == PLANT).astype(np.int16), 1)
    out = np.zeros((h, w), dtype=np.int16)
    for dr in (-1, 0, 1):
        for dc in (-1, 0, 1):
            if dr or dc:
                out += p[1 + dr : 1 + dr + h, 1 + dc : 1 + dc + w]
    return out


def _sproutable(codes: CodeGrid) -> npt.NDArray[np.bool_]:
    """The empty cells with exactly three plant neighbours."""
    out: npt.NDArray[np.bool_] = (codes == EMPTY) & (_plant_counts(codes) == 3)
    return out


class SproutThree(SuiteGame):
    """Clicking an empty cell that has exactly three plants among its eight neighbours turns it
    into a sprout; sprouts do not count as plants. Clicking an empty cell with any other number
    of plant neighbours loses the game; clicking a plant or a sprout does nothing. You win when
    no empty cell has exactly three plant neighbours."""

    person_rule: ClassVar[str] = "Click each empty cell that has exactly three plants around it."
    tokens: ClassVar[tuple[str, ...]] = ("empty", "plant", "sprout")
    required_pieces: ClassVar[dict[str, tuple[int, int | None]]] = {"plant": (3, None)}
    symmetries: ClassVar[tuple[Symmetry, ...]] = tuple(
        Symmetry(cast(Transform, t)) for t in TRANSFORMS
    )
    styles: ClassVar[dict[str, Sprite]] = {
        "plant": Sprite.of("star", "#2e8b2e", background="#e8f3e0"),
        "sprout": Sprite.of("triangle", "#9acd32", edge="#4f7a0f"),
    }
    symbols: ClassVar[dict[str, str]] = {"plant": "P", "sprout": "s"}

    def step_codes(self, codes: CodeGrid, action: Action) -> tuple[CodeGrid, float, bool]:
        grid = codes.copy()
        r, c = action
        if grid[r, c] == EMPTY:
            if not _sproutable(codes)[r, c]:
                return grid, 0.0, True
            grid[r, c] = SPROUT
        won = not _sproutable(grid).any()
        return grid, float(won), won

    def expert_codes(self, codes: CodeGrid) -> Action:
        return self.expert_options_codes(codes)[0]

    def expert_options_codes(self, codes: CodeGrid) -> list[Action]:
        cells = np.argwhere(_sproutable(codes))
        if len(cells) == 0:
            raise ExpertError(
                "SproutThree expert: no empty cell has three plants; the game is over"
            )
        return [(int(r), int(c)) for r, c in cells]

    def draw_layout(self, rng: np.random.Generator, full: bool) -> CodeGrid | None:
        """Random plants, then a local search that toggles cells near the sproutable ones (or
        anywhere, when there are too few) until the count is the one drawn, the plant density
        staying within 25-40%: plain random plants at that density leave far too many."""
        lo, hi = (6, 12) if full else (5, 7)
        h, w = (int(x) for x in rng.integers(lo, hi + 1, size=2))
        want = int(rng.integers(1, 6 if full else 3))
        n = h * w

        def penalty(grid: CodeGrid) -> float:
            k = int(_sproutable(grid).sum())
            frac = float((grid == PLANT).sum()) / n
            return abs(k - want) + 20.0 * max(0.0, 0.25 - frac, frac - 0.40)

        grid = np.where(rng.random((h, w)) < rng.uniform(0.25, 0.40), PLANT, EMPTY).astype(np.int8)
        score = penalty(grid)
        for _ in range(_SEARCH_STEPS):
            if score == 0:
                return grid
            cells = np.argwhere(_sproutable(grid))
            if len(cells) > want:
                r, c = (int(x) for x in cells[rng.integers(len(cells))])
                dr, dc = (int(x) for x in rng.integers(-1, 2, size=2))
                r, c = min(max(r + dr, 0), h - 1), min(max(c + dc, 0), w - 1)
            else:
                r, c = int(rng.integers(h)), int(rng.integers(w))
            trial = grid.copy()
            trial[r, c] = EMPTY if trial[r, c] == PLANT else PLANT
            trial_score = penalty(trial)
            if trial_score <= score or rng.random() < 0.1:
                grid, score = trial, trial_score
        return None
