"""Weighted column sums over a subset of rows, ``V[:, rows] @ X[rows]`` for a Boolean ``X``,
counted in integers where the weights are a few whole numbers.

The learner's rows weigh how many examples each stands for, so clause re-induction's sums
(:mod:`twolip.policy.compress`: weight and examples per column) are sums of small whole
numbers. Grouping the rows by their weights and counting each group's Boolean columns gives
the float product's sums exactly (integers below 2**53 add exactly in any order) without
widening ``X`` to floats, which is most of that product's time. (The trees' counts,
:mod:`twolip.policy.cart`, were measured no faster this way and keep the product.)
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

BoolArray = npt.NDArray[np.bool_]
FloatArray = npt.NDArray[np.float64]

SMALL = 64
"""Below this many rows the float product is as fast: callers use it there."""


@dataclass(frozen=True)
class WeightClasses:
    """The distinct weight vectors of the rows (``values``, one row per class) and each row's
    class; only where every weight is a whole number >= 0 and there are few classes."""

    values: FloatArray
    class_of: npt.NDArray[np.intp]

    @classmethod
    def of(cls, V: FloatArray, most: int = 64) -> WeightClasses | None:
        """The classes of the rows of ``V`` (weights x rows), or None where counting per class
        would not be exact or not pay."""
        if V.ndim != 2 or V.shape[1] == 0:
            return None
        values, class_of = np.unique(V.T, axis=0, return_inverse=True)
        whole = bool(np.all((values >= 0) & (values == np.rint(values))))
        if len(values) > most or not whole or float(V.sum(axis=1).max()) >= 2.0**52:
            return None
        return cls(values, class_of.ravel())


def class_column_sums(
    X: BoolArray, rows: npt.NDArray[np.integer], classes: WeightClasses, width: int | None = None
) -> FloatArray:
    """``V[:, rows] @ X[rows, :width]`` (weights x columns) for the ``V`` whose classes these
    are, counted per class in integers: exact."""
    cols = X.shape[1] if width is None else width
    of_row = classes.class_of[rows]
    order = np.argsort(of_row, kind="stable")
    grouped = X[rows[order], :cols].view(np.uint8)
    bounds = np.searchsorted(of_row[order], np.arange(len(classes.values) + 1))
    per = np.zeros((len(classes.values), cols), dtype=np.int64)
    for k in np.flatnonzero(np.diff(bounds)):
        per[k] = grouped[bounds[k] : bounds[k + 1]].sum(axis=0, dtype=np.int32)
    return classes.values.T @ per.astype(np.float64)
