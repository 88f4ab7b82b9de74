"""Chase: catch a rabbit that runs away, by walling it into a corner.

The agent moves with the four arrow cells (buried in the walls) and draws permanent blocks by
clicking empty cells. Every click, even a wasted one, hands the turn to the rabbit (``target``),
which steps to the first neighbour, in the order right, left, up, down, that takes it strictly
farther from the agent, or otherwise "clicks" (0, 0).

The hot loop works on a ``bytearray`` copy of the ``int8`` grid: ``bytearray.find`` locates a
piece with ``memchr``, and scalar reads and writes on a bytearray are much cheaper than on numpy
arrays. Only the cells a click touches are read or written.
"""

from __future__ import annotations

from functools import cache
from typing import ClassVar

import numpy as np

from twolip.errors import ExpertError, UnsupportedStateError
from twolip.games import sprites
from twolip.games.base import Game
from twolip.games.grids import MAX_SIDE, Action, CodeGrid
from twolip.games.layout_files import read_layouts
from twolip.games.symmetry import mirror_lr

EMPTY, TARGET, AGENT, DRAWN, WALL, LEFT, RIGHT, UP, DOWN = range(9)
_TOKENS = (
    "empty",
    "target",
    "agent",
    "drawn",
    "wall",
    "left_arrow",
    "right_arrow",
    "up_arrow",
    "down_arrow",
)
_BYTE = [bytes([i]) for i in range(9)]
_TARGET_BYTE, _AGENT_BYTE = _BYTE[TARGET], _BYTE[AGENT]
_I8 = np.dtype(np.int8)
_ARROW_DELTA = {LEFT: (0, -1), RIGHT: (0, 1), UP: (-1, 0), DOWN: (1, 0)}
_HORIZON = 200


# --------------------------------------------------------------------------- dynamics
def _move(buf: bytearray, mover: int, arrow: int, h: int, w: int) -> None:
    """Move the first ``mover`` one cell in ``arrow``'s direction if that cell is free."""
    p = buf.find(_BYTE[mover])
    if p < 0:
        raise UnsupportedStateError(
            f"Chase: an arrow was clicked but there is no {_TOKENS[mover]!r} to move "
            "(the original crashes here)"
        )
    dr, dc = _ARROW_DELTA[arrow]
    r, c = divmod(p, w)
    nr, nc = r + dr, c + dc
    if not (0 <= nr < h and 0 <= nc < w):
        raise UnsupportedStateError(
            f"Chase: moving the {_TOKENS[mover]} at {(r, c)} by {(dr, dc)} leaves the board "
            "(the original has no bounds check and would wrap); wall the play area in"
        )
    n = nr * w + nc
    if buf[n] == EMPTY or buf[n] == TARGET:
        buf[p] = EMPTY
        buf[n] = mover


def _step_buf(buf: bytearray, i: int, h: int, w: int) -> bool:
    """Agent click at flat index ``i`` plus the rabbit's reply, in place; returns done."""
    tok = buf[i]
    if tok == EMPTY:
        buf[i] = DRAWN
    elif tok >= LEFT:
        _move(buf, AGENT, tok, h, w)
    t = buf.find(_TARGET_BYTE)
    if t < 0:
        return True
    a = buf.find(_AGENT_BYTE)
    if a < 0:
        raise UnsupportedStateError("Chase: no 'agent' on the board (the original crashes here)")
    tr, tc = divmod(t, w)
    if tr == 0 or tc == 0 or tr == h - 1 or tc == w - 1:
        raise UnsupportedStateError(
            f"Chase: the rabbit at {(tr, tc)} is on the edge of the board, where the original "
            "reads off the board (no bounds check); wall the play area in"
        )
    ar, ac = divmod(a, w)
    # A step increases the Manhattan distance iff it goes away from the agent along its axis
    # (or leaves the agent's row/column): right iff tc >= ac, left iff tc <= ac, and so on.
    if tc >= ac and buf[t + 1] <= TARGET:  # empty or target
        arrow, n = RIGHT, t + 1
    elif tc <= ac and buf[t - 1] <= TARGET:
        arrow, n = LEFT, t - 1
    elif tr <= ar and buf[t - w] <= TARGET:
        arrow, n = UP, t - w
    elif tr >= ar and buf[t + w] <= TARGET:
        arrow, n = DOWN, t + w
    else:
        # No good move: the rabbit clicks (0, 0), a wall in every canonical layout.
        tok = buf[0]
        if tok == EMPTY:
            buf[0] = DRAWN
        elif tok >= LEFT:
            _move(buf, TARGET, tok, h, w)
        return False
    if buf.find(_BYTE[arrow]) < 0:
        raise UnsupportedStateError(
            f"Chase: the rabbit wants to press {_TOKENS[arrow]!r} but there is none "
            "(the original crashes here)"
        )
    buf[t] = EMPTY
    buf[n] = TARGET
    return False  # the rabbit never removes itself


