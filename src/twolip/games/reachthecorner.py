"""ReachTheCorner: ReachForTheStar's tokens and physics, with the goal in a top corner.

The paper's transfer task (Appendix H): the same environment as ReachForTheStar, but the agent
must reach the top corner on the far side of the grid from where it starts. That corner holds
the ``star``, so the state alone says where the goal is and every ReachForTheStar feature keeps
its meaning; done = reward = the agent enters the star's cell, as in ReachForTheStar. What
changes is the geometry: the staircase has to reach row 0, so it is H-3 blocks high and ends at
the border column. The ReachForTheStar expert solves it unchanged. docs/games/ReachTheCorner.md
explains the design.
"""

from __future__ import annotations

from functools import cache

import numpy as np

from twolip.games.grids import CodeGrid
from twolip.games.reachforthestar import STAR, ReachForTheStar, build_layout

CANONICAL_SEED = 2020
"""``numpy.random.default_rng(CANONICAL_SEED)`` draws the 20 canonical instances."""
_NUM_CANONICAL = 20


def draw_corner_layout(
    rng: np.random.Generator, heights: tuple[int, int], max_left: int, max_gap: int
) -> CodeGrid:
    """One layout: H in ``heights`` (inclusive), the agent on the floor row, the star in the
    top corner on the far side.

    The agent stands ``left`` cells from its own border and ``gap`` cells short of where the
    expert needs it (star column - agent column = H-3 + 1 + gap, like ReachForTheStar's
    ``sh + ads``). ``left <= H-3`` keeps the agent off the middle column, on its own half, so
    "the far corner" is never ambiguous.
    """
    h = int(rng.integers(heights[0], heights[1] + 1))
    left = int(rng.integers(0, min(max_left, h - 3) + 1))
    gap = int(rng.integers(0, max_gap + 1))
    w = left + gap + h - 1
    return build_layout(h, w, (0, w - 1), (h - 3, left), bool(rng.random() < 0.5))


def draw_wide_corner_layout(
    rng: np.random.Generator, heights: tuple[int, int], widths: tuple[int, int]
) -> CodeGrid | None:
    """Like :func:`draw_corner_layout` with the width uniform in ``widths``: the staircase
    keeps a height the expert can build in 200 steps and the walk to it grows. None when no
    height fits the width."""
    w = int(rng.integers(widths[0], widths[1] + 1))
    top = min(heights[1], w + 1)
    if top < heights[0]:
        return None
    h = int(rng.integers(heights[0], top + 1))
    left = int(rng.integers(0, min(h - 3, w - h + 1) + 1))
    return build_layout(h, w, (0, w - 1), (h - 3, left), bool(rng.random() < 0.5))


@cache
def _canonical() -> tuple[CodeGrid, ...]:
    rng = np.random.default_rng(CANONICAL_SEED)
    grids = []
    for _ in range(_NUM_CANONICAL):
        grid = draw_corner_layout(rng, (6, 12), 4, 5)
        grid.setflags(write=False)
        grids.append(grid)
    return tuple(grids)


class ReachTheCorner(ReachForTheStar):
    """ReachTheCorner: climb a full-height staircase to the star in a top corner."""

    name = "ReachTheCorner"
    dsl_values = None
    """Not a task of the original: the oracle DSL enumerates over the tokens in their order."""
    MIN_GENERATED_SIDE = 6
    rules = (
        "The goal is the star in a top corner of the grid, on the far side from where the agent "
        "starts. Clicking an empty cell drops a block (drawn) that falls until it lands on "
        "something. Clicking the left or right arrow moves the agent one cell that way if that "
        "cell is empty or holds the star; if it holds a block whose cell above is empty (or the "
        "star), the agent climbs onto the block instead. After these clicks the agent and blocks "
        "fall through empty cells. Clicking anything else does nothing. You win when the agent "
        "moves into the corner cell with the star, which takes a staircase of blocks reaching "
        "up to the top row at the border."
    )

    def check_pieces(self, codes: CodeGrid) -> list[str]:
        """ReachForTheStar's checks, and the star (while there is one) in a top corner."""
        problems = super().check_pieces(codes)
        w = codes.shape[1]
        for r, c in np.argwhere(codes == STAR):
            if r != 0 or c not in (0, w - 1):
                problems.append(
                    f"the star is at {(int(r), int(c))}, but the goal of ReachTheCorner is a top "
                    f"corner, (0, 0) or (0, {w - 1})"
                )
        return problems

    def canonical_codes(self) -> list[CodeGrid]:
        """20 instances drawn from ``default_rng(2020)``: H 6..12, W 5..20."""
        return [g.copy() for g in _canonical()]

    def _draw(self, rng: np.random.Generator) -> CodeGrid:
        # Up to H = 17: the staircase then takes 14 * 15 / 2 = 105 clicks, and the walk < 50.
        return draw_corner_layout(rng, (6, 17), 8, 8)

    def _draw_sized(self, rng: np.random.Generator, sides: tuple[int, int]) -> CodeGrid | None:
        return draw_wide_corner_layout(rng, (6, 17), sides)
