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

import itertools
import os
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor
from typing import TYPE_CHECKING, Any, TypeAlias

import numpy as np
import numpy.typing as npt

from twolip.bitpack import pack_rows
from twolip.errors import InvalidSettingsError
from twolip.features.collisions import bucket_ids
from twolip.policy.cart import BooleanTree, grow_trees
from twolip.policy.dnf import DNF, FALSE, TRUE, Clause, Literal

if TYPE_CHECKING:
    from sklearn.tree import DecisionTreeClassifier

FloatArray = npt.NDArray[np.float64]
Tree: TypeAlias = "BooleanTree | DecisionTreeClassifier"
BALANCE_MODES = ("balanced", "plain", "both")
"""How trees weigh the classes: both classes half the weight (``class_weight="balanced"`` on
weights), the plain example weights (the reference code), or one tree of each per fit."""


def tree_to_dnf(tree: Tree, columns: Sequence[int], *, depth: int | None = None) -> DNF:
    """The positive region of a fitted Boolean-feature tree as a DNF over ``columns``.

    Tree feature ``i`` becomes literal index ``columns[i]``; a split sends False left. A node
    is *positive* when its positive-class weight strictly exceeds its negative-class weight,
    which is what the tree predicts at a leaf (for scikit-learn's trees, ``tree_.value`` holds
    the weighted class totals and argmax resolves an exact tie to ``classes_[0]``, False); so
    the DNF equals the tree's prediction on every Boolean input, tied leaves included.

    One clause per root path to a positive leaf, except that a subtree whose leaves are all
    positive gives one clause for its root (same function, fewer literals). With ``depth``, the
    tree is read as if cut there: nodes at that depth act as leaves, labelled by their own
    weighted majority.
    """
    if depth is not None and depth < 0:
        raise InvalidSettingsError(f"depth must be >= 0, got {depth}")
    return tree_to_dnfs(tree, columns, [depth])[0]


def _structure(tree: Tree) -> BooleanTree | DNF:
    """A scikit-learn tree fit on Boolean labels and features as a :class:`BooleanTree` (or
    the constant rule of a tree that saw one class); a :class:`BooleanTree` as it is."""
    if isinstance(tree, BooleanTree):
        return tree
    classes = [bool(c) for c in tree.classes_]
    if any(c not in (0, 1) for c in tree.classes_) or len(set(classes)) != len(classes):
        raise ValueError(f"tree must be fit on Boolean labels, got classes {tree.classes_!r}")
    if len(classes) == 1:
        return TRUE if classes[0] else FALSE
    pos, neg = classes.index(True), classes.index(False)
    t = tree.tree_
    left = np.asarray(t.children_left, dtype=np.intp)
    thresholds = t.threshold[left != -1]
    if len(thresholds) and not np.all((thresholds >= 0.0) & (thresholds < 1.0)):
        raise ValueError(
            "a split threshold is not between False and True: the tree was not fit on Boolean "
            "features"
        )
    return BooleanTree(
        left,
        np.asarray(t.children_right, dtype=np.intp),
        np.asarray(t.feature, dtype=np.intp),
        t.value[:, 0, pos] > t.value[:, 0, neg],
        int(tree.get_depth()),
    )


