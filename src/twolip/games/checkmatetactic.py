"""CheckmateTactic: white king and queen against a lone black king; mate in one.

A move takes two clicks: select one of your pieces (it turns into its ``highlighted_*`` form and
the selection sticks), then click one of its legal destinations. The queen's line of attack
passes through the black king (x-ray). After a white move the built-in black king selects
itself and steps to its first legal square in the original's direction order; when it has none
(stalemate) its turn is silently skipped and white moves again.

The board holds three pieces, so the hot loop works on a sparse ``{(row, col): code}`` dict and
asks "is this square attacked?" only for the few squares a king could step to, instead of
building whole attack masks as the original does. Only the cells that changed are written back.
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

EMPTY, BK, WK, WQ, HWQ, HWK, HBK = range(7)
_TOKENS = (
    "empty",
    "black_king",
    "white_king",
    "white_queen",
    "highlighted_white_queen",
    "highlighted_white_king",
    "highlighted_black_king",
)
_WHITE = frozenset({WK, WQ, HWQ, HWK})
_BLACK = frozenset({BK, HBK})
_KINGS = frozenset({BK, WK, HWK, HBK})
_HIGHLIGHTED = frozenset({HWQ, HWK, HBK})
_HIGHLIGHT = {WQ: HWQ, WK: HWK, BK: HBK}
_UNHIGHLIGHT = {v: k for k, v in _HIGHLIGHT.items()}
_DIRECTIONS = ((-1, -1), (-1, 0), (-1, 1), (0, -1), (0, 1), (1, -1), (1, 0), (1, 1))
"""The original's order for both pieces; the black king takes the first legal one."""

_NUM_CANONICAL = 20
_MIN_GEN_SIDE = 5
_MAX_GEN_SIDE = 25
_HORIZON = 200
_MAX_OPPONENT_CLICKS = 100

Square = tuple[int, int]
Pieces = dict[Square, int]


# --------------------------------------------------------------------------- board queries
_OWN = {code: (_WHITE if code in _WHITE else _BLACK) for code in range(1, 7)}
_ENEMY = {code: (_BLACK if code in _WHITE else _WHITE) for code in range(1, 7)}


def _first(pieces: Pieces, code: int) -> Square | None:
    """The first square in row-major order holding ``code`` (like ``argwhere(...)[0]``)."""
    best = None
    for sq, c in pieces.items():
        if c == code and (best is None or sq < best):
            best = sq
    return best


def _ray_clear(sr: int, sc: int, dr: int, dc: int, side: frozenset[int], pieces: Pieces) -> bool:
    """Whether a queen of ``side`` on (sr, sc) sees the square (dr, dc) away along a line.

    (dr, dc) must be a nonzero offset along one of the 8 lines. The ray stops before a piece of
    its own side, passes through an enemy king (x-ray) and stops on any other enemy piece, so
    only pieces strictly between the two squares matter; with three pieces on the board,
    testing each piece is cheaper than walking the ray.
    """
    ur = (dr > 0) - (dr < 0)
    uc = (dc > 0) - (dc < 0)
    n = dr * ur if ur else dc * uc
    for (pr, pc), code in pieces.items():
        if code in _KINGS and code not in side:
            continue
        qr = pr - sr
        qc = pc - sc
        t = qr * ur if ur else qc * uc
        if 0 < t < n and qr == t * ur and qc == t * uc:
            return False
    return True


def _attacked(sq: Square, side: frozenset[int], pieces: Pieces, captured: bool = False) -> bool:
    """Whether ``side`` attacks ``sq``: a piece's own square, a king's neighbours, queen moves.

    ``captured`` asks the question with the piece on ``sq`` taken off the board, as the
    original does before letting a king capture (that piece never blocks a ray to ``sq``).
    """
    tr, tc = sq
    for (pr, pc), code in pieces.items():
        if code not in side:
            continue
        dr = tr - pr
        dc = tc - pc
        if dr == 0 and dc == 0:
            if captured:
                continue
            return True
        if code in _KINGS:
            if -1 <= dr <= 1 and -1 <= dc <= 1:
                return True
        elif (dr == 0 or dc == 0 or dr == dc or dr == -dc) and _ray_clear(
            pr, pc, dr, dc, side, pieces
        ):
            return True
    return False


