"""Bit-packing a Boolean matrix down its rows, as ``np.packbits(X, axis=0)`` does, several
times faster on the row-major matrices of examples x features the learner hashes columns of
(numpy's packbits walks the column strides; here eight rows are or-ed at a time)."""

from __future__ import annotations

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
