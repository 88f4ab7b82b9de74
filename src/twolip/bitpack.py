"""Bit-packed Boolean matrices: packing down the rows, as ``np.packbits(X, axis=0)`` does, several
times faster on the row-major matrices of examples x features the learner hashes columns of
(numpy's packbits walks the column strides; here eight rows are or-ed at a time); turning a
matrix packed along its rows into one packed along its columns; and columns held packed."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt


def pack_rows(X: npt.NDArray[np.bool_]) -> npt.NDArray[np.uint8]:
    """``np.packbits(X, axis=0)`` of a 2-d Boolean ``X``: (ceil(rows / 8) x columns), the
    first row in the highest bit, the last byte padded with zeros."""
    X = np.ascontiguousarray(X, dtype=np.bool_)
    n, m = X.shape
    pad = -n % 8
    if pad:
        X = np.concatenate([X, np.zeros((pad, m), dtype=np.bool_)])
    eights = X.view(np.uint8).reshape((n + pad) // 8, 8, m)
    out: npt.NDArray[np.uint8] = eights[:, 0] << np.uint8(7)
    for i in range(1, 8):
        out |= eights[:, i] << np.uint8(7 - i)
    return out


_REVERSED = np.array([int(f"{b:08b}"[::-1], 2) for b in range(256)], dtype=np.uint8)
"""Each byte with its bits in reverse order."""
_TRANSPOSE_STEPS = ((7, 0x00AA00AA00AA00AA), (14, 0x0000CCCC0000CCCC), (28, 0x00000000F0F0F0F0))
"""Delta swaps that transpose the 8x8 bit matrix of a 64-bit word (bit ``8 i + j`` is entry
``(i, j)``), as in Hacker's Delight."""


def transpose_packed(packed: npt.NDArray[np.uint8], columns: int) -> npt.NDArray[np.uint8]:
    """``np.packbits(B.T, axis=1)`` from ``packed = np.packbits(B, axis=1)``, where ``B`` has
    ``columns`` columns: a matrix packed along its rows turned into one packed along its columns,
    without unpacking it (each 8x8 bit block is one 64-bit word, transposed in place), a few
    thousand rows at a time so that the work stays in cache."""
    packed = np.asarray(packed, dtype=np.uint8)
    n, width = packed.shape
    groups = (n + 7) // 8
    out = np.empty((8 * width, groups), dtype=np.uint8)
    for first in range(0, groups if width else 0, TRANSPOSE_GROUPS):
        rows = packed[8 * first : 8 * (first + TRANSPOSE_GROUPS)]
        if len(rows) % 8:
            rows = np.concatenate([rows, np.zeros((-len(rows) % 8, width), dtype=np.uint8)])
        # Word (g, k) holds bytes k of rows 8 g .. 8 g + 7, row 8 g + i in bits 8 i .. 8 i + 7.
        x = np.ascontiguousarray(rows.reshape(-1, 8, width).transpose(0, 2, 1)).view("<u8")
        t = np.empty_like(x)
        for shift, mask in _TRANSPOSE_STEPS:
            np.right_shift(x, np.uint64(shift), out=t)
            np.bitwise_xor(t, x, out=t)
            np.bitwise_and(t, np.uint64(mask), out=t)
            np.bitwise_xor(x, t, out=x)
            np.left_shift(t, np.uint64(shift), out=t)
            np.bitwise_xor(x, t, out=x)
        # Byte j of a word now holds column 8 k + 7 - j, row 8 g + i in bit i: reverse both.
        flipped = _REVERSED[x.view(np.uint8).reshape(len(x), width, 8)[:, :, ::-1]]
        out[:, first : first + len(x)] = flipped.reshape(len(x), 8 * width).T
    result: npt.NDArray[np.uint8] = out[:columns]
    return result


TRANSPOSE_GROUPS = 256
"""Eight-row groups :func:`transpose_packed` turns at a time (a few MB for thousands of
columns)."""


@dataclass(frozen=True)
class PackedColumns:
    """A Boolean matrix of ``rows`` x features held one packed column per feature: row ``j``
    of ``packed`` is ``pack_rows(X)[:, j]``. The featurize step filters such values by their
    bytes and counts and unpacks only the columns it keeps (the guided search's pool offers
    thousands of programs, most of them constant or twins on a dataset)."""

    packed: npt.NDArray[np.uint8]
    rows: int

    @property
    def shape(self) -> tuple[int, int]:
        return self.rows, int(self.packed.shape[0])

    def ones(self) -> npt.NDArray[np.int64]:
        """Each column's number of true values."""
        counts: npt.NDArray[np.int64] = np.bitwise_count(self.packed).sum(axis=1, dtype=np.int64)
        return counts

    def columns(self, keep: Sequence[int]) -> npt.NDArray[np.bool_]:
        """Columns ``keep`` as a row-major (rows x len(keep)) Boolean matrix."""
        picked = self.packed[np.asarray(keep, dtype=np.int64)]
        bits = np.unpackbits(picked, axis=1, count=self.rows).view(np.bool_)
        return np.ascontiguousarray(bits.T)
