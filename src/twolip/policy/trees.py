"""Candidate policies from decision trees over feature prefixes (Appendix A.4, as in LPP).

Trees are grown on nested prefixes of the features sorted by prior (best first), so that rules
built only from simple features are proposed alongside rules that use the whole library. Every
prefix size, up to and including the full library, is offered: the reference code stepped by 10
from column 0 and never offered its last <= 9 columns (where repaired features live) to a tree.

Class balancing: each class's sample weights are rescaled so that both classes carry half the
total weight (``w_i * W / (2 * W_{y_i})``). This is ``class_weight="balanced"`` computed on
*weights* rather than counts, so it composes with per-example weights such as "each state's
negatives share one unit" instead of balancing twice.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import numpy.typing as npt
from sklearn.tree import DecisionTreeClassifier

from twolip.features.collisions import bucket_ids
from twolip.policy.dnf import DNF, FALSE, TRUE, Clause, Literal

FloatArray = npt.NDArray[np.float64]


def tree_to_dnf(
    tree: DecisionTreeClassifier, columns: Sequence[int], *, depth: int | None = None
) -> DNF:
    """The positive region of a fitted Boolean-feature tree as a DNF over ``columns``.

    Tree feature ``i`` becomes literal index ``columns[i]``; a split sends ``feature <= 0.5``
    (False) left. A node is *positive* when its positive-class value strictly exceeds its
    negative-class value. ``tree_.value`` holds the class totals weighted by ``class_weight``
    and ``sample_weight`` (as fractions in recent scikit-learn), which is what ``predict`` takes
    the argmax of, and argmax resolves an exact tie to ``classes_[0]`` (False); so the DNF
    equals ``predict`` on every Boolean input, tied leaves included.

    One clause per root path to a positive leaf, except that a subtree whose leaves are all
    positive gives one clause for its root (same function, fewer literals). With ``depth``, the
    tree is read as if cut there: nodes at that depth act as leaves, labelled by their own
    weighted majority.
    """
    classes = [bool(c) for c in tree.classes_]
    if any(c not in (0, 1) for c in tree.classes_) or len(set(classes)) != len(classes):
        raise ValueError(f"tree must be fit on Boolean labels, got classes {tree.classes_!r}")
    if len(classes) == 1:
        return TRUE if classes[0] else FALSE
    if depth is not None and depth < 0:
        raise ValueError(f"depth must be >= 0, got {depth}")
    pos, neg = classes.index(True), classes.index(False)
    t = tree.tree_
    if t.n_features > len(columns):
        raise ValueError(f"tree reads {t.n_features} features but {len(columns)} columns given")
    left, right = t.children_left, t.children_right
    n_nodes = t.node_count
    positive = t.value[:, 0, pos] > t.value[:, 0, neg]
    level = np.zeros(n_nodes, dtype=np.int64)
    for node in range(n_nodes):  # sklearn numbers a node before its children
        if left[node] != -1:
            level[left[node]] = level[right[node]] = level[node] + 1
    stop = left == -1
    if depth is not None:
        stop |= level >= depth
    all_pos = positive.copy()
    for node in range(n_nodes - 1, -1, -1):
        if not stop[node]:
            all_pos[node] = all_pos[left[node]] and all_pos[right[node]]

    clauses: list[Clause] = []
    stack: list[tuple[int, tuple[Literal, ...]]] = [(0, ())]
    while stack:
        node, path = stack.pop()
        if all_pos[node]:
            clauses.append(path)
            continue
        if stop[node]:
            continue
        threshold = float(t.threshold[node])
        if not 0.0 <= threshold < 1.0:
            raise ValueError(
                f"split threshold {threshold} at node {node} is not between False and True: "
                "the tree was not fit on Boolean features"
            )
        col = int(columns[int(t.feature[node])])
        stack.append((int(right[node]), (*path, (col, True))))
        stack.append((int(left[node]), (*path, (col, False))))
    return DNF(tuple(clauses))


def default_prefix_sizes(m: int) -> list[int]:
    """Fibonacci-spaced prefix sizes 1, 2, 3, 5, 8, ... below ``m``, then ``m`` itself.

    About ``log_1.6(m)`` fits per seed, and their total width is under 2.7 ``m``.
    """
    if m <= 0:
        return []
    sizes, a, b = [], 1, 2
    while a < m:
        sizes.append(a)
        a, b = b, a + b
    sizes.append(m)
    return sizes


def balanced_weights(y: np.ndarray, w: np.ndarray) -> FloatArray:
    """``w`` rescaled so positives and negatives each carry half of the total weight."""
    w = np.asarray(w, dtype=np.float64)
    total = w.sum()
    out = w.copy()
    for label in (True, False):
        sel = y == label
        class_total = w[sel].sum()
        if class_total > 0:
            out[sel] *= total / (2.0 * class_total)
    return out


def _check_inputs(
    X: np.ndarray, y: np.ndarray, w: np.ndarray, order: Sequence[int]
) -> tuple[npt.NDArray[np.bool_], npt.NDArray[np.bool_], FloatArray, npt.NDArray[np.int64]]:
    X = np.asarray(X)
    if X.ndim != 2:
        raise ValueError(f"X must be a 2-D (examples, features) matrix, got shape {X.shape}")
    n, m = X.shape
    y = np.asarray(y)
    w = np.asarray(w, dtype=np.float64)
    if y.shape != (n,) or w.shape != (n,):
        raise ValueError(f"y and w must have shape ({n},), got {y.shape} and {w.shape}")
    if n == 0:
        raise ValueError("cannot propose policies from an empty dataset")
    if not np.all(np.isfinite(w)) or np.any(w < 0) or w.sum() <= 0:
        raise ValueError("example weights must be finite, non-negative and not all zero")
    cols = np.asarray(order, dtype=np.int64).reshape(-1)
    if len(cols) and (cols.min() < 0 or cols.max() >= m):
        raise ValueError(f"order must index the {m} columns of X, got {cols.min()}..{cols.max()}")
    if len(np.unique(cols)) != len(cols):
        raise ValueError("order lists a column more than once")
    return X.astype(np.bool_, copy=False), y.astype(np.bool_, copy=False), w, cols


def _useful_positions(Xo: npt.NDArray[np.bool_]) -> npt.NDArray[np.int64]:
    """Positions of the first copy of each distinct non-constant column, increasing."""
    if Xo.shape[1] == 0:
        return np.zeros(0, dtype=np.int64)
    _, first = bucket_ids(Xo.T)
    keep = np.sort(first)
    varies = Xo[:, keep].any(axis=0) & ~Xo[:, keep].all(axis=0)
    return keep[varies]


def propose_particles(
    X: np.ndarray,
    y: np.ndarray,
    w: np.ndarray,
    order: Sequence[int],
    *,
    prefix_sizes: Sequence[int] | None = None,
    seeds: Sequence[int] = (0, 1, 2, 3, 4),
    max_depth: int | None = None,
    min_samples_leaf: int = 1,
    cut_depth: int = 8,
) -> list[DNF]:
    """Distinct tree rules (first-seen order) from every prefix of ``order`` and every seed.

    ``order`` lists the candidate columns best prior first; ``prefix_sizes`` counts entries of
    ``order`` (default :func:`default_prefix_sizes`, which always includes the whole list).
    Before fitting, constant columns and later copies of identical columns are dropped (a tree
    could otherwise split on a worse-prior copy), and a prefix that adds no new column is not
    refit. With ``min_samples_leaf == 1``, identical (row, label) examples are merged and their
    weights summed, which gives the same splits in less time. A seed only changes how a tree
    breaks ties between equally good splits.

    Every fitted tree also proposes itself cut at each depth from 1 to ``cut_depth`` that is
    above its own (:func:`tree_to_dnf` with ``depth``; ``cut_depth=0`` turns this off): a fit
    "producing one or more candidate classifiers" (A.4). Unpruned trees isolate every noisy or colliding
    example, so without the cuts no candidate may be the simple rule the prior is meant to
    prefer; the cuts need no extra fits, and deeper cuts would rarely beat the full tree.
    """
    X, y, w, cols = _check_inputs(X, y, w, order)
    L = len(cols)
    if prefix_sizes is None:
        sizes = default_prefix_sizes(L)
    else:
        sizes = sorted({int(k) for k in prefix_sizes})
        if sizes and (sizes[0] < 1 or sizes[-1] > L):
            raise ValueError(f"prefix sizes must lie in 1..{L} (the length of order), got {sizes}")
    if cut_depth < 0:
        raise ValueError(f"cut_depth must be >= 0, got {cut_depth}")
    if min_samples_leaf < 1:
        raise ValueError(f"min_samples_leaf must be >= 1, got {min_samples_leaf}")

    Xo = X[:, cols]
    keep = _useful_positions(Xo)
    if len(keep) == 0:
        return [FALSE, TRUE]
    sw = balanced_weights(y, w)
    Xk = Xo[:, keep]
    yk = y
    if min_samples_leaf == 1:
        ids, first = bucket_ids(np.column_stack([Xk, y]))
        n_rows = len(first)
        Xk, yk = Xk[first], y[first]
        sw = np.bincount(ids, weights=sw, minlength=n_rows).astype(np.float64)
    Xf = np.asfortranarray(Xk, dtype=np.float32)  # column-major: several times faster to fit

    particles: dict[DNF, None] = {}
    done = 0
    for k in sizes:
        width = int(np.searchsorted(keep, k))  # kept columns among the first k of order
        if width == done:
            continue
        done = width
        columns = [int(c) for c in cols[keep[:width]]]
        for seed in seeds:
            tree = DecisionTreeClassifier(
                splitter="best",
                random_state=int(seed),
                max_depth=max_depth,
                min_samples_leaf=min_samples_leaf,
            )
            tree.fit(Xf[:, :width], yk, sample_weight=sw)
            particles.setdefault(tree_to_dnf(tree, columns), None)
            for d in range(1, min(cut_depth + 1, tree.get_depth())):
                particles.setdefault(tree_to_dnf(tree, columns, depth=d), None)
    return list(particles)
