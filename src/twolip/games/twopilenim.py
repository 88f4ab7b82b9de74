"""TwoPileNim: two piles of tokens, take from one pile per turn, whoever takes the last token wins.

Column 0 is the left pile and column 1 the right pile, each a solid stack at the bottom of its
column. Clicking a token removes it and every token above it; the built-in opponent then
equalises the piles (or, with equal piles, takes one token from the left pile). The expert plays
that same rule, and since the piles start unequal it always wins.

Only tokens and empty cells exist (codes 0 and 1), so emptying a stretch of a column removes
exactly the tokens in it.
"""

from __future__ import annotations

from functools import cache
from typing import ClassVar

import numpy as np

from twolip.errors import ExpertError, UnsupportedStateError
from twolip.games import sprites
from twolip.games.base import Game
from twolip.games.grids import Action, CodeGrid
from twolip.games.symmetry import mirror_lr

EMPTY, TOKEN = 0, 1
_NUM_CANONICAL = 20
_MIN_GEN_HEIGHT = 3
_MAX_GEN_HEIGHT = 41
_HORIZON = 200


# --------------------------------------------------------------------------- dynamics
# The grid is handled as a bytearray of its row-major codes: ``bytes.rfind`` (memchr) finds the
# lowest empty cell and ``in`` finds a token, far cheaper than numpy calls on a 2 x 41 grid.
_EMPTY_BYTE = bytes([EMPTY])
_TOKEN_BYTE = bytes([TOKEN])


def _reply(buf: bytes | bytearray, h: int, w: int) -> Action:
    """The rule shared by the opponent and the expert: equalise, else take one from the left.

    Raises ``LookupError`` where the original's rule breaks (no empty cell, a one-column grid,
    or nothing to take below the lowest empty row).
    """
    last = buf.rfind(_EMPTY_BYTE)
    if last < 0:
        raise LookupError("there is no empty cell, so the rule has no lowest empty row")
    r1 = last // w
    if buf[r1 * w] == TOKEN:
        return r1, 0
    if w < 2:
        raise LookupError("the grid has one column, so the rule reads off the board")
    if buf[r1 * w + 1] == TOKEN:
        return r1, 1
    if r1 + 1 >= h:
        raise LookupError(
            f"row {r1} is the bottom row and empty, so the rule clicks below the board"
        )
    return r1 + 1, 0


def _take(buf: bytearray, r: int, c: int, w: int) -> None:
    """Remove the token at (r, c) and every token above it, in place."""
    buf[c : (r + 1) * w : w] = bytes(r + 1)


def _reward(before: bytes, h: int, w: int, action: Action, done: bool) -> float:
    """1 iff the board is now empty and the click took the last tokens, as the original tests it."""
    r, c = action
    if not done or r != h - 1:
        return 0.0
    if c == 0:
        if w < 2:
            raise UnsupportedStateError(
                "TwoPileNim: the board is empty on a one-column grid and the original's reward "
                "reads the missing right pile; use a grid exactly 2 columns wide"
            )
        return 0.0 if _TOKEN_BYTE in before[1::w] else 1.0
    if c == 1:
        return 0.0 if _TOKEN_BYTE in before[0::w] else 1.0
    return 0.0


# --------------------------------------------------------------------------- instances
def _layout(height: int, left_empty: int, right_empty: int) -> CodeGrid:
    codes = np.full((height, 2), TOKEN, dtype=np.int8)
    codes[:left_empty, 0] = EMPTY
    codes[:right_empty, 1] = EMPTY
    return codes


@cache
def _canonical() -> tuple[CodeGrid, ...]:
    """The original's 20 layouts, drawn from ``RandomState(0)`` in the original's order."""
    rng = np.random.RandomState(0)
    out = []
    for _ in range(_NUM_CANONICAL):
        height = rng.randint(2, 20)
        left = rng.randint(1, height)
        while True:  # never spins for the first 20 draws (RULES.md quirk 13)
            right = rng.randint(1, height)
            if right != left:
                break
        codes = _layout(height, left, right)
        codes.flags.writeable = False
        out.append(codes)
    return tuple(out)


