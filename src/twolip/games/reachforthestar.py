"""ReachForTheStar: build a staircase of blocks and climb it to reach a floating star.

Clicking an empty cell drops a block (``drawn``); the two arrow cells move the agent sideways,
climbing onto a block when the cell above it is free. After such a click the agent and the
blocks fall through ``empty`` cells only; the star floats and holds up whatever lands on it.

Every move ends with gravity, so every valid state has settled (:meth:`check_pieces` refuses
one that has not). A click then changes at most two columns, and the hot loop updates only
those cells, on a ``bytearray`` copy of the grid where scalar reads and writes are cheap.
"""

from __future__ import annotations

from functools import cache
from typing import ClassVar

import numpy as np

from twolip.errors import ExpertError, UnsupportedStateError
from twolip.games import sprites
from twolip.games.base import Game
from twolip.games.gravity import Gravity
from twolip.games.grids import Action, CodeGrid
from twolip.games.symmetry import mirror_lr

EMPTY, AGENT, DRAWN, STAR, LEFT, RIGHT = range(6)
_TOKENS = ("empty", "agent", "drawn", "star", "left_arrow", "right_arrow")
_BYTE = [bytes([i]) for i in range(6)]
_INT8 = np.dtype(np.int8)
GRAVITY = Gravity(len(_TOKENS), (AGENT, DRAWN))
_NUM_CANONICAL = 20
_HORIZON = 200


# --------------------------------------------------------------------------- dynamics
def _move_agent(buf: bytearray, dx: int, h: int, w: int) -> None:
    """One arrow press (dx = -1 or +1): step, climb or stay, then let both columns fall."""
    p = buf.find(_BYTE[AGENT])
    if p < 0:
        raise UnsupportedStateError(
            "ReachForTheStar: an arrow was clicked but there is no 'agent' to move "
            "(the original crashes here)"
        )
    r, c = divmod(p, w)
    if not 0 <= c + dx < w:
        return
    side = buf[p + dx]
    if side in (EMPTY, STAR):
        q = p + dx
    elif side == DRAWN:
        # The original reads row r-1 without a bounds check: at r = 0 it reads the bottom row.
        # That is floor in every real layout, so the climb is blocked; on a board without a
        # floor the agent would land in the bottom row, and so it does here.
        q = ((r - 1) % h) * w + c + dx
        if buf[q] != EMPTY and buf[q] != STAR:
            return
    else:
        return
    buf[p] = EMPTY
    buf[q] = AGENT
    if p >= w and buf[p - w] in GRAVITY.movable:
        GRAVITY.drop_stack(buf, p - w, w)
    GRAVITY.drop_stack(buf, q, w)


def _click(buf: bytearray, i: int, h: int, w: int) -> None:
    """Apply a click at flat index ``i``, in place (gravity included)."""
    tok = buf[i]
    if tok == EMPTY:
        buf[i] = DRAWN
        GRAVITY.drop_stack(buf, i, w)
    elif tok == LEFT:
        _move_agent(buf, -1, h, w)
    elif tok == RIGHT:
        _move_agent(buf, 1, h, w)


def _find(buf: bytes | bytearray, code: int) -> int:
    p = buf.find(_BYTE[code])
    if p < 0:
        raise ExpertError(
            f"star expert (ReachForTheStar, ReachTheCorner): there is no {_TOKENS[code]!r} on "
            "the board "
            "(the original expert crashes here)"
        )
    return p


def _expert_buf(buf: bytes | bytearray, h: int, w: int) -> int:
    """The expert's click as a flat index (RULES.md, "Expert policies")."""
    agent_r, agent_c = divmod(_find(buf, AGENT), w)
    star_r, star_c = divmod(_find(buf, STAR), w)
    right = _find(buf, RIGHT)
    left = _find(buf, LEFT)
    height = agent_r - star_r
    # Climb from the agent's side: back off until the staircase fits, build it one diagonal
    # cell at a time (each click drops one block into that column), then walk up it.
    toward, away, step = (right, left, -1) if agent_c <= star_c else (left, right, 1)
    if abs(agent_c - star_c) < height:
        return away
    sr, sc = star_r + 1, star_c
    while (sc > agent_c if step < 0 else sc < agent_c) and sr < h - 2:
        if buf[sr * w + sc] != DRAWN:
            return sr * w + sc
        sr += 1
        sc += step
    return toward


