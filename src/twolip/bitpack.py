"""Bit-packing a Boolean matrix down its rows, as ``np.packbits(X, axis=0)`` does, several
times faster on the row-major matrices of examples x features the learner hashes columns of
(numpy's packbits walks the column strides; here eight rows are or-ed at a time)."""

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