def _draw(
    rng: np.random.Generator, heights: tuple[int, int] = (_MIN_GEN_HEIGHT, _MAX_GEN_HEIGHT)
) -> CodeGrid:
    """One new layout: height in ``heights`` (3..41), two unequal piles of 1..height-1 tokens."""
    height = int(rng.integers(heights[0], heights[1] + 1))
    left, right = (int(x) for x in rng.choice(np.arange(1, height), size=2, replace=False))
    return _layout(height, height - left, height - right)


class TwoPileNim(Game):
    """Two-pile Nim against the computer; see the module docstring."""

    name = "TwoPileNim"
    tokens: ClassVar[tuple[str, ...]] = ("empty", "token")
    symbols: ClassVar[dict[str, str]] = {"empty": ".", "token": "o"}
    styles: ClassVar[dict[str, sprites.Sprite]] = {"empty": sprites.EMPTY, "token": sprites.COIN}
    border_matters = True
    symmetries = (mirror_lr(),)
    rules = (
        "Two piles of tokens stand in the two columns, stacked at the bottom. Clicking a token "
        "removes it and every token above it in that column; clicking an empty cell does "
        "nothing and the computer does not reply. After each real move the computer replies: "
        "it cuts the larger pile down to the size of the smaller one, or with equal piles takes "
        "one token from the left pile. Taking the last token yourself wins (reward 1); if the "
        "computer takes it, the game ends with reward 0."
    )
    versus_computer: ClassVar[bool] = True
    required_pieces: ClassVar[dict[str, tuple[int, int | None]]] = {"token": (1, None)}

    def check_pieces(self, codes: CodeGrid) -> list[str]:
        """Besides a token to take: exactly two columns, each a solid stack at the bottom."""
        problems = super().check_pieces(codes)
        if codes.shape[1] != 2:
            problems.append(
                f"needs exactly 2 columns (the left and the right pile), found {codes.shape[1]}"
            )
            return problems
        for c, side in enumerate(("left", "right")):
            col = codes[:, c]
            n = int(col.sum())
            if n and not col[col.shape[0] - n :].all():
                problems.append(
                    f"the {side} pile (column {c}) must be a solid stack of tokens at the bottom "
                    "with only empty cells above it"
                )
        return problems

    def step_codes(self, codes: CodeGrid, action: Action) -> tuple[CodeGrid, float, bool]:
        """The agent's click, then the opponent's reply if the click took something."""
        h, w = codes.shape
        r, c = action
        before = codes.tobytes()
        buf = bytearray(before)
        if buf[r * w + c] == TOKEN:
            _take(buf, r, c, w)
            if _TOKEN_BYTE in buf:
                try:
                    orow, ocol = _reply(buf, h, w)
                except LookupError as exc:
                    raise UnsupportedStateError(
                        f"TwoPileNim: the opponent cannot move here ({exc}); the original "
                        "crashes. Use two solid piles stacked at the bottom of a 2-column grid"
                    ) from None
                _take(buf, orow, ocol, w)
        done = _TOKEN_BYTE not in buf
        new = np.frombuffer(buf, dtype=np.int8).reshape(h, w)
        return new, _reward(before, h, w, action, done), done

    def expert_codes(self, codes: CodeGrid) -> Action:
        """The opponent's own rule (equalise the piles), which wins from unequal piles."""
        try:
            return _reply(codes.tobytes(), *codes.shape)
        except LookupError as exc:
            raise ExpertError(f"TwoPileNim: the expert cannot act here: {exc}") from None

    def canonical_codes(self) -> list[CodeGrid]:
        return [c.copy() for c in _canonical()]

    def draw_codes(self, rng: np.random.Generator) -> CodeGrid | None:
        """Heights up to 41 (piles up to 40), piles unequal so the expert wins."""
        return _draw(rng)

    MIN_GENERATED_SIDE: ClassVar[int] = _MIN_GEN_HEIGHT

    def draw_sized_codes(self, rng: np.random.Generator, sides: tuple[int, int]) -> CodeGrid | None:
        """The height (the longer side: the board is 2 wide) uniform in ``sides``."""
        return _draw(rng, (max(sides[0], _MIN_GEN_HEIGHT), sides[1]))