def _arrow_at(buf: bytes | bytearray, arrow: int) -> int:
    p = buf.find(_BYTE[arrow])
    if p < 0:
        raise ExpertError(f"Chase expert: there is no {_TOKENS[arrow]!r} to press")
    return p


def _expert_buf(buf: bytes | bytearray, h: int, w: int) -> int:
    """The expert's click as a flat index (see RULES.md: corners by walls only, TL TR BL BR)."""
    t = buf.find(_TARGET_BYTE)
    if t < 0:
        raise ExpertError("Chase expert: there is no 'target' left; the game is over")
    a = buf.find(_AGENT_BYTE)
    if a < 0:
        raise ExpertError("Chase expert: there is no 'agent' on the board")
    tr, tc = divmod(t, w)
    if tr == 0 or tc == 0 or tr == h - 1 or tc == w - 1:
        raise ExpertError(
            f"Chase expert: the rabbit at {(tr, tc)} is on the edge of the board, where the "
            "original reads off the board"
        )
    up, down = buf[t - w] == WALL, buf[t + w] == WALL
    left, right = buf[t - 1] == WALL, buf[t + 1] == WALL
    if up and left:
        draw, side, fallback = t + 1, -1, UP
    elif up and right:
        draw, side, fallback = t - 1, 1, UP
    elif down and left:
        draw, side, fallback = t + 1, -1, DOWN
    elif down and right:
        draw, side, fallback = t - 1, 1, DOWN
    else:
        return 0
    if buf[draw] == EMPTY:
        return draw
    ac = a % w + side
    if not 0 <= ac < w:
        raise ExpertError("Chase expert: the agent is on the edge of the board")
    if buf[a + side] == EMPTY:
        return _arrow_at(buf, LEFT if side < 0 else RIGHT)
    return _arrow_at(buf, fallback)


def _solves(codes: CodeGrid, horizon: int = _HORIZON) -> bool:
    """Whether the expert catches the rabbit within ``horizon`` steps (errors count as no)."""
    h, w = codes.shape
    buf = bytearray(codes.tobytes())
    try:
        for _ in range(horizon):
            if _step_buf(buf, _expert_buf(buf, h, w), h, w):
                return True
    except (ExpertError, UnsupportedStateError):
        return False
    return False


# --------------------------------------------------------------------------- layouts
@cache
def _canonical() -> tuple[CodeGrid, ...]:
    """The 20 hand-made layouts of the original, from layouts/chase.txt."""
    return read_layouts("chase.txt", {Chase.symbols[t]: i for i, t in enumerate(_TOKENS)})


def _flood(grid: CodeGrid, start: tuple[int, int]) -> list[tuple[int, int]]:
    """Cells reachable from ``start`` through non-wall cells (4-neighbourhood)."""
    h, w = grid.shape
    seen = {start}
    todo = [start]
    while todo:
        r, c = todo.pop()
        for nr, nc in ((r + 1, c), (r - 1, c), (r, c + 1), (r, c - 1)):
            if 0 <= nr < h and 0 <= nc < w and (nr, nc) not in seen and grid[nr, nc] == EMPTY:
                seen.add((nr, nc))
                todo.append((nr, nc))
    return sorted(seen)


def _buried(grid: CodeGrid) -> np.ndarray:
    """Mask of wall cells none of whose 4 neighbours is open; (0, 0) is excluded."""
    wall = grid == WALL
    padded = np.pad(wall, 1, constant_values=True)
    mask = wall & padded[:-2, 1:-1] & padded[2:, 1:-1] & padded[1:-1, :-2] & padded[1:-1, 2:]
    mask[0, 0] = False
    return mask