def _solves(codes: CodeGrid, horizon: int = _HORIZON) -> bool:
    """Whether the expert reaches the star within ``horizon`` steps (errors count as no)."""
    h, w = codes.shape
    buf = bytearray(codes.tobytes())
    star = _BYTE[STAR]
    try:
        for _ in range(horizon):
            _click(buf, _expert_buf(buf, h, w), h, w)
            if buf.find(star) < 0:
                return True
    except (ExpertError, UnsupportedStateError):
        return False
    return False


# --------------------------------------------------------------------------- layouts
def build_layout(
    h: int, w: int, star: tuple[int, int], agent: tuple[int, int], flip: bool
) -> CodeGrid:
    """The original's recipe: star and agent, an optional mirror, then floor rows and arrows.

    The floor (the bottom two rows, all ``drawn``) and the arrows are laid after the mirror,
    so the arrows always sit at the bottom right, left arrow first.
    """
    grid = np.zeros((h, w), dtype=np.int8)
    grid[star] = STAR
    grid[agent] = AGENT
    if flip:
        grid = np.ascontiguousarray(grid[:, ::-1])
    grid[-2:, :] = DRAWN
    grid[-1, -1] = RIGHT
    grid[-1, -2] = LEFT
    return grid


@cache
def _canonical() -> tuple[CodeGrid, ...]:
    """The 20 originals, regenerated from ``RandomState(0)`` with the original's draws."""
    rs = np.random.RandomState(0)
    grids = []
    for _ in range(_NUM_CANONICAL):
        sh = rs.randint(2, 11)  # stair height; the star is sh-1 rows above the agent
        dfr, dft, ads, adl = (rs.randint(0, 5) for _ in range(4))
        h, w = 2 + sh + dft, dfr + 2 * sh + ads + adl
        grid = build_layout(h, w, (dft, adl + ads + sh), (h - 3, adl), rs.uniform() > 0.5)
        grid.setflags(write=False)
        grids.append(grid)
    return tuple(grids)