def tree_to_dnfs(tree: Tree, columns: Sequence[int], depths: Sequence[int | None]) -> list[DNF]:
    """:func:`tree_to_dnf` at each of ``depths`` (None: the whole tree), reading the tree once."""
    t = _structure(tree)
    if isinstance(t, DNF):
        return [t for _ in depths]
    if any(d is not None and d < 0 for d in depths):
        raise InvalidSettingsError(f"depths must be >= 0, got {list(depths)}")
    left, right = t.children_left, t.children_right
    internal = np.flatnonzero(left != -1)
    if len(internal) and int(t.feature[internal].max()) >= len(columns):
        raise ValueError(
            f"tree reads {int(t.feature[internal].max()) + 1} features but {len(columns)} "
            "columns given"
        )
    parent = np.full(t.node_count, -1, dtype=np.intp)
    parent[left[internal]] = parent[right[internal]] = internal
    # Node levels, one tree level per numpy step.
    level = np.zeros(t.node_count, dtype=np.intp)
    frontier, lv = np.array([0], dtype=np.intp), 0
    while len(frontier):
        level[frontier] = lv
        inner = frontier[left[frontier] != -1]
        frontier, lv = np.concatenate([left[inner], right[inner]]), lv + 1
    top = int(level.max())
    by_level = [np.flatnonzero(level == lv) for lv in range(top + 1)]
    positive = t.positive
    feature_col = np.asarray(columns, dtype=np.int64)[np.maximum(t.feature, 0)].tolist()
    parent_of, right_of = parent.tolist(), right.tolist()  # lists: fast scalar access
    out = []
    for depth in depths:
        stop = left == -1
        if depth is not None:
            stop |= level >= depth
        # A node is all-positive when every (effective) leaf below it is positive.
        all_pos = positive.copy()
        for lv in range(top, -1, -1):
            nodes = by_level[lv][~stop[by_level[lv]]]
            all_pos[nodes] = all_pos[left[nodes]] & all_pos[right[nodes]]
        # Clauses come from the all-positive nodes with no all-positive or cut node above them.
        blocked = np.zeros(t.node_count, dtype=np.bool_)
        for lv in range(1, top + 1):
            nodes = by_level[lv]
            ups = parent[nodes]
            blocked[nodes] = blocked[ups] | all_pos[ups] | stop[ups]
        clauses: list[Clause] = []
        for node in np.flatnonzero(all_pos & ~blocked).tolist():
            lits: list[Literal] = []
            while node != 0:
                up = parent_of[node]
                lits.append((feature_col[up], node == right_of[up]))
                node = up
            clauses.append(tuple(lits))
        out.append(DNF._unchecked(clauses))  # root paths: one literal per feature, all different
    return out


def default_prefix_sizes(m: int) -> list[int]:
    """Fibonacci sizes 1, 2, 3, 5, 8, ... then ``m`` itself, which is always included.

    A Fibonacci size within a factor 1.5 of ``m`` is skipped: its trees would nearly repeat the
    full set's, at almost the same cost (the widest prefixes dominate the fitting time). About
    ``log_1.6(m)`` fits per seed, of total width under 2.75 ``m``.
    """
    if m <= 0:
        return []
    sizes, a, b = [], 1, 2
    while 1.5 * a <= m and a < m:
        sizes.append(a)
        a, b = b, a + b
    sizes.append(m)
    return sizes


def stepped_prefix_sizes(m: int, step: int) -> list[int]:
    """``1, 1 + step, 1 + 2 step, ...`` then ``m`` itself: the reference code's every-10
    schedule (``step=10``) with the whole library added, so repaired features are offered."""
    if step < 1:
        raise InvalidSettingsError(f"prefix step must be >= 1, got {step}")
    if m <= 0:
        return []
    return sorted({*range(1, m + 1, step), m})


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


def _useful_columns(
    X: npt.NDArray[np.bool_], cols: npt.NDArray[np.int64]
) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.bool_]]:
    """Positions in ``cols`` of the first copy of each distinct non-constant column (increasing),
    and those columns of ``X``."""
    if len(cols) == 0 or X.shape[0] == 0:
        return np.zeros(0, dtype=np.int64), np.zeros((X.shape[0], 0), dtype=np.bool_)
    # Pack down the rows (cheap on a row-major X), then compare the packed columns as keys.
    packed = np.ascontiguousarray(pack_rows(X)[:, cols].T)
    keys = packed.view(np.dtype((np.void, packed.shape[1]))).ravel()
    _, first = np.unique(keys, return_index=True)
    keep = np.sort(first).astype(np.int64)
    sub = X[:, cols[keep]]
    varies = sub.any(axis=0) & ~sub.all(axis=0)
    return keep[varies], sub[:, varies]


TREE_THREADS = min(4, os.cpu_count() or 1)
"""Threads that grow scikit-learn's trees when the caller names none: the machine's cores, at
most 4."""
TREE_LEARNERS = ("cart", "sklearn")
"""What grows the trees: :mod:`twolip.policy.cart`, or scikit-learn (the original LPP code's)."""


