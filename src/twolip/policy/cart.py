"""Decision trees over Boolean features, many grown at once (CART with the Gini criterion).

The learner fits dozens of trees on the same rows: nested prefixes of one column order, each
with several tie-break seeds. Grown one by one, each tree repeats the others' work. Here the
trees of one weighting grow together, level by level. What a node needs (for every column, the
examples, weight and positive weight where the column is True) depends only on the node's
rows, so rows that several trees reach, by the same splits or by columns that part them alike
(the usual tie), are counted once, for the widest of those trees; and a node's larger child is
counted as its parent less its smaller child.

A split is chosen as a best-split CART chooses it on 0/1 features (scikit-learn's
``DecisionTreeClassifier(splitter="best")``): the Gini criterion, False to the left, at least
``min_samples_leaf`` examples on each side, and a node is split while it is impure and has a
split, even one that gains nothing (so an unpruned tree separates every example it can). Where
no two splits tie, the tree is the one scikit-learn grows. Splits whose scores lie within
:data:`TIE_TOLERANCE` of the best are ties, broken by a hash of the seed, the node's examples
and the column, where scikit-learn breaks them by its shuffled order of visiting features; so a
tree does not depend on the order of the examples.

Weights are rounded to integer multiples of :data:`WEIGHT_RESOLUTION` of their total first, so
every count is an exact integer in float64 whatever order it is summed in: the same rows give
the same counts on any machine, and columns that agree on a node's rows tie exactly.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from twolip.errors import InvalidSettingsError

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.intp]
BoolArray = npt.NDArray[np.bool_]

WEIGHT_RESOLUTION = 2.0**-40
"""Weights are rounded to integer multiples of this share of their total: sums of up to 2^13
such totals stay exact in float64's 53 bits."""
TIE_TOLERANCE = 1e-10
"""Split scores within this fraction of the node's weight of the best one are ties."""

_MASK = (1 << 64) - 1


@dataclass(frozen=True)
class BooleanTree:
    """A fitted tree: per node its False child (``children_left``) and True child
    (``children_right``), -1 at leaves; the column it splits on (-1 at leaves); and whether its
    positive weight exceeds its negative weight (``positive``, what a leaf predicts)."""

    children_left: IntArray
    children_right: IntArray
    feature: IntArray
    positive: BoolArray
    depth: int = 0
    """The longest root-to-leaf path, in splits."""

    @property
    def node_count(self) -> int:
        return len(self.feature)

    def get_depth(self) -> int:
        """:attr:`depth`, named as scikit-learn's trees name it."""
        return self.depth

    def predict(self, X: np.ndarray) -> BoolArray:
        """The leaf value of each row of Boolean ``X``."""
        X = np.asarray(X, dtype=np.bool_)
        node = np.zeros(len(X), dtype=np.intp)
        while True:
            inner = self.children_left[node] != -1
            if not inner.any():
                return self.positive[node]
            rows = np.flatnonzero(inner)
            at = node[rows]
            go_true = X[rows, self.feature[at]]
            node[rows] = np.where(go_true, self.children_right[at], self.children_left[at])


@dataclass
class _Builder:
    """One tree's nodes while it grows (appended in creation order: parents before children)."""

    left: list[int] = field(default_factory=list)
    right: list[int] = field(default_factory=list)
    feature: list[int] = field(default_factory=list)
    positive: list[bool] = field(default_factory=list)
    depth: int = 0

    def add(self, positive: bool, depth: int) -> int:
        self.left.append(-1)
        self.right.append(-1)
        self.feature.append(-1)
        self.positive.append(positive)
        if depth > self.depth:
            self.depth = depth
        return len(self.feature) - 1

    def build(self) -> BooleanTree:
        return BooleanTree(
            np.asarray(self.left, dtype=np.intp),
            np.asarray(self.right, dtype=np.intp),
            np.asarray(self.feature, dtype=np.intp),
            np.asarray(self.positive, dtype=np.bool_),
            self.depth,
        )


@dataclass
class _Node:
    """A set of rows some trees reached: its totals (examples, weight, positive weight), the
    trees (job, node id) that reached it, and once counted its per-column True-side counts."""

    key: int
    rows: IntArray
    totals: FloatArray
    users: list[tuple[int, int]] = field(default_factory=list)
    need: int = 0
    counts: FloatArray | None = None
    parent: _Node | None = None
    sibling: _Node | None = None
    splits: dict[int, tuple[_Node, _Node]] = field(default_factory=dict)


def integer_weights(w: np.ndarray) -> FloatArray:
    """``w`` rescaled to integers (as float64) in units of :data:`WEIGHT_RESOLUTION` of its
    total, so that sums of them are exact."""
    w = np.asarray(w, dtype=np.float64)
    total = w.sum()
    if not np.isfinite(total) or total <= 0 or np.any(w < 0):
        raise ValueError("example weights must be finite, non-negative and not all zero")
    return np.rint(w * (1.0 / (WEIGHT_RESOLUTION * total)))