def _king_may_go(src: Square, dst: Square, pieces: Pieces) -> bool:
    """Whether the king on ``src`` may step to the on-board neighbour ``dst``."""
    code = pieces[src]
    target = pieces.get(dst, EMPTY)
    if target == EMPTY:
        return not _attacked(dst, _ENEMY[code], pieces)
    if target in _OWN[code]:
        return False
    return not _attacked(dst, _ENEMY[code], pieces, captured=True)


Memo = dict[tuple[object, ...], Square | None]


def _first_king_move(src: Square, pieces: Pieces, h: int, w: int, memo: Memo) -> Square | None:
    """The king's first legal move in the original's direction order, or None.

    One step asks this several times about the same position, so answers are kept in ``memo``.
    """
    key = (src, *pieces.items())
    if key in memo:
        return memo[key]
    r, c = src
    move = None
    for dr, dc in _DIRECTIONS:
        nr, nc = r + dr, c + dc
        if 0 <= nr < h and 0 <= nc < w and _king_may_go(src, (nr, nc), pieces):
            move = (nr, nc)
            break
    memo[key] = move
    return move


def _is_legal(src: Square, dst: Square, pieces: Pieces) -> bool:
    """Whether the piece on ``src`` may move to ``dst``."""
    dr, dc = dst[0] - src[0], dst[1] - src[1]
    if pieces[src] in _KINGS:
        return (
            -1 <= dr <= 1
            and -1 <= dc <= 1
            and (dr != 0 or dc != 0)
            and _king_may_go(src, dst, pieces)
        )
    if (dr == 0 and dc == 0) or not (dr == 0 or dc == 0 or dr == dc or dr == -dc):
        return False
    return pieces.get(dst, EMPTY) not in _WHITE and _ray_clear(*src, dr, dc, _WHITE, pieces)


def _checkmate(pieces: Pieces, h: int, w: int, memo: Memo) -> bool:
    """The original's ``checkmate``: only unhighlighted kings count, black first, then white."""
    for king in (BK, WK):
        pos = _first(pieces, king)
        if pos is None:
            return False
        if _first_king_move(pos, pieces, h, w, memo) is not None:
            continue
        if _attacked(pos, _ENEMY[king], pieces):
            return True
    return False


def _black_king(pieces: Pieces) -> Square:
    found = [sq for sq, code in pieces.items() if code in _BLACK]
    if not found:
        raise UnsupportedStateError(
            "CheckmateTactic: there is no black king on the board (was it captured?); the "
            "original crashes here with an IndexError. A valid state keeps the black king, and "
            "white may not capture it"
        )
    return min(found)


def _stalemate(pieces: Pieces, h: int, w: int, memo: Memo) -> bool:
    """Black, to move, has no legal move; raises when there is no black king at all."""
    return _first_king_move(_black_king(pieces), pieces, h, w, memo) is None


# --------------------------------------------------------------------------- dynamics
def _transition(pieces: Pieces, player: int, action: Square) -> int:
    """One click by ``player`` (0 white, 1 black), in place; returns the player to move."""
    selected = [sq for sq, code in pieces.items() if code in _HIGHLIGHTED]
    if selected:
        if len(selected) > 1:
            raise UnsupportedStateError(
                f"CheckmateTactic: {len(selected)} pieces are highlighted at "
                f"{sorted(selected)}; at most one piece may be selected (the original raises "
                "InvalidState)"
            )
        src = selected[0]
        if not _is_legal(src, action, pieces):
            return player
        code = pieces.pop(src)
        pieces[action] = _UNHIGHLIGHT[code]
        return 1 - player
    code = pieces.get(action, EMPTY)
    if code in (_WHITE if player == 0 else _BLACK) and code in _HIGHLIGHT:
        pieces[action] = _HIGHLIGHT[code]
    return player


def _black_reply(pieces: Pieces, h: int, w: int, memo: Memo) -> Square:
    """The built-in opponent: select the black king, then take its first legal move."""
    pos = _first(pieces, BK)
    if pos is not None:
        return pos
    pos = _first(pieces, HBK)
    move = None if pos is None else _first_king_move(pos, pieces, h, w, memo)
    if move is None:  # the stalemate test before each reply rules this out
        raise UnsupportedStateError("CheckmateTactic: the black king has no move to make")
    return move


_CODE_BYTES = tuple((code, bytes([code])) for code in range(1, 7))


