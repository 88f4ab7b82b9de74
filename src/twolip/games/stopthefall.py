"""StopTheFall: stack blocks under a falling token so that it does not land next to fire.

Clicking an empty cell places a block (``drawn_token``) that stays in the air; clicking the
advance token turns it static and lets everything fall: the faller and the blocks drop through
``empty`` cells only. The game is won when no advance token is left and the faller does not
touch fire (``red_token``) on any of its four sides; landing next to fire is a dead end.

Clicks that draw a block change one cell, so the hot loop works on a ``bytearray`` copy where
scalar reads and writes are cheap; gravity (whole grid, numpy) runs only after an advance.
"""

from __future__ import annotations

from functools import cache
from typing import ClassVar

import numpy as np

from twolip.errors import ExpertError
from twolip.games import sprites
from twolip.games.base import Game
from twolip.games.gravity import Gravity
from twolip.games.grids import Action, CodeGrid
from twolip.games.layout_files import read_layouts
from twolip.games.symmetry import mirror_lr

EMPTY, FALLING, RED, STATIC, ADVANCE, DRAWN = range(6)
_TOKENS = (
    "empty",
    "falling_token",
    "red_token",
    "static_token",
    "advance_token",
    "drawn_token",
)
_BYTE = [bytes([i]) for i in range(6)]
_INT8 = np.dtype(np.int8)
GRAVITY = Gravity(len(_TOKENS), (FALLING, DRAWN))
_LAYOUTS = "stopthefall.txt"
_HORIZON = 200


# --------------------------------------------------------------------------- dynamics
def _won(buf: bytearray, h: int, w: int) -> bool:
    """The original's reward test: no advance token left and no faller touching fire."""
    if buf.find(_BYTE[ADVANCE]) >= 0:
        return False
    p = buf.find(_BYTE[FALLING])
    while p >= 0:
        r, c = divmod(p, w)
        if (
            (r > 0 and buf[p - w] == RED)
            or (r < h - 1 and buf[p + w] == RED)
            or (c > 0 and buf[p - 1] == RED)
            or (c < w - 1 and buf[p + 1] == RED)
        ):
            return False
        p = buf.find(_BYTE[FALLING], p + 1)
    return True


def _click(buf: bytearray, i: int, h: int, w: int) -> None:
    """Apply a click at flat index ``i``, in place."""
    tok = buf[i]
    if tok == EMPTY:
        buf[i] = DRAWN
    elif tok == ADVANCE:
        buf[i] = STATIC
        GRAVITY.settle_inplace(np.ndarray((h, w), _INT8, buf))


def _expert_buf(buf: bytes | bytearray, h: int, w: int) -> int:
    """The expert's click as a flat index (RULES.md, "Expert policies"), quirks included."""
    p = buf.find(_BYTE[FALLING])
    if p < 0:
        raise ExpertError("StopTheFall expert: there is no 'falling_token' on the board")
    r, c = divmod(p, w)
    # Predict the landing: walk down until the cell below is static or drawn, looking through
    # fire, advance tokens and everything else, as the original does.
    below = buf[p + w :: w]
    stops = [k for k in (below.find(_BYTE[STATIC]), below.find(_BYTE[DRAWN])) if k >= 0]
    if not stops:
        raise ExpertError(
            f"StopTheFall expert: nothing static or drawn below the faller in column {c}, so "
            "the original's landing search runs off the bottom of the board"
        )
    r += min(stops)
    if c == w - 1:
        raise ExpertError(
            f"StopTheFall expert: the faller lands in the last column ({c}), where the "
            "original reads the cell to its right off the board"
        )
    left = buf[r * w + (c - 1) % w]  # the original's c-1 wraps to the last column at c = 0
    if left == RED or buf[r * w + c + 1] == RED:
        return r * w + c
    a = buf.find(_BYTE[ADVANCE])
    if a < 0:
        raise ExpertError(
            "StopTheFall expert: there is no 'advance_token' to press (the original crashes here)"
        )
    return a


def _solves(codes: CodeGrid, horizon: int = _HORIZON) -> bool:
    """Whether the expert wins within ``horizon`` steps (expert errors count as no)."""
    h, w = codes.shape
    buf = bytearray(codes.tobytes())
    try:
        for _ in range(horizon):
            _click(buf, _expert_buf(buf, h, w), h, w)
            if _won(buf, h, w):
                return True
    except ExpertError:
        return False
    return False


