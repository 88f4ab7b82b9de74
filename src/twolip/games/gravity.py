"""Column gravity, shared by StopTheFall, ReachForTheStar and ReachTheCorner.

In these games some tokens fall: each sweep of the original moves a falling token down one cell
when the cell below is ``empty`` (code 0 in every game here), and sweeps repeat until nothing
moves. Only ``empty`` lets a token through, so the fixed point is what each column reaches on
its own: between two fixed cells, the falling tokens drop to the bottom of the gap, keeping their
order. :meth:`Gravity.settle` computes that for a whole grid with one stable sort per column.

Most moves change one or two columns of a grid that has already settled; the helpers on flat
``bytearray`` grids (:func:`fall_depth`, :meth:`Gravity.drop_stack`) update just those cells.
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np
import numpy.typing as npt

from twolip.games.grids import CodeGrid

EMPTY = 0
_FIXED, _GAP, _FALLS = 0, 1, 2


def fall_depth(buf: bytearray, i: int, w: int) -> int:
    """How many ``empty`` cells lie directly below flat index ``i`` of a width-``w`` grid."""
    below = buf[i + w :: w]
    return len(below) - len(below.lstrip(b"\x00"))


class Gravity:
    """The falling rule of one game: ``movable`` codes fall through ``empty``, all else holds."""

    def __init__(self, num_codes: int, movable: Iterable[int]) -> None:
        falling = sorted(set(movable))
        if EMPTY in falling:
            raise ValueError("empty cannot fall")
        self.movable = frozenset(falling)
        self._falls = np.zeros(num_codes, dtype=bool)
        self._falls[falling] = True
        self._kind = np.full(num_codes, _FIXED, dtype=np.int16)
        self._kind[EMPTY] = _GAP
        self._kind[falling] = _FALLS
        self._opens = np.where(self._kind == _FIXED, 4, 0).astype(np.int16)

    def unsettled(self, codes: CodeGrid) -> npt.NDArray[np.bool_]:
        """Mask of falling tokens with an ``empty`` cell directly below (they would move)."""
        mask = np.zeros(codes.shape, dtype=bool)
        mask[:-1] = self._falls[codes[:-1]] & (codes[1:] == EMPTY)
        return mask

    def settle(self, codes: CodeGrid) -> CodeGrid:
        """A new grid where nothing can fall any more; only the columns that move are sorted."""
        out = codes.copy()
        self.settle_inplace(out)
        return out

    def settle_inplace(self, codes: CodeGrid) -> None:
        """Let every column of ``codes`` settle, in place."""
        moving = self._falls[codes[:-1]] & (codes[1:] == EMPTY)
        cols = np.flatnonzero(moving.any(axis=0))
        if cols.size == 0:
            return
        sub = codes[:, cols]
        # Each fixed cell opens a segment (the running sum of _opens counts them, times 4);
        # sorting stably by segment, then fixed < gap < falling, keeps each segment in its rows
        # and drops its falling tokens to its bottom, in their original order.
        key = self._opens[sub].cumsum(axis=0)
        key += self._kind[sub]
        order = np.argsort(key, axis=0, kind="stable")
        codes[:, cols] = sub[order, np.arange(cols.size)]

    def drop_stack(self, buf: bytearray, i: int, w: int) -> None:
        """Let the token at flat index ``i`` and the falling tokens stacked on it fall, in place.

        Exact when the rest of that column has settled, which holds after every move of a game
        that settles after each move.
        """
        k = fall_depth(buf, i, w)
        if k == 0:
            return
        top = i
        while top >= w and buf[top - w] in self.movable:
            top -= w
        run = buf[top : i + 1 : w]
        buf[top : top + k * w : w] = bytes(k)
        buf[top + k * w : i + k * w + 1 : w] = run