def _pieces(codes: CodeGrid) -> Pieces:
    """The non-empty cells; ``bytes.find`` (memchr) beats numpy calls on these small boards."""
    w = codes.shape[1]
    buf = codes.tobytes()
    out: Pieces = {}
    for code, byte in _CODE_BYTES:
        i = buf.find(byte)
        while i >= 0:
            out[divmod(i, w)] = code
            i = buf.find(byte, i + 1)
    return out


# --------------------------------------------------------------------------- instances
def _layout(h: int, w: int, rank: int, queen: Square, k: int) -> CodeGrid:
    codes = np.zeros((h, w), dtype=np.int8)
    codes[0, rank] = BK
    codes[2, rank] = WK
    codes[queen] = WQ
    return np.ascontiguousarray(np.rot90(codes, k=k))


@cache
def _canonical() -> tuple[CodeGrid, ...]:
    """The original's 20 layouts, drawn from ``RandomState(0)`` in the original's order."""
    rng = np.random.RandomState(0)
    out = []
    for _ in range(_NUM_CANONICAL):
        h = rng.randint(5, 20)
        w = rng.randint(5, 20)
        rank = rng.randint(2, w - 2)
        direction = rng.randint(4)
        if direction == 0:
            queen = (1, rng.randint(rank + 2, w))
        elif direction == 1:
            queen = (1, rng.randint(0, rank - 1))
        elif direction == 2:
            delta = rng.randint(2, min(h, w - rank))
            queen = (1 + delta, rank + delta)
        else:
            delta = rng.randint(2, min(h, rank + 1))
            queen = (1 + delta, rank - delta)
        # delta = h - 1 would put the queen off the board (RULES.md quirk 14); not in the first 20
        codes = _layout(h, w, rank, queen, rng.randint(4))
        codes.flags.writeable = False
        out.append(codes)
    return tuple(out)


def _draw(rng: np.random.Generator, sides: tuple[int, int] | None = None) -> CodeGrid:
    """One new layout: the original's mate-in-one structure on 5..25 sides, queen on the board.

    With ``sides`` the longer side is uniform in that range and the other in 5..longer side.
    """
    if sides is None:
        h = int(rng.integers(_MIN_GEN_SIDE, _MAX_GEN_SIDE + 1))
        w = int(rng.integers(_MIN_GEN_SIDE, _MAX_GEN_SIDE + 1))
    else:
        long = int(rng.integers(max(sides[0], _MIN_GEN_SIDE), sides[1] + 1))
        short = int(rng.integers(_MIN_GEN_SIDE, long + 1))
        h, w = (long, short) if rng.random() < 0.5 else (short, long)
    rank = int(rng.integers(2, w - 2))
    direction = int(rng.integers(4))
    if direction == 0:
        queen = (1, int(rng.integers(rank + 2, w)))
    elif direction == 1:
        queen = (1, int(rng.integers(0, rank - 1)))
    elif direction == 2:
        delta = int(rng.integers(2, min(h - 2, w - 1 - rank) + 1))
        queen = (1 + delta, rank + delta)
    else:
        delta = int(rng.integers(2, min(h - 2, rank) + 1))
        queen = (1 + delta, rank - delta)
    return _layout(h, w, rank, queen, int(rng.integers(4)))


