"""KnightHop: a knight collects coins, each a chess knight's move from where it stands.

The layouts chain the coins so that at every step exactly one of them is a knight's move away;
rocks are distractors. The training layouts only hop down and to the right (offsets (+1, +2)
and (+2, +1)), so a learner that counts "one or two cells down-right" instead of the knight's
move fails the test layouts, which hop in all eight directions on larger boards.
"""

from __future__ import annotations

from typing import ClassVar, cast

import numpy as np

from twolip.errors import ExpertError, InvalidGridError
from twolip.games import Action, CodeGrid, Sprite, Symmetry
from twolip.games.symmetry import TRANSFORMS, Transform
from twolip_suite.base import SuiteGame

EMPTY, KNIGHT, COIN, ROCK = range(4)
KNIGHT_MOVES: tuple[tuple[int, int], ...] = (
    (1, 2),
    (2, 1),
    (2, -1),
    (1, -2),
    (-1, -2),
    (-2, -1),
    (-2, 1),
    (-1, 2),
)
TRAIN_MOVES: tuple[tuple[int, int], ...] = ((1, 2), (2, 1))
"""The training layouts' hops: down and to the right only."""


def _is_knight_move(a: Action, b: Action) -> bool:
    return (a[0] - b[0], a[1] - b[1]) in KNIGHT_MOVES


def _knight(codes: CodeGrid) -> Action:
    cells = np.argwhere(codes == KNIGHT)
    if len(cells) != 1:
        raise InvalidGridError(f"KnightHop: expected one 'knight', found {len(cells)}")
    return int(cells[0][0]), int(cells[0][1])


def _hops(codes: CodeGrid) -> list[Action]:
    """The coins a knight's move from the knight, in reading order."""
    r, c = _knight(codes)
    h, w = codes.shape
    cells = [
        (r + dr, c + dc)
        for dr, dc in KNIGHT_MOVES
        if 0 <= r + dr < h and 0 <= c + dc < w and codes[r + dr, c + dc] == COIN
    ]
    return sorted(cells)


class KnightHop(SuiteGame):
    """Collect every coin with the knight: clicking a coin that is a chess knight's move away
    from the knight (two cells one way and one cell across) moves the knight there and takes
    the coin; clicking anything else does nothing. Rocks never block. You win when no coin is
    left."""

    person_rule: ClassVar[str] = "Click the coin a knight's move away from the knight."

    tokens: ClassVar[tuple[str, ...]] = ("empty", "knight", "coin", "rock")
    required_pieces: ClassVar[dict[str, tuple[int, int | None]]] = {
        "knight": (1, 1),
        "coin": (0, None),
    }
    symmetries: ClassVar[tuple[Symmetry, ...]] = tuple(
        Symmetry(cast(Transform, t)) for t in TRANSFORMS
    )
    styles: ClassVar[dict[str, Sprite]] = {
        "knight": Sprite.of("person", "#1f4fb4", edge="#0d2a66"),
        "coin": Sprite.of("circle", "#ffd21f", edge="#7a5b00"),
        "rock": Sprite.of("square", "#7f7f7f", background="#6f6f6f"),
    }
    symbols: ClassVar[dict[str, str]] = {"knight": "N", "coin": "o", "rock": "#"}

    def step_codes(self, codes: CodeGrid, action: Action) -> tuple[CodeGrid, float, bool]:
        grid = codes.copy()
        if grid[action] == COIN and action in _hops(codes):
            grid[_knight(codes)] = EMPTY
            grid[action] = KNIGHT
        won = not (grid == COIN).any()
        return grid, float(won), won

    def expert_codes(self, codes: CodeGrid) -> Action:
        hops = _hops(codes)
        if not hops:
            raise ExpertError("KnightHop expert: no coin is a knight's move from the knight")
        return hops[0]

    def expert_options_codes(self, codes: CodeGrid) -> list[Action]:
        return _hops(codes) or [self.expert_codes(codes)]

    def draw_layout(self, rng: np.random.Generator, full: bool) -> CodeGrid | None:
        lo, hi = (5, 12) if full else (5, 8)
        h, w = int(rng.integers(lo, hi + 1)), int(rng.integers(lo, hi + 1))
        moves = KNIGHT_MOVES if full else TRAIN_MOVES
        n = int(rng.integers(1, 4))
        chain = _draw_chain(rng, h, w, n, moves)
        if chain is None:
            return None
        grid = np.full((h, w), EMPTY, dtype=np.int8)
        grid[chain[0]] = KNIGHT
        for cell in chain[1:]:
            grid[cell] = COIN
        free = np.argwhere(grid == EMPTY)
        rocks = rng.choice(len(free), size=int(rng.integers(2, 7)), replace=False)
        grid[free[rocks, 0], free[rocks, 1]] = ROCK
        # Exactly one coin is in reach at every state of the expert's play.
        state = grid
        for cell in chain[1:]:
            if _hops(state) != [cell]:
                return None
            state, _, _ = self.step_codes(state, cell)
        return grid


def _draw_chain(
    rng: np.random.Generator,
    h: int,
    w: int,
    n: int,
    moves: tuple[tuple[int, int], ...],
) -> list[Action] | None:
    """The knight's start and ``n`` coins, each a move from the one before and none a knight's
    move from any earlier cell of the knight but the last (so only the next coin is in reach)."""
    for _ in range(30):
        chain: list[Action] = [(int(rng.integers(h)), int(rng.integers(w)))]
        for _ in range(n):
            r, c = chain[-1]
            options = [
                (r + dr, c + dc)
                for dr, dc in moves
                if 0 <= r + dr < h
                and 0 <= c + dc < w
                and (r + dr, c + dc) not in chain
                and not any(_is_knight_move((r + dr, c + dc), p) for p in chain[:-1])
            ]
            if not options:
                break
            chain.append(options[int(rng.integers(len(options)))])
        else:
            return chain
    return None
