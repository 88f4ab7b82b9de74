"""StackOfThree: take away every stack of exactly three crates, top crate first.

Whether a crate is the top of a stack of three is a count along its column, which no fixed
neighbourhood shows once stacks grow taller than the training boards allow. The training
layouts have stacks of one to four crates on low boards; the full ones are taller and wider,
with stacks of up to eight.
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np
import numpy.typing as npt

from twolip.games import Action, CodeGrid, Sprite, Symmetry
from twolip_suite.base import SuiteGame

EMPTY, CRATE = range(2)
TARGET = 3


def _heights(codes: CodeGrid) -> npt.NDArray[np.int64]:
    heights: npt.NDArray[np.int64] = (codes == CRATE).sum(axis=0)
    return heights


class StackOfThree(SuiteGame):
    """Stacks of crates stand on the bottom row, one per column. Clicking the top crate of a
    stack of exactly three crates removes that stack; clicking the top crate of any other stack
    loses the game; any other click does nothing. You win when no stack of three is left."""

    person_rule: ClassVar[str] = "Click the top crate of a stack of exactly three crates."
    tokens: ClassVar[tuple[str, ...]] = ("empty", "crate")
    required_pieces: ClassVar[dict[str, tuple[int, int | None]]] = {"crate": (1, None)}
    symmetries: ClassVar[tuple[Symmetry, ...]] = (Symmetry("flip_lr"),)
    padding_keeps_rule: ClassVar[bool] = False  # stacks stand on the bottom row
    styles: ClassVar[dict[str, Sprite]] = {
        "crate": Sprite.of("square", "#8d6e63", background="#ffffff", edge="#4e342e"),
    }
    symbols: ClassVar[dict[str, str]] = {"crate": "#"}

    def check_pieces(self, codes: CodeGrid) -> list[str]:
        problems = super().check_pieces(codes)
        h = codes.shape[0]
        for c, height in enumerate(_heights(codes)):
            if (codes[h - int(height) :, c] != CRATE).any():
                problems.append(
                    f"column {c} has a crate that rests on neither a crate nor the floor"
                )
        return problems

    def _tops(self, codes: CodeGrid) -> list[Action]:
        h = codes.shape[0]
        return [(h - TARGET, int(c)) for c in np.flatnonzero(_heights(codes) == TARGET)]

    def step_codes(self, codes: CodeGrid, action: Action) -> tuple[CodeGrid, float, bool]:
        grid = codes.copy()
        r, c = int(action[0]), int(action[1])
        h = grid.shape[0]
        height = int(_heights(grid)[c])
        if grid[r, c] != CRATE or r != h - height:  # not the top crate of a stack
            return grid, 0.0, False
        if height != TARGET:
            return grid, 0.0, True
        grid[:, c] = EMPTY
        won = not self._tops(grid)
        return grid, float(won), won

    def expert_codes(self, codes: CodeGrid) -> Action:
        return self._tops(codes)[0]

    def expert_options_codes(self, codes: CodeGrid) -> list[Action]:
        return self._tops(codes)

    def draw_layout(self, rng: np.random.Generator, full: bool) -> CodeGrid | None:
        if full:
            h, w, tallest, threes = int(rng.integers(6, 12)), int(rng.integers(5, 13)), 8, 3
        else:
            h, w, tallest, threes = 5, int(rng.integers(3, 7)), 4, 2
        tallest = min(tallest, h - 1)
        others = [k for k in range(1, tallest + 1) if k != TARGET]
        heights = [int(rng.choice(others)) for _ in range(w)]
        for c in rng.choice(w, size=int(rng.integers(1, min(threes, w) + 1)), replace=False):
            heights[int(c)] = TARGET
        grid = np.full((h, w), EMPTY, dtype=np.int8)
        for c, k in enumerate(heights):
            grid[h - k :, c] = CRATE
        return grid