def _draw_layout(rng: np.random.Generator, sides: tuple[int, int] | None = None) -> CodeGrid:
    """The original recipe with wider ranges: stairs up to 12 high, H <= 20, W <= 40.

    A quarter of the layouts start the agent too close to the star, so the expert first has to
    back off (the original's layouts never need that). With ``sides`` the width (the longer
    side) is uniform in that range: the stairs keep their height (the expert builds them one
    block at a time within the 200-step horizon) and the room around them grows, as does the
    space above (up to 12 rows).
    """
    if sides is None:
        sh = int(rng.integers(2, 13))
        dfr, dft = (int(x) for x in rng.integers(0, 7, size=2))
        ads, adl = (int(x) for x in rng.integers(0, 6, size=2))
    else:
        w = int(rng.integers(max(sides[0], 4), sides[1] + 1))
        sh = int(rng.integers(2, min(12, w // 2) + 1))
        dft = int(rng.integers(0, 13))
        cuts = np.sort(rng.integers(0, w - 2 * sh + 1, size=2))
        dfr, ads, adl = int(cuts[0]), int(cuts[1] - cuts[0]), int(w - 2 * sh - cuts[1])
    h, w = 2 + sh + dft, dfr + 2 * sh + ads + adl
    star_c = adl + ads + sh
    agent_c = adl
    if rng.random() < 0.25:
        agent_c += int(rng.integers(1, ads + sh + 1))
    return build_layout(h, w, (dft, star_c), (h - 3, agent_c), bool(rng.random() < 0.5))


# --------------------------------------------------------------------------- the game
class ReachForTheStar(Game):
    """ReachForTheStar: one agent, one star, blocks that fall, two arrow cells."""

    name = "ReachForTheStar"
    tokens = _TOKENS
    symbols: ClassVar[dict[str, str]] = {
        "empty": ".",
        "agent": "a",
        "drawn": "D",
        "star": "*",
        "left_arrow": "<",
        "right_arrow": ">",
    }
    styles: ClassVar[dict[str, sprites.Sprite]] = {
        "empty": sprites.EMPTY,
        "agent": sprites.PERSON,
        "drawn": sprites.BLOCK,
        "star": sprites.STAR,
        "left_arrow": sprites.ARROW_LEFT,
        "right_arrow": sprites.ARROW_RIGHT,
    }
    border_matters = True
    symmetries = (mirror_lr({"left_arrow": "right_arrow"}),)
    dsl_values: ClassVar[tuple[str, ...] | None] = (
        "empty",
        "agent",
        "star",
        "drawn",
        "left_arrow",
        "right_arrow",
    )
    rules = (
        "Clicking an empty cell drops a block (drawn) that falls until it lands on something. "
        "Clicking the left or right arrow moves the agent one cell that way if that cell is "
        "empty or holds the star; if it holds a block whose cell above is empty (or the star), "
        "the agent climbs onto the block instead, even with a block resting on its head. After "
        "these clicks the agent and blocks fall through empty cells; the star floats and holds "
        "up whatever lands on it. Clicking anything else does nothing. You win when the agent "
        "moves into the star's cell."
    )
    required_pieces: ClassVar[dict[str, tuple[int, int | None]]] = {
        "agent": (1, 1),
        "star": (0, 1),
        "left_arrow": (1, None),
        "right_arrow": (1, None),
    }

    def check_pieces(self, codes: CodeGrid) -> list[str]:
        """Piece counts, and settled gravity: every move ends with it, so a valid state has it."""
        problems = super().check_pieces(codes)
        floating = np.argwhere(GRAVITY.unsettled(codes))
        if len(floating):
            cells = ", ".join(
                f"{self.tokens[codes[r, c]]} at {(int(r), int(c))}" for r, c in floating[:3]
            )
            problems.append(
                f"{len(floating)} token(s) float above an empty cell ({cells}); agent and "
                "blocks always rest on something, because every move ends with gravity"
            )
        return problems

    def step_codes(self, codes: CodeGrid, action: Action) -> tuple[CodeGrid, float, bool]:
        """One click; assumes a settled grid (see :meth:`check_pieces`)."""
        h, w = codes.shape
        buf = bytearray(codes.tobytes())
        _click(buf, action[0] * w + action[1], h, w)
        done = buf.find(_BYTE[STAR]) < 0
        out: CodeGrid = np.ndarray((h, w), _INT8, buf)
        return out, 1.0 if done else 0.0, done

    def expert_codes(self, codes: CodeGrid) -> Action:
        h, w = codes.shape
        i = _expert_buf(codes.tobytes(), h, w)
        return i // w, i % w

    def canonical_codes(self) -> list[CodeGrid]:
        return [g.copy() for g in _canonical()]

    def draw_codes(self, rng: np.random.Generator) -> CodeGrid | None:
        """A staircase layout beyond the original ranges."""
        return self._draw(rng)

    MIN_GENERATED_SIDE: ClassVar[int] = 4

    def draw_sized_codes(self, rng: np.random.Generator, sides: tuple[int, int]) -> CodeGrid | None:
        """A staircase layout whose width lies in ``sides`` (see ``_draw_layout``)."""
        return self._draw_sized(rng, sides)

    def solves_codes(self, codes: CodeGrid, horizon: int | None = None) -> bool:
        return _solves(codes, self.horizon if horizon is None else horizon)

    def _draw(self, rng: np.random.Generator) -> CodeGrid:
        return _draw_layout(rng)

    def _draw_sized(self, rng: np.random.Generator, sides: tuple[int, int]) -> CodeGrid | None:
        return _draw_layout(rng, sides)