def _place_arrows(grid: CodeGrid, rng: np.random.Generator) -> bool:
    """Put the four arrows on buried wall cells, in a run or scattered; False if no room."""
    mask = _buried(grid)
    arrows = rng.permutation([LEFT, RIGHT, UP, DOWN])
    if rng.random() < 0.5:
        runs = []
        h, w = grid.shape
        for r, c in np.argwhere(mask):
            if c + 4 <= w and mask[r, c : c + 4].all():
                runs.append([(r, c + k) for k in range(4)])
            if r + 4 <= h and mask[r : r + 4, c].all():
                runs.append([(r + k, c) for k in range(4)])
        if runs:
            for (r, c), arrow in zip(runs[rng.integers(len(runs))], arrows, strict=True):
                grid[r, c] = arrow
            return True
    cells = np.argwhere(mask)
    if len(cells) < 4:
        return False
    for (r, c), arrow in zip(cells[rng.choice(len(cells), 4, replace=False)], arrows, strict=True):
        grid[r, c] = arrow
    return True


def _draw_layout(rng: np.random.Generator, sides: tuple[int, int] | None = None) -> CodeGrid | None:
    """One random walled layout (not yet checked against the expert), or None.

    With ``sides`` the board's longer side is uniform in that range: the room takes what the
    decoy rings and the wall margins leave, and the room's other side is uniform in 2..that.
    """
    if sides is None:
        if rng.random() < 0.6:
            ih, iw = int(rng.integers(3, 16)), int(rng.integers(3, 16))
        else:
            ih, iw = int(rng.integers(2, 31)), int(rng.integers(2, 31))
    rings = int(rng.choice(3, p=[0.75, 0.15, 0.1]))
    top, bottom, left, right = (int(m) for m in rng.integers(1, 4, size=4))
    if sides is not None:
        long = int(rng.integers(sides[0], sides[1] + 1))
        if rng.random() < 0.5:
            ih = long - 4 * rings - top - bottom
            iw = int(rng.integers(2, max(2, long - 4 * rings - left - right) + 1))
        else:
            iw = long - 4 * rings - left - right
            ih = int(rng.integers(2, max(2, long - 4 * rings - top - bottom) + 1))
        if min(ih, iw) < 2:
            return None
    h = ih + 2 * 2 * rings + top + bottom
    w = iw + 2 * 2 * rings + left + right
    if max(h, w) > MAX_SIDE:
        return None
    grid = np.full((h, w), WALL, dtype=np.int8)
    r0, c0 = top, left
    # Decoy corridors around the room, unreachable from it (as in canonical layouts 0, 4, 16).
    for k in range(rings):
        rr, cc = r0 + 2 * k, c0 + 2 * k
        hh, ww = ih + 4 * (rings - k), iw + 4 * (rings - k)
        grid[rr : rr + hh, cc : cc + ww] = EMPTY
        grid[rr + 1 : rr + hh - 1, cc + 1 : cc + ww - 1] = WALL
    r0, c0 = r0 + 2 * rings, c0 + 2 * rings
    grid[r0 : r0 + ih, c0 : c0 + iw] = EMPTY
    room = grid[r0 : r0 + ih, c0 : c0 + iw]
    if rng.random() < 0.25 and ih >= 4 and iw >= 4:
        nh, nw = int(rng.integers(1, ih // 2 + 1)), int(rng.integers(1, iw // 2 + 1))
        rs = slice(0, nh) if rng.random() < 0.5 else slice(ih - nh, ih)
        cs = slice(0, nw) if rng.random() < 0.5 else slice(iw - nw, iw)
        room[rs, cs] = WALL
    if rng.random() < 0.4:
        for _ in range(int(rng.integers(1, max(2, ih * iw // 15)))):
            r, c = int(rng.integers(ih)), int(rng.integers(iw))
            length = int(rng.integers(1, 5))
            if rng.random() < 0.5:
                room[r, c : c + length] = WALL
            else:
                room[r : r + length, c] = WALL
    if rng.random() < 0.2:
        for _ in range(int(rng.integers(1, 4))):
            r, c = int(rng.integers(ih)), int(rng.integers(iw))
            if room[r, c] == EMPTY:
                room[r, c] = DRAWN
    if rng.random() < 0.3:
        # Sealed pockets inside the walls (as in canonical layouts 10, 13, 14).
        for _ in range(int(rng.integers(1, 4))):
            r, c = int(rng.integers(1, h - 1)), int(rng.integers(1, w - 1))
            if grid[r - 1 : r + 2, c - 1 : c + 2].min() == WALL:
                grid[r, c] = EMPTY
    open_cells = np.argwhere(room == EMPTY)
    if len(open_cells) < 2:
        return None
    ar, ac = (int(x) for x in open_cells[rng.integers(len(open_cells))])
    reach = [p for p in _flood(grid, (r0 + ar, c0 + ac)) if p != (r0 + ar, c0 + ac)]
    if not reach:
        return None
    tr, tc = reach[int(rng.integers(len(reach)))]
    grid[r0 + ar, c0 + ac] = AGENT
    grid[tr, tc] = TARGET
    if not _place_arrows(grid, rng):
        grid = np.concatenate([grid, np.full((1, w), WALL, dtype=np.int8)])
        if h + 1 > MAX_SIDE or not _place_arrows(grid, rng):
            return None
    return grid


# --------------------------------------------------------------------------- the game
class Chase(Game):
    """Chase (versus computer): the rabbit replies to every agent click."""

    name = "Chase"
    tokens = _TOKENS
    symbols: ClassVar[dict[str, str]] = {
        "empty": ".",
        "target": "T",
        "agent": "a",
        "drawn": "D",
        "wall": "#",
        "left_arrow": "<",
        "right_arrow": ">",
        "up_arrow": "^",
        "down_arrow": "v",
    }
    styles: ClassVar[dict[str, sprites.Sprite]] = {
        "empty": sprites.EMPTY,
        "target": sprites.RABBIT,
        "agent": sprites.PERSON,
        "drawn": sprites.BLOCK,
        "wall": sprites.BUSH,
        "left_arrow": sprites.ARROW_LEFT,
        "right_arrow": sprites.ARROW_RIGHT,
        "up_arrow": sprites.ARROW_UP,
        "down_arrow": sprites.ARROW_DOWN,
    }
    border_matters = True
    symmetries = (mirror_lr({"left_arrow": "right_arrow"}),)
    dsl_values: ClassVar[tuple[str, ...] | None] = (
        "empty",
        "target",
        "agent",
        "wall",
        "drawn",
        "left_arrow",
        "right_arrow",
        "up_arrow",
        "down_arrow",
    )
    versus_computer = True
    rules = (
        "You are the agent and must catch the rabbit (target). Clicking an arrow cell moves the "
        "agent one cell that way if that cell is empty or holds the rabbit (which catches it); "
        "clicking an empty cell draws a permanent block there. After every click, useful or not, "
        "the rabbit steps to the first neighbouring empty cell, trying right, left, up, down, "
        "that takes it strictly farther (Manhattan distance) from the agent; with no such step it "
        "clicks cell (0, 0). You win when no rabbit is left."
    )
    required_pieces: ClassVar[dict[str, tuple[int, int | None]]] = {
        "agent": (1, 1),
        "target": (0, 1),
        "left_arrow": (1, 1),
        "right_arrow": (1, 1),
        "up_arrow": (1, 1),
        "down_arrow": (1, 1),
    }

    def step_codes(self, codes: CodeGrid, action: Action) -> tuple[CodeGrid, float, bool]:
        """Agent click, then the rabbit's reply unless it was caught."""
        h, w = codes.shape
        buf = bytearray(codes.tobytes())
        done = _step_buf(buf, action[0] * w + action[1], h, w)
        out: CodeGrid = np.ndarray((h, w), _I8, buf)
        return out, 1.0 if done else 0.0, done

    def expert_codes(self, codes: CodeGrid) -> Action:
        h, w = codes.shape
        i = _expert_buf(codes.tobytes(), h, w)
        return i // w, i % w

    def canonical_codes(self) -> list[CodeGrid]:
        return [g.copy() for g in _canonical()]

    def draw_codes(self, rng: np.random.Generator) -> CodeGrid | None:
        """A random walled room; :meth:`generate_codes` keeps it only if the expert wins."""
        return _draw_layout(rng)

    MIN_GENERATED_SIDE: ClassVar[int] = 4

    def draw_sized_codes(self, rng: np.random.Generator, sides: tuple[int, int]) -> CodeGrid | None:
        """A random walled room whose board's longer side lies in ``sides``."""
        return _draw_layout(rng, sides)

    def solves_codes(self, codes: CodeGrid, horizon: int | None = None) -> bool:
        return _solves(codes, self.horizon if horizon is None else horizon)