# --------------------------------------------------------------------------- layouts
@cache
def _canonical() -> tuple[CodeGrid, ...]:
    """The 20 hand-made layouts of the original, from layouts/stopthefall.txt."""
    return read_layouts(_LAYOUTS, {StopTheFall.symbols[t]: i for i, t in enumerate(_TOKENS)})


def _put(grid: CodeGrid, keep: np.ndarray, rows: slice, cols: slice, code: int) -> None:
    """Write ``code`` over the empty, unprotected cells of a rectangle."""
    sub = grid[rows, cols]
    sub[(sub == EMPTY) & ~keep[rows, cols]] = code


def _draw_layout(rng: np.random.Generator, sides: tuple[int, int] | None = None) -> CodeGrid | None:
    """One random layout the expert solves by construction, or None to redraw.

    With ``sides`` the height (the longer side) is uniform in that range and the width in
    5..max(24, 3/5 of the height), so the board grows in both directions.

    The faller's column (never a border column) is empty from the top down to a static
    surface, so the expert's landing search (which looks through fire) is right. Fire beside
    that column makes the expert stack blocks on the surface; the faller starts at or above the
    first row free of side fire, so the stack never reaches it.
    """
    if sides is None:
        h, w = int(rng.integers(8, 41)), int(rng.integers(5, 25))
    else:
        h = int(rng.integers(max(sides[0], 8), sides[1] + 1))
        w = int(rng.integers(5, min(sides[1], max(24, 3 * h // 5)) + 1))
    grid = np.zeros((h, w), dtype=np.int8)
    thick = int(rng.integers(1, 4))
    under = int(rng.integers(1, 5)) if h >= 16 and rng.random() < 0.2 else 0
    ground = h - under - thick  # top row of the ground, sometimes hanging over empty rows
    grid[ground : ground + thick] = STATIC
    c = int(rng.integers(1, w - 1))
    surface = ground
    if ground >= 10 and rng.random() < 0.5:
        surface = int(rng.integers(ground // 3 + 2, ground - 1))
        left, right = int(rng.integers(0, c + 1)), int(rng.integers(c, w))
        grid[surface : surface + int(rng.integers(1, 3)), left : right + 1] = STATIC
    land = surface - 1
    keep = np.zeros((h, w), dtype=bool)
    keep[: surface + 1, c] = True  # the faller's path and what it lands on

    # Fire right beside the landing cell: the expert must build up past it.
    for side in (c - 1, c + 1):
        if rng.random() < 0.75:
            top = land - int(rng.integers(0, min(12, land - 1) + 1))
            if rng.random() < 0.3:
                top = max(1, top - int(rng.integers(1, 6)))
                bottom = land - int(rng.integers(0, land - top + 1))
            else:
                bottom = land
            _put(grid, keep, slice(top, bottom + 1), slice(side, side + 1), RED)
    # Distractors: ledges (some with fire on top), fire pools on the ground, full-width bands.
    for _ in range(int(rng.integers(0, 2 + h * w // 80))):
        y = int(rng.integers(2, ground))
        x0 = int(rng.integers(0, w))
        x1 = x0 + int(rng.integers(1, max(2, w // 2)))
        if rng.random() < 0.3:
            x1 = x0 + 1
            _put(
                grid, keep, slice(max(0, y - int(rng.integers(1, 5))), y + 1), slice(x0, x1), STATIC
            )
        else:
            _put(grid, keep, slice(y, y + int(rng.integers(1, 3))), slice(x0, x1), STATIC)
            if rng.random() < 0.4:
                _put(grid, keep, slice(max(0, y - int(rng.integers(1, 4))), y), slice(x0, x1), RED)
    for _ in range(int(rng.integers(0, 2 + h * w // 150))):
        tall = int(rng.integers(1, min(7, ground)))
        if rng.random() < 0.2:
            x0, x1 = 0, w
        else:
            x0 = int(rng.integers(0, w))
            x1 = x0 + int(rng.integers(1, max(2, w // 2)))
        y = ground if rng.random() < 0.7 else int(rng.integers(tall + 1, ground + 1))
        _put(grid, keep, slice(max(0, y - tall), y), slice(x0, x1), RED)

    # The advance token: boxed in, in the ground or a ledge, in the air, or in the top row.
    mode = rng.random()
    spot: tuple[int, int] | None = None
    if mode < 0.2 and ground >= 6:
        by, bx = int(rng.integers(1, ground - 2)), int(rng.integers(1, w - 1))
        if not keep[by - 1 : by + 2, bx - 1 : bx + 2].any():
            grid[by - 1 : by + 2, bx - 1 : bx + 2] = STATIC
            spot = by, bx
    if spot is None:
        if mode < 0.65:
            pool = grid == STATIC
        elif mode < 0.9:
            pool = grid == EMPTY
        else:
            pool = np.zeros((h, w), dtype=bool)
            pool[0] = True
        cells = np.argwhere(pool & ~keep)
        if len(cells) == 0:
            return None
        spot = cells[int(rng.integers(len(cells)))]
    grid[spot[0], spot[1]] = ADVANCE

    # The faller starts at or above the first row, going up from the landing, free of side fire.
    free = land
    while free >= 0 and RED in (grid[free, c - 1], grid[free, c + 1]):
        free -= 1
    if free < 1:
        return None
    start = int(rng.integers(0, free)) if rng.random() < 0.9 else free
    grid[start, c] = FALLING
    if start >= 2 and rng.random() < 0.15:
        # A ceiling right above the faller (as in canonical layout 8).
        ceiling = grid[start - 1, int(rng.integers(0, c + 1)) : int(rng.integers(c, w)) + 1]
        ceiling[ceiling == EMPTY] = STATIC
    return grid


# --------------------------------------------------------------------------- the game
class StopTheFall(Game):
    """StopTheFall: one faller, fire, static floors and ledges, one advance token."""

    name = "StopTheFall"
    tokens = _TOKENS
    symbols: ClassVar[dict[str, str]] = {
        "empty": ".",
        "falling_token": "F",
        "red_token": "R",
        "static_token": "#",
        "advance_token": "A",
        "drawn_token": "D",
    }
    styles: ClassVar[dict[str, sprites.Sprite]] = {
        "empty": sprites.EMPTY,
        "falling_token": sprites.BALL,
        "red_token": sprites.FIRE,
        "static_token": sprites.STONE,
        "advance_token": sprites.GO,
        "drawn_token": sprites.BLOCK,
    }
    border_matters = True
    symmetries = (mirror_lr(),)
    rules = (
        "Clicking an empty cell places a block (drawn_token) that stays in the air for now. "
        "Clicking the advance token turns it into a static token and then everything falls: "
        "the falling token and the blocks drop through empty cells until they rest on "
        "something. You win once no advance token is left and the falling token has no fire "
        "(red_token) directly above, below, left or right of it; if it lands next to fire, the "
        "game is lost for good. Clicking anything else does nothing."
    )
    required_pieces: ClassVar[dict[str, tuple[int, int | None]]] = {
        "falling_token": (1, 1),
        "advance_token": (0, 1),
    }

    def step_codes(self, codes: CodeGrid, action: Action) -> tuple[CodeGrid, float, bool]:
        h, w = codes.shape
        buf = bytearray(codes.tobytes())
        _click(buf, action[0] * w + action[1], h, w)
        won = _won(buf, h, w)
        out: CodeGrid = np.ndarray((h, w), _INT8, buf)
        return out, 1.0 if won else 0.0, won

    def is_dead_end_codes(self, codes: CodeGrid) -> bool:
        """Lost for good: the advance token is used up and the faller did not land safely.

        Without an advance token nothing falls again, so no click can change the reward.
        """
        return not (codes == ADVANCE).any() and not _won(bytearray(codes.tobytes()), *codes.shape)

    def expert_codes(self, codes: CodeGrid) -> Action:
        h, w = codes.shape
        i = _expert_buf(codes.tobytes(), h, w)
        return i // w, i % w

    def canonical_codes(self) -> list[CodeGrid]:
        return [g.copy() for g in _canonical()]

    def draw_codes(self, rng: np.random.Generator) -> CodeGrid | None:
        """A new layout (H 8..40, W 5..24), solvable by construction (and checked by a rollout)."""
        return _draw_layout(rng)

    MIN_GENERATED_SIDE: ClassVar[int] = 8

    def draw_sized_codes(self, rng: np.random.Generator, sides: tuple[int, int]) -> CodeGrid | None:
        """The same recipe with the height in ``sides`` and the width scaled with it."""
        return _draw_layout(rng, sides)

    def solves_codes(self, codes: CodeGrid, horizon: int | None = None) -> bool:
        return _solves(codes, self.horizon if horizon is None else horizon)
