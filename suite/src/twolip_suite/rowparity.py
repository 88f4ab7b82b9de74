"""RowParity: press the switch of each row that has an odd number of lit lamps.

The right click depends on a count along the switch's row, which no neighbourhood of the switch
shows. The training layouts have few, short rows with at most three lit lamps each; the full
ones are wider and taller, with up to seven lit lamps in a row and unlit lamps between them.
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from twolip.games import Action, CodeGrid, Sprite, Symmetry
from twolip_suite.base import SuiteGame

EMPTY, SWITCH, LAMP_ON, LAMP_OFF = range(4)


def _odd_rows(codes: CodeGrid) -> list[int]:
    return [int(r) for r in np.flatnonzero((codes == LAMP_ON).sum(axis=1) % 2 == 1)]


class RowParity(SuiteGame):
    """Every row starts with a switch in its leftmost cell; lamps, lit or unlit, stand to its
    right. Pressing the switch of a row with an odd number of lit lamps turns that row's first
    lit lamp off; pressing the switch of any other row loses the game; any other click does
    nothing. You win when every row has an even number of lit lamps."""

    person_rule: ClassVar[str] = "Press the switch of a row with an odd number of lit lamps."
    tokens: ClassVar[tuple[str, ...]] = ("empty", "switch", "lamp_on", "lamp_off")
    symmetries: ClassVar[tuple[Symmetry, ...]] = (Symmetry("flip_ud"),)
    padding_keeps_rule: ClassVar[bool] = False  # the switches stand in the leftmost column
    styles: ClassVar[dict[str, Sprite]] = {
        "switch": Sprite.of("square", "#1f77b4", background="#ffffff"),
        "lamp_on": Sprite.of("circle", "#ffd21f", edge="#a07800"),
        "lamp_off": Sprite.of("circle", "#5a5a5a", edge="#2e2e2e"),
    }
    symbols: ClassVar[dict[str, str]] = {"switch": "S", "lamp_on": "*", "lamp_off": "o"}

    def check_pieces(self, codes: CodeGrid) -> list[str]:
        problems = super().check_pieces(codes)
        if (codes[:, 0] != SWITCH).any() or (codes[:, 1:] == SWITCH).any():
            problems.append("every row needs one switch, in its leftmost cell")
        return problems

    def step_codes(self, codes: CodeGrid, action: Action) -> tuple[CodeGrid, float, bool]:
        grid = codes.copy()
        r, c = int(action[0]), int(action[1])
        if grid[r, c] != SWITCH:
            return grid, 0.0, False
        if r not in _odd_rows(grid):
            return grid, 0.0, True
        grid[r, int(np.flatnonzero(grid[r] == LAMP_ON)[0])] = LAMP_OFF
        won = not _odd_rows(grid)
        return grid, float(won), won

    def expert_codes(self, codes: CodeGrid) -> Action:
        return self.expert_options_codes(codes)[0]

    def expert_options_codes(self, codes: CodeGrid) -> list[Action]:
        return [(r, 0) for r in _odd_rows(codes)]

    def draw_layout(self, rng: np.random.Generator, full: bool) -> CodeGrid | None:
        if full:
            h, w = int(rng.integers(4, 11)), int(rng.integers(6, 13))
            most_lit, most_odd = min(7, w - 1), 4
        else:
            h, w = int(rng.integers(3, 6)), int(rng.integers(4, 7))
            most_lit, most_odd = 3, 2
        grid = np.full((h, w), EMPTY, dtype=np.int8)
        grid[:, 0] = SWITCH
        odd = set(rng.choice(h, size=int(rng.integers(1, min(most_odd, h) + 1)), replace=False))
        for r in range(h):
            parity = 1 if r in odd else 0
            lit = int(rng.choice([k for k in range(most_lit + 1) if k % 2 == parity]))
            unlit = int(rng.integers(0, w - lit)) if full else int(rng.integers(0, 2))
            cells = 1 + rng.permutation(w - 1)[: min(w - 1, lit + unlit)]
            grid[r, cells[:lit]] = LAMP_ON
            grid[r, cells[lit:]] = LAMP_OFF
        return grid
