"""LowestTower: level the towers by always building on a lowest one.

Every column is a tower standing on the bottom row (an empty column is a tower of height 0).
Only building on a lowest tower never raises the tallest one, so a board whose top row starts
empty keeps it empty, and the game ends after at most (tallest - lowest) * columns clicks.
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np
import numpy.typing as npt

from twolip.games import Action, CodeGrid, Sprite, Symmetry
from twolip_suite.base import SuiteGame

EMPTY, BLOCK = range(2)


def _heights(codes: CodeGrid) -> npt.NDArray[np.int64]:
    """Each column's number of blocks (its height, when no block floats)."""
    heights: npt.NDArray[np.int64] = (codes == BLOCK).sum(axis=0)
    return heights


class LowestTower(SuiteGame):
    """Towers of blocks stand on the bottom row, one per column (an empty column is a tower of
    height 0). Clicking the empty cell on top of a lowest tower (just above its top block, or
    the bottom cell of an empty column) adds a block there; clicking the top cell of any other
    tower loses the game; any other click does nothing. You win when every tower has the same
    height."""

    person_rule: ClassVar[str] = "Put a block on the lowest tower."

    tokens = ("empty", "block")
    required_pieces: ClassVar[dict[str, tuple[int, int | None]]] = {"block": (1, None)}
    symmetries: ClassVar[tuple[Symmetry, ...]] = (Symmetry("flip_lr"),)
    padding_keeps_rule: ClassVar[bool] = False  # towers stand on the bottom row
    styles: ClassVar[dict[str, Sprite]] = {
        "block": Sprite.of("square", "#b5651d", background="#ffffff", edge="#6b3a0f"),
    }
    symbols: ClassVar[dict[str, str]] = {"block": "#"}

    def check_pieces(self, codes: CodeGrid) -> list[str]:
        problems = super().check_pieces(codes)
        h = codes.shape[0]
        for c, height in enumerate(_heights(codes)):
            if (codes[h - int(height) :, c] != BLOCK).any():
                problems.append(
                    f"column {c} has a block that rests on neither a block nor the floor"
                )
        return problems

    def step_codes(self, codes: CodeGrid, action: Action) -> tuple[CodeGrid, float, bool]:
        grid = codes.copy()
        r, c = int(action[0]), int(action[1])
        h = grid.shape[0]
        heights = _heights(grid)
        if r != h - 1 - int(heights[c]):  # not the top cell of column c's tower
            return grid, 0.0, False
        if heights[c] != heights.min():
            return grid, 0.0, True
        grid[r, c] = BLOCK
        heights[c] += 1
        won = bool(heights.min() == heights.max())
        return grid, float(won), won

    def expert_codes(self, codes: CodeGrid) -> Action:
        return self.expert_options_codes(codes)[0]

    def expert_options_codes(self, codes: CodeGrid) -> list[Action]:
        """The top cells of all the lowest towers, left to right (one row, so reading order):
        any of them is right, and the expert takes the leftmost."""
        heights = _heights(codes)
        low = int(heights.min())
        return [(codes.shape[0] - 1 - low, int(c)) for c in np.flatnonzero(heights == low)]

    def draw_layout(self, rng: np.random.Generator, full: bool) -> CodeGrid | None:
        if full:
            w, h, top = int(rng.integers(4, 13)), int(rng.integers(6, 13)), 8
        else:
            w, h, top = int(rng.integers(4, 6)), int(rng.integers(5, 8)), 3
        heights = rng.integers(0, min(top, h - 1) + 1, size=w)
        if heights.min() == heights.max():
            return None
        grid = np.full((h, w), EMPTY, dtype=np.int8)
        for c, height in enumerate(heights):
            grid[h - int(height) :, c] = BLOCK
        return grid