def _sklearn_trees(
    X: npt.NDArray[np.bool_],
    y: npt.NDArray[np.bool_],
    fits: Sequence[tuple[int, FloatArray, int]],
    max_depth: int | None,
    min_samples_leaf: int,
    threads: int | None,
) -> list[Tree]:
    """One scikit-learn tree per (width, weights, seed) of ``fits``, in that order."""
    from sklearn import config_context
    from sklearn.tree import DecisionTreeClassifier

    Xf = np.asfortranarray(X, dtype=np.float32)  # column-major: several times faster to fit

    def fit(job: tuple[int, FloatArray, int]) -> Tree:
        width, sw, seed = job
        tree = DecisionTreeClassifier(
            splitter="best",
            random_state=int(seed),
            max_depth=max_depth,
            min_samples_leaf=min_samples_leaf,
        )
        # Inputs and parameters are built here (float32, finite, 0/1): scikit-learn's checks of
        # both (check_input, parameter validation) are a large share of a small tree's fit.
        with config_context(skip_parameter_validation=True):
            return tree.fit(Xf[:, :width], y, sample_weight=sw, check_input=False)

    # The trees are independent and scikit-learn grows each without the GIL, so they are
    # grown on threads; they are returned in the fixed job order, whatever the count.
    threads = TREE_THREADS if threads is None else threads
    if threads > 1 and len(fits) > 1:
        with ThreadPoolExecutor(max_workers=threads) as pool:
            return list(pool.map(fit, fits))
    return [fit(job) for job in fits]


