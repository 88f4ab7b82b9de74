"""Feature collisions (Section 3.5) and the irreducible empirical error R* (Proposition 1).

A *bucket* is the set of examples that share one feature vector. A bucket holding both labels is
a collision: no classifier that sees only these features can get all of its examples right, so
it costs at least ``min(n_pos, n_neg)`` mistakes, and the sum of those costs over all buckets,
divided by the number of examples, is R* (Appendix B).

Rows are grouped by packing each Boolean row into bytes and running ``np.unique`` on a
fixed-width ``void`` view of the packed rows, which sorts by ``memcmp`` and so stays fast on
100k rows by thousands of features (``np.unique(axis=0)`` is tens of times slower).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from twolip.errors import InvalidSettingsError

IntArray = npt.NDArray[np.int64]
BoolMatrix = npt.NDArray[np.bool_]


@dataclass(frozen=True, eq=False)
class Bucket:
    """Examples sharing one feature vector: their sorted row indices and label counts."""

    rows: IntArray
    n_pos: int
    n_neg: int

    @property
    def pairs(self) -> int:
        """Positive-negative pairs inside the bucket: the collision severity of Section 3.5."""
        return self.n_pos * self.n_neg

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Bucket):
            return NotImplemented
        return (
            self.n_pos == other.n_pos
            and self.n_neg == other.n_neg
            and np.array_equal(self.rows, other.rows)
        )

    def __hash__(self) -> int:
        return hash((self.rows.tobytes(), self.n_pos, self.n_neg))


@dataclass(frozen=True)
class CollisionReport:
    """The mixed-label buckets of a dataset, worst first, plus the whole partition's R*."""

    mixed: list[Bucket]
    """Mixed-label buckets ranked by ``pairs`` (descending), ties by smallest first row."""
    n_examples: int
    n_buckets: int
    """Number of distinct feature vectors, mixed or not."""
    r_star: float
    """``sum_B min(n_B+, n_B-) / n_examples``; 0.0 for an empty dataset."""

    @property
    def n_mixed(self) -> int:
        return len(self.mixed)

    @property
    def n_pairs(self) -> int:
        return sum(b.pairs for b in self.mixed)


def _check_xy(X: np.ndarray, y: np.ndarray) -> tuple[BoolMatrix, npt.NDArray[np.bool_]]:
    X = np.asarray(X)
    y = np.asarray(y)
    if X.ndim != 2:
        raise InvalidSettingsError(
            f"X must be a 2-D (examples, features) matrix, got shape {X.shape}"
        )
    if y.shape != (X.shape[0],):
        raise InvalidSettingsError(f"y must have shape ({X.shape[0]},) to match X, got {y.shape}")
    return X.astype(np.bool_, copy=False), y.astype(np.bool_, copy=False)


def bucket_ids(X: np.ndarray) -> tuple[IntArray, IntArray]:
    """Bucket of every row, and the first row of every bucket (buckets in packed-row order)."""
    n, m = X.shape
    if n == 0:
        return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
    if m == 0:
        return np.zeros(n, dtype=np.int64), np.zeros(1, dtype=np.int64)
    packed = np.packbits(np.ascontiguousarray(X, dtype=np.bool_), axis=1)
    keys = np.ascontiguousarray(packed).view(np.dtype((np.void, packed.shape[1]))).ravel()
    _, first, inverse = np.unique(keys, return_index=True, return_inverse=True)
    return inverse.reshape(-1).astype(np.int64), first.astype(np.int64)


def _bucket_counts(X: np.ndarray, y: np.ndarray) -> tuple[IntArray, IntArray, IntArray]:
    """Bucket id per row, then positives and examples per bucket."""
    X, y = _check_xy(X, y)
    ids, first = bucket_ids(X)
    n_buckets = len(first)
    n_pos = np.bincount(ids[y], minlength=n_buckets).astype(np.int64)
    n_all = np.bincount(ids, minlength=n_buckets).astype(np.int64)
    return ids, n_pos, n_all


def _r_star(n_pos: IntArray, n_all: IntArray) -> float:
    n = int(n_all.sum())
    return float(np.minimum(n_pos, n_all - n_pos).sum()) / n if n else 0.0


def find_collisions(X: np.ndarray, y: np.ndarray) -> CollisionReport:
    """Group rows of the Boolean matrix ``X`` by feature vector and report mixed-label buckets."""
    ids, n_pos, n_all = _bucket_counts(X, y)
    n, n_buckets = len(ids), len(n_all)
    n_neg = n_all - n_pos
    r = _r_star(n_pos, n_all)

    mixed_ids = np.flatnonzero((n_pos > 0) & (n_neg > 0))
    if len(mixed_ids) == 0:
        return CollisionReport(mixed=[], n_examples=n, n_buckets=n_buckets, r_star=r)
    # Rows of each mixed bucket, in increasing row order (stable sort keeps it).
    is_mixed = np.zeros(n_buckets, dtype=np.bool_)
    is_mixed[mixed_ids] = True
    rows = np.flatnonzero(is_mixed[ids])
    rows = rows[np.argsort(ids[rows], kind="stable")]
    starts = np.concatenate(([0], np.cumsum(n_all[mixed_ids])[:-1]))
    first_row = rows[starts]
    pairs = n_pos[mixed_ids] * n_neg[mixed_ids]
    rank = np.lexsort((first_row, -pairs))
    chunks = np.split(rows, starts[1:])
    mixed: list[Bucket] = []
    for j in rank:
        b_rows = chunks[j]
        b_rows.setflags(write=False)
        mixed.append(
            Bucket(rows=b_rows, n_pos=int(n_pos[mixed_ids[j]]), n_neg=int(n_neg[mixed_ids[j]]))
        )
    return CollisionReport(mixed=mixed, n_examples=n, n_buckets=n_buckets, r_star=r)


def r_star(X: np.ndarray, y: np.ndarray) -> float:
    """Minimum empirical error of any classifier of the rows of ``X`` (Proposition 1)."""
    _, n_pos, n_all = _bucket_counts(X, y)
    return _r_star(n_pos, n_all)
