"""LampParity: press the button that names the parity of the lit lamps until none is lit.

The right click depends on a count over the whole board, not on anything near the button. The
training layouts keep both buttons on the bottom row, even left of odd, with few lamps; the full
ones put the buttons anywhere and light up to seven lamps.
"""

from __future__ import annotations

from typing import ClassVar, cast

import numpy as np

from twolip.games import Action, CodeGrid, Sprite, Symmetry
from twolip.games.symmetry import TRANSFORMS, Transform
from twolip_suite.base import SuiteGame

EMPTY, LAMP_ON, LAMP_OFF, EVEN, ODD = range(5)


class LampParity(SuiteGame):
    """Lamps, lit or unlit, stand on the board beside an even and an odd button. Clicking the
    button that names the parity of the number of lit lamps turns the first lit lamp in reading
    order off; clicking the other button loses the game; any other click does nothing. You win
    as soon as no lamp is lit."""

    person_rule: ClassVar[str] = "Press even when an even number of lamps is lit, otherwise odd."
    tokens: ClassVar[tuple[str, ...]] = ("empty", "lamp_on", "lamp_off", "even", "odd")
    required_pieces: ClassVar[dict[str, tuple[int, int | None]]] = {
        "even": (1, 1),
        "odd": (1, 1),
    }
    symmetries: ClassVar[tuple[Symmetry, ...]] = tuple(
        Symmetry(cast(Transform, t)) for t in TRANSFORMS
    )
    styles: ClassVar[dict[str, Sprite]] = {
        "lamp_on": Sprite.of("circle", "#ffd21f", edge="#a07800"),
        "lamp_off": Sprite.of("circle", "#5a5a5a", edge="#2e2e2e"),
        "even": Sprite.of("square", "#1f77b4", background="#ffffff"),
        "odd": Sprite.of("diamond", "#c2185b", background="#ffffff"),
    }
    symbols: ClassVar[dict[str, str]] = {"lamp_on": "*", "lamp_off": "o", "even": "2", "odd": "1"}

    def step_codes(self, codes: CodeGrid, action: Action) -> tuple[CodeGrid, float, bool]:
        grid = codes.copy()
        clicked = grid[action]
        if clicked in (EVEN, ODD):
            lit = np.flatnonzero(grid == LAMP_ON)
            if clicked != (ODD if len(lit) % 2 else EVEN):
                return grid, 0.0, True
            if len(lit):
                grid.flat[lit[0]] = LAMP_OFF
        won = not (grid == LAMP_ON).any()
        return grid, float(won), won

    def expert_codes(self, codes: CodeGrid) -> Action:
        button = ODD if int((codes == LAMP_ON).sum()) % 2 else EVEN
        ((r, c),) = np.argwhere(codes == button)
        return int(r), int(c)

    def draw_layout(self, rng: np.random.Generator, full: bool) -> CodeGrid | None:
        if full:
            h, w = (int(x) for x in rng.integers(5, 13, size=2))
            lit, unlit = int(rng.integers(1, 8)), int(rng.integers(0, 7))
        else:
            h, w = (int(x) for x in rng.integers(4, 8, size=2))
            lit, unlit = int(rng.integers(1, 4)), int(rng.integers(0, 3))
        grid = np.full((h, w), EMPTY, dtype=np.int8)
        if full:
            cells = rng.permutation(h * w)[: 2 + lit + unlit]
            buttons, lamps = cells[:2], cells[2:]
        else:
            left, right = sorted(int(x) for x in rng.choice(w, size=2, replace=False))
            buttons = np.array([(h - 1) * w + left, (h - 1) * w + right])
            lamps = rng.permutation((h - 1) * w)[: lit + unlit]
        grid.flat[buttons] = (EVEN, ODD)
        grid.flat[lamps[:lit]] = LAMP_ON
        grid.flat[lamps[lit:]] = LAMP_OFF
        return grid