def propose_particles(
    X: np.ndarray,
    y: np.ndarray,
    w: np.ndarray,
    order: Sequence[int],
    *,
    prefix_sizes: Sequence[int] | None = None,
    prefix_step: int | None = None,
    seeds: Sequence[int] = (0, 1, 2, 3, 4),
    max_depth: int | None = None,
    min_samples_leaf: int = 1,
    cut_depth: int = 8,
    balance: str = "balanced",
    learner: str = "cart",
    threads: int | None = None,
) -> list[DNF]:
    """Distinct tree rules (first-seen order) from every prefix of ``order`` and every seed.

    ``order`` lists the candidate columns best prior first; ``prefix_sizes`` counts entries of
    ``order`` (default :func:`default_prefix_sizes`, which always includes the whole list;
    ``prefix_step`` instead gives :func:`stepped_prefix_sizes`).
    Before fitting, constant columns and later copies of identical columns are dropped (a tree
    could otherwise split on a worse-prior copy), and a prefix that adds no new column is not
    refit. With ``min_samples_leaf == 1``, identical (row, label) examples are merged and their
    weights summed, which gives the same splits in less time. A seed only changes how a tree
    breaks ties between equally good splits.

    Every fitted tree also proposes itself cut at each depth from 1 to ``cut_depth`` that is
    above its own (:func:`tree_to_dnf` with ``depth``; ``cut_depth=0`` turns this off): a fit
    "producing one or more candidate classifiers" (A.4). Unpruned trees isolate every noisy or
    colliding example, so without the cuts no candidate may be the simple rule the prior is
    meant to prefer; the cuts need no extra fits, and deeper cuts would rarely beat the full
    tree.

    ``learner`` is what grows the trees (:data:`TREE_LEARNERS`): ``"cart"``, all of them at
    once by :func:`twolip.policy.cart.grow_trees`, or ``"sklearn"``, one by one by
    scikit-learn's ``DecisionTreeClassifier`` as the original LPP code did, on ``threads``
    threads (None: :data:`TREE_THREADS`; the rules are the same for any count). The two choose
    the same splits but break ties between equally good ones differently.
    """
    X, y, w, cols = _check_inputs(X, y, w, order)
    L = len(cols)
    if prefix_sizes is not None and prefix_step is not None:
        raise InvalidSettingsError("give prefix_sizes or prefix_step, not both")
    if prefix_step is not None:
        sizes = stepped_prefix_sizes(L, prefix_step)
    elif prefix_sizes is None:
        sizes = default_prefix_sizes(L)
    else:
        sizes = sorted({int(k) for k in prefix_sizes})
        if sizes and (sizes[0] < 1 or sizes[-1] > L):
            raise InvalidSettingsError(
                f"prefix sizes must lie in 1..{L} (the length of order), got {sizes}"
            )
    if cut_depth < 0:
        raise InvalidSettingsError(f"cut_depth must be >= 0, got {cut_depth}")
    if min_samples_leaf < 1:
        raise InvalidSettingsError(f"min_samples_leaf must be >= 1, got {min_samples_leaf}")
    if learner not in TREE_LEARNERS:
        raise InvalidSettingsError(
            f"learner must be one of {', '.join(TREE_LEARNERS)}, got {learner!r}"
        )

    keep, Xk = _useful_columns(X, cols)
    if len(keep) == 0:
        return [FALSE, TRUE]
    if balance not in BALANCE_MODES:
        raise InvalidSettingsError(
            f"balance must be one of {', '.join(BALANCE_MODES)}, got {balance!r}"
        )
    plain = np.asarray(w, dtype=np.float64)
    weightings = {
        "balanced": [balanced_weights(y, w)],
        "plain": [plain],
        "both": [balanced_weights(y, w), plain],
    }[balance]
    yk = y
    if min_samples_leaf == 1:
        ids, first = bucket_ids(np.column_stack([Xk, y]))
        n_rows = len(first)
        Xk, yk = Xk[first], y[first]
        weightings = [
            np.bincount(ids, weights=sw, minlength=n_rows).astype(np.float64) for sw in weightings
        ]
    widths: list[int] = []
    for k in sizes:
        width = int(np.searchsorted(keep, k))  # kept columns among the first k of order
        if width != (widths[-1] if widths else 0):
            widths.append(width)
    fits = [
        (width, sw, seed) for width in widths for sw, seed in itertools.product(weightings, seeds)
    ]
    if learner == "cart":
        grown = [
            grow_trees(
                Xk, yk, sw, widths, seeds, max_depth=max_depth, min_samples_leaf=min_samples_leaf
            )
            for sw in weightings
        ]
        per = len(seeds)  # back into the (width, weighting, seed) order of ``fits``
        trees: list[Tree] = [
            grown[k][i * per + j]
            for i in range(len(widths))
            for k in range(len(weightings))
            for j in range(per)
        ]
    else:
        trees = _sklearn_trees(Xk, yk, fits, max_depth, min_samples_leaf, threads)
    particles: dict[DNF, None] = {}
    for (width, _, _), tree in zip(fits, trees, strict=True):
        columns = [int(c) for c in cols[keep[:width]]]
        cuts = range(1, min(cut_depth + 1, tree.get_depth()))
        for rule in tree_to_dnfs(tree, columns, [None, *cuts]):
            particles.setdefault(rule, None)
    # No prefix reached a useful column (prefix sizes all below the first one): as above.
    return list(particles) or [FALSE, TRUE]


def partitioned_rule(
    X: np.ndarray,
    y: np.ndarray,
    w: np.ndarray,
    order: Sequence[int],
    columns: Sequence[int],
    pick: Callable[[list[DNF], npt.NDArray[np.bool_]], DNF],
    **tree_options: Any,
) -> DNF | None:
    """One rule grown part by part: for each of ``columns`` (mutually exclusive tests, such as
    "the clicked cell holds token t") that holds on some positive, trees fit only on the rows
    where it holds, the best of their rules by ``pick(rules, rows)``, and each of its clauses
    conjoined with the column. None when no column holds on a positive.

    A tree grown on every row shares its upper splits between moves, so it may tell the moves
    apart by where they sit on the board rather than by what is clicked; here what is clicked
    comes first, and each part is learnt from its own rows.
    """
    X, y, w, _ = _check_inputs(X, y, w, order)
    clauses: list[Clause] = []
    for j in columns:
        rows = X[:, j]
        if not (rows & y).any():
            continue
        part = pick(propose_particles(X[rows], y[rows], w[rows], order, **tree_options), rows)
        clauses.extend(tuple({*c, (int(j), True)}) for c in part.clauses)
    return DNF(tuple(clauses)) if clauses else None