def _mix(x: np.ndarray) -> np.ndarray:
    """splitmix64's finaliser on uint64 arrays: a fixed, well-spread hash."""
    x = x ^ (x >> np.uint64(30))
    x = x * np.uint64(0xBF58476D1CE4E5B9)
    x = x ^ (x >> np.uint64(27))
    x = x * np.uint64(0x94D049BB133111EB)
    return x ^ (x >> np.uint64(31))


def _predicts_positive(totals: FloatArray) -> bool:
    """Whether a node of these totals (examples, weight, positive weight) predicts True: its
    positive weight exceeds its negative weight."""
    _, weight, pos = totals
    return bool(pos > weight - pos)


def _scores(node: _Node, min_samples_leaf: int) -> FloatArray:
    """The Gini split score of every counted column (larger is better; -inf: no split)."""
    assert node.counts is not None
    n_true, w_true, p_true = node.counts
    n, weight, pos = node.totals
    q_true = w_true - p_true
    w_false = weight - w_true
    p_false = pos - p_true
    q_false = w_false - p_false
    with np.errstate(divide="ignore", invalid="ignore"):
        true_side = np.where(w_true > 0, (p_true * p_true + q_true * q_true) / w_true, 0.0)
        false_side = np.where(w_false > 0, (p_false * p_false + q_false * q_false) / w_false, 0.0)
    score = true_side + false_side
    valid = (n_true >= min_samples_leaf) & (n - n_true >= min_samples_leaf)
    return np.where(valid, score, -np.inf)


def _count(nodes: Sequence[_Node], X: BoolArray, V: FloatArray) -> None:
    """Fill ``counts`` of every node (its first ``need`` columns), the larger of two siblings
    as their parent's counts less the smaller's where the parent's are wide enough."""

    def direct(node: _Node, width: int) -> None:
        node.counts = V[:, node.rows] @ X[node.rows, :width].astype(np.float64)

    for node in sorted(nodes, key=lambda n: -len(n.rows)):
        if node.counts is not None:
            continue
        parent, sib = node.parent, node.sibling
        if (
            parent is not None
            and sib is not None
            and parent.counts is not None
            and parent.counts.shape[1] >= node.need
            and len(sib.rows) < len(node.rows)
        ):
            if sib.counts is None:
                direct(sib, max(node.need, sib.need))
            assert sib.counts is not None
            if sib.counts.shape[1] >= node.need:
                node.counts = parent.counts[:, : node.need] - sib.counts[:, : node.need]
                continue
        direct(node, node.need)