class CheckmateTactic(Game):
    """Mate a lone black king with king and queen; see the module docstring."""

    name = "CheckmateTactic"
    tokens: ClassVar[tuple[str, ...]] = _TOKENS
    symbols: ClassVar[dict[str, str]] = {
        "empty": ".",
        "black_king": "k",
        "white_king": "K",
        "white_queen": "Q",
        "highlighted_white_queen": "@",
        "highlighted_white_king": "&",
        "highlighted_black_king": "%",
    }
    styles: ClassVar[dict[str, sprites.Sprite]] = {
        "empty": sprites.EMPTY,
        "black_king": sprites.BLACK_KING,
        "white_king": sprites.WHITE_KING,
        "white_queen": sprites.WHITE_QUEEN,
        "highlighted_white_queen": sprites.highlighted(sprites.WHITE_QUEEN),
        "highlighted_white_king": sprites.highlighted(sprites.WHITE_KING),
        "highlighted_black_king": sprites.highlighted(sprites.BLACK_KING),
    }
    border_matters = True
    symmetries = (mirror_lr(),)
    dsl_values: ClassVar[tuple[str, ...] | None] = (
        "empty",
        "highlighted_white_queen",
        "black_king",
        "highlighted_white_king",
        "white_king",
        "white_queen",
    )
    rules = (
        "You play white (a king and a queen) against a lone black king moved by the computer. "
        "A move takes two clicks: click one of your pieces to select it (the selection cannot be "
        "changed), then click one of its legal destinations; any other click does nothing. The "
        "queen slides any distance in the 8 directions and its line of attack passes through "
        "the black king; a king steps to a neighbouring square that is not attacked. After your "
        "move the black king steps to its first safe square. Checkmating it wins (reward 1); "
        "stalemate does not end the game, black simply passes and you move again."
    )
    versus_computer: ClassVar[bool] = True
    required_pieces: ClassVar[dict[str, tuple[int, int | None]]] = {
        "black_king": (1, 1),
        "white_king": (1, 1),
        "white_queen": (0, 1),
    }
    """Each piece counts in its plain and its ``highlighted_*`` form together. The black king
    may take an undefended queen, so a state of the game can have none."""

    def check_pieces(self, codes: CodeGrid) -> list[str]:
        """One of each king and at most one queen (plain or highlighted), and at most one
        highlighted piece."""
        counts = np.bincount(codes.ravel(), minlength=len(self.tokens))
        problems = []
        for tok, (lo, hi) in self.required_pieces.items():
            plain = self.code[tok]
            n = int(counts[plain] + counts[_HIGHLIGHT[plain]])
            if n < lo or (hi is not None and n > hi):
                wanted = "exactly one" if lo == hi == 1 else f"at most {hi}"
                problems.append(
                    f"needs {wanted} {tok!r} (plain or highlighted together), found {n}"
                )
        n_high = int(sum(counts[c] for c in _HIGHLIGHTED))
        if n_high > 1:
            problems.append(f"allows at most 1 highlighted (selected) piece, found {n_high}")
        return problems

    def step_codes(self, codes: CodeGrid, action: Action) -> tuple[CodeGrid, float, bool]:
        """White's click; after a completed white move, black's reply (select, then move)."""
        h, w = codes.shape
        pieces = _pieces(codes)
        before = dict(pieces)
        player = _transition(pieces, 0, action)
        memo: Memo = {}
        mate = None
        clicks = 0
        while player == 1:
            if _checkmate(pieces, h, w, memo):
                mate = True
                break
            if _stalemate(pieces, h, w, memo):  # black's turn is skipped
                mate = False
                break
            player = _transition(pieces, player, _black_reply(pieces, h, w, memo))
            clicks += 1
            if clicks > _MAX_OPPONENT_CLICKS:
                raise UnsupportedStateError(
                    "CheckmateTactic: the black king's reply is stuck (the original stops in "
                    "the debugger after 100 clicks)"
                )
        if mate is None:
            mate = _checkmate(pieces, h, w, memo)
        if not mate:
            _black_king(pieces)  # the original's done test crashes without a black king
        new = codes.copy()
        if pieces != before:
            for sq in before.keys() - pieces.keys():
                new[sq] = EMPTY
            for sq, code in pieces.items():
                if before.get(sq) != code:
                    new[sq] = code
        return new, float(mate), mate

    def expert_codes(self, codes: CodeGrid) -> Action:
        """Select the queen, then put it on the square between the two kings."""
        pieces = _pieces(codes)
        queen = _first(pieces, WQ)
        if queen is not None:
            return queen
        bk = _first(pieces, BK)
        wk = _first(pieces, WK)
        if bk is None or wk is None:
            missing = "black_king" if bk is None else "white_king"
            raise ExpertError(
                f"CheckmateTactic: the expert needs an unhighlighted {missing!r} (and no "
                "unhighlighted queen); the original crashes with an IndexError here"
            )
        return (bk[0] + wk[0]) // 2, (bk[1] + wk[1]) // 2

    def canonical_codes(self) -> list[CodeGrid]:
        return [c.copy() for c in _canonical()]

    def draw_codes(self, rng: np.random.Generator) -> CodeGrid | None:
        """A mate-in-one board of 5..25 squares a side, in any rotation."""
        return _draw(rng)

    MIN_GENERATED_SIDE: ClassVar[int] = _MIN_GEN_SIDE

    def draw_sized_codes(self, rng: np.random.Generator, sides: tuple[int, int]) -> CodeGrid | None:
        """The same mate-in-one structure with the longer side uniform in ``sides``."""
        return _draw(rng, sides)