def _row_hashes(X: BoolArray, y: BoolArray, wi: FloatArray) -> npt.NDArray[np.uint64]:
    """A 64-bit hash of each example's content (its row, label and weight), so that a node's
    identity for breaking ties, the sum of its examples' hashes, does not depend on the order
    the examples come in."""
    packed = np.packbits(X, axis=1)
    words = np.zeros((len(X), -(-packed.shape[1] // 8) * 8), dtype=np.uint8)
    words[:, : packed.shape[1]] = packed
    h = _mix(wi.astype(np.uint64) ^ (y.astype(np.uint64) << np.uint64(63)))
    for word in words.view(np.uint64).T:
        h = _mix(h ^ word)
    return h


def grow_trees(
    X: np.ndarray,
    y: np.ndarray,
    w: np.ndarray,
    widths: Sequence[int],
    seeds: Sequence[int],
    *,
    max_depth: int | None = None,
    min_samples_leaf: int = 1,
) -> list[BooleanTree]:
    """One tree per (width, seed), widths outer and seeds inner, each fit on the first
    ``width`` columns of Boolean ``X`` against labels ``y`` with example weights ``w``."""
    X = np.ascontiguousarray(X, dtype=np.bool_)
    y = np.asarray(y, dtype=np.bool_)
    n, m = X.shape
    if y.shape != (n,) or np.shape(w) != (n,):
        raise ValueError(f"y and w must have shape ({n},), got {y.shape} and {np.shape(w)}")
    if any(not 1 <= width <= m for width in widths):
        raise InvalidSettingsError(f"widths must lie in 1..{m}, got {list(widths)}")
    if min_samples_leaf < 1:
        raise InvalidSettingsError(f"min_samples_leaf must be >= 1, got {min_samples_leaf}")
    if max_depth is not None and max_depth < 1:
        raise InvalidSettingsError(f"max_depth must be >= 1 or None, got {max_depth}")
    if any(int(s) < 0 for s in seeds):
        raise InvalidSettingsError(f"seeds must be >= 0, got {list(seeds)}")
    wi = integer_weights(w)
    V = np.stack([np.ones(n), wi, wi * y])  # examples, weight, positive weight
    jobs = [(int(width), int(seed)) for width in widths for seed in seeds]
    if not jobs:
        return []
    builders = [_Builder() for _ in jobs]
    widths_of = [width for width, _ in jobs]
    seed_hash = {s: _mix(np.array([s + 1], dtype=np.uint64))[0] for s in seeds}
    column_hash = _mix(np.arange(m, dtype=np.uint64))

    row_hash = _row_hashes(X, y, wi)
    root = _Node(_node_key(row_hash), np.arange(n, dtype=np.intp), V.sum(axis=1))
    for job, builder in enumerate(builders):
        root.users.append((job, builder.add(_predicts_positive(root.totals), 0)))
    level, depth = [root], 0
    while level:
        splitting = []
        for node in level:
            count, weight, pos = node.totals
            pure = pos == 0 or pos == weight
            if (
                pure
                or count < 2 * min_samples_leaf
                or (max_depth is not None and depth >= max_depth)
            ):
                continue
            node.need = max([widths_of[job] for job, _ in node.users])
            splitting.append(node)
        _count(splitting, X, V)
        for node in level:  # the parents' counts are no longer needed
            node.parent = None
        following: dict[bytes, _Node] = {}  # by rows: splits that part the rows alike share
        for node in splitting:
            scores = _scores(node, min_samples_leaf)
            best_so_far = np.maximum.accumulate(scores)
            tolerance = TIE_TOLERANCE * node.totals[1]
            by_width: dict[int, list[tuple[int, int]]] = {}
            for job, at in node.users:
                by_width.setdefault(widths_of[job], []).append((job, at))
            for width, users in by_width.items():
                best = best_so_far[width - 1]
                if best == -np.inf:
                    continue
                tied = np.flatnonzero(scores[:width] >= best - tolerance)
                if len(tied) > 1:
                    seeds_here = [jobs[job][1] for job, _ in users]
                    columns = break_ties(seeds_here, node.key, tied, seed_hash, column_hash)
                else:
                    columns = [int(tied[0])] * len(users)
                for (job, at), column in zip(users, columns, strict=True):
                    pair = node.splits.get(column)
                    if pair is None:
                        pair = node.splits[column] = _split(node, column, X, row_hash, following)
                    builder = builders[job]
                    false_child, true_child = pair
                    builder.feature[at] = column
                    for child, side in ((false_child, False), (true_child, True)):
                        index = builder.add(_predicts_positive(child.totals), depth + 1)
                        child.users.append((job, index))
                        if side:
                            builder.right[at] = index
                        else:
                            builder.left[at] = index
        level, depth = list(following.values()), depth + 1
    return [builder.build() for builder in builders]


def break_ties(
    seeds: Sequence[int],
    node_key: int,
    tied: IntArray,
    seed_hash: dict[int, np.uint64],
    column_hash: npt.NDArray[np.uint64],
) -> list[int]:
    """For each seed, the column among the equally good ``tied`` ones its tree splits on: the
    least hash of the seed, the node and the column."""
    salt = np.array([seed_hash[s] for s in seeds], dtype=np.uint64) ^ np.uint64(node_key)
    keys = _mix(salt[:, None] ^ column_hash[tied][None, :])
    return [int(c) for c in tied[np.argmin(keys, axis=1)]]


def _node_key(hashes: npt.NDArray[np.uint64]) -> int:
    """A node's identity for breaking ties: its examples' hashes summed (mod 2^64), mixed as
    :func:`_mix` mixes (in Python integers: one number is cheaper so)."""
    x = int(hashes.sum(dtype=np.uint64))
    x ^= x >> 30
    x = (x * 0xBF58476D1CE4E5B9) & _MASK
    x ^= x >> 27
    x = (x * 0x94D049BB133111EB) & _MASK
    return x ^ (x >> 31)


def _split(
    node: _Node,
    column: int,
    X: BoolArray,
    row_hash: npt.NDArray[np.uint64],
    known: dict[bytes, _Node],
) -> tuple[_Node, _Node]:
    """The two children of ``node`` on ``column`` (False side first), with their totals: the
    nodes of ``known`` where other splits gave the same rows, else new ones added to it."""
    assert node.counts is not None
    on = X[node.rows, column]
    true_totals = node.counts[:, column].copy()
    children = []
    for rows, totals in ((node.rows[~on], node.totals - true_totals), (node.rows[on], true_totals)):
        key = rows.tobytes()
        child = known.get(key)
        if child is None:
            child = known[key] = _Node(_node_key(row_hash[rows]), rows, totals)
        children.append(child)
    false_child, true_child = children
    for child, other in ((false_child, true_child), (true_child, false_child)):
        if child.parent is None:  # the first split that made it: its parent and sibling
            child.parent, child.sibling = node, other
    return false_child, true_child
