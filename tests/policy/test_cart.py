"""twolip's own trees (twolip.policy.cart) against scikit-learn's and against themselves."""

from __future__ import annotations

import numpy as np
import pytest
from sklearn.tree import DecisionTreeClassifier

from twolip.errors import InvalidSettingsError
from twolip.policy.cart import BooleanTree, grow_trees, integer_weights
from twolip.policy.trees import propose_particles, tree_to_dnf


def _random_case(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray, np.ndarray, int]:
    n, m = int(rng.integers(5, 80)), int(rng.integers(1, 12))
    X = rng.random((n, m)) < rng.random(m)
    y = rng.random(n) < 0.4
    w = rng.integers(1, 1000, n) / 7.0
    return X, y, w, m


def _leaf_sizes(tree: BooleanTree, X: np.ndarray) -> np.ndarray:
    node = np.zeros(len(X), dtype=np.intp)
    for _ in range(tree.node_count):
        inner = tree.children_left[node] != -1
        rows = np.flatnonzero(inner)
        at = node[rows]
        node[rows] = np.where(
            X[rows, tree.feature[at]], tree.children_right[at], tree.children_left[at]
        )
    return np.bincount(node, minlength=tree.node_count)[tree.children_left == -1]


@pytest.mark.parametrize(("min_samples_leaf", "max_depth"), [(1, None), (2, None), (1, 3)])
def test_the_same_tree_as_scikit_learn_wherever_no_tie_decides(
    min_samples_leaf: int, max_depth: int | None
) -> None:
    """Where neither learner's seeds change its tree (no tie decides a split), both grow the
    same tree. Ties are common on small Boolean data, so a good share of cases is compared."""
    rng = np.random.default_rng(7)
    compared = 0
    for _ in range(150):
        X, y, w, m = _random_case(rng)
        options = {"min_samples_leaf": min_samples_leaf, "max_depth": max_depth}
        theirs = {
            tree_to_dnf(
                DecisionTreeClassifier(random_state=s, **options).fit(
                    X.astype(np.float32), y, sample_weight=w
                ),
                range(m),
            )
            for s in range(6)
        }
        ours = {tree_to_dnf(t, range(m)) for t in grow_trees(X, y, w, [m], range(6), **options)}
        if len(theirs) == 1 and len(ours) == 1:
            compared += 1
            assert ours == theirs
    assert compared >= 60


def test_trees_grown_together_are_the_trees_grown_alone() -> None:
    rng = np.random.default_rng(3)
    for _ in range(20):
        X, y, w, m = _random_case(rng)
        widths = sorted({1, max(1, m // 2), m})
        together = grow_trees(X, y, w, widths, [0, 1, 2])
        alone = [grow_trees(X, y, w, [k], [s])[0] for k in widths for s in (0, 1, 2)]
        assert [tree_to_dnf(t, range(m)) for t in together] == [
            tree_to_dnf(t, range(m)) for t in alone
        ]


def test_rows_order_and_weight_scale_do_not_change_a_tree() -> None:
    rng = np.random.default_rng(11)
    for _ in range(20):
        X, y, w, m = _random_case(rng)
        perm = rng.permutation(len(y))
        base = [tree_to_dnf(t, range(m)) for t in grow_trees(X, y, w, [m], [0, 1])]
        moved = [
            tree_to_dnf(t, range(m)) for t in grow_trees(X[perm], y[perm], w[perm], [m], [0, 1])
        ]
        scaled = [tree_to_dnf(t, range(m)) for t in grow_trees(X, y, 1000.0 * w, [m], [0, 1])]
        assert base == moved == scaled


def test_a_tree_predicts_what_its_rule_says_and_keeps_its_bounds() -> None:
    rng = np.random.default_rng(5)
    for _ in range(30):
        X, y, w, m = _random_case(rng)
        for msl, depth in ((1, None), (3, None), (1, 2)):
            (tree,) = grow_trees(X, y, w, [m], [4], min_samples_leaf=msl, max_depth=depth)
            assert np.array_equal(tree.predict(X), tree_to_dnf(tree, range(m)).evaluate(X))
            assert _leaf_sizes(tree, X).min() >= msl
            if depth is not None:
                assert tree.get_depth() <= depth


def test_an_unlimited_tree_separates_every_example_it_can() -> None:
    rng = np.random.default_rng(2)
    X = rng.random((60, 8)) < 0.5
    y = rng.random(60) < 0.5
    (tree,) = grow_trees(X, y, np.ones(60), [8], [0])
    # Every leaf is pure unless its rows are identical (no column can split them).
    node_rows = tree.predict(X) == y
    identical = {tuple(r) for r in X[~node_rows]}
    for row in identical:
        same = (np.array(row) == X).all(axis=1)
        assert len(set(y[same])) == 2


def test_seeds_break_ties_between_identical_columns() -> None:
    X = np.array([[1, 1, 0], [1, 1, 1], [0, 0, 1], [0, 0, 0]], dtype=bool)
    y = np.array([True, True, False, False])
    picked = {tree_to_dnf(t, range(3)) for t in grow_trees(X, y, np.ones(4), [3], range(16))}
    assert picked == {
        tree_to_dnf(t, range(3)) for t in grow_trees(X, y, np.ones(4), [2], range(16))
    }
    assert len(picked) == 2  # column 0 or its copy, column 1


def test_integer_weights_sum_exactly() -> None:
    w = np.array([0.1, 0.2, 0.3, 1e-3, 7.0])
    wi = integer_weights(w)
    assert np.all(wi == np.rint(wi)) and wi.sum() < 2.0**53
    assert np.allclose(wi / wi.sum(), w / w.sum(), atol=1e-11)
    with pytest.raises(ValueError):
        integer_weights(np.zeros(3))


def test_bad_settings_are_refused() -> None:
    X, y = np.eye(4, dtype=bool), np.array([True, False, True, False])
    with pytest.raises(InvalidSettingsError):
        grow_trees(X, y, np.ones(4), [5], [0])
    with pytest.raises(InvalidSettingsError):
        grow_trees(X, y, np.ones(4), [4], [0], min_samples_leaf=0)
    with pytest.raises(InvalidSettingsError):
        grow_trees(X, y, np.ones(4), [4], [0], max_depth=0)
    with pytest.raises(InvalidSettingsError):
        grow_trees(X, y, np.ones(4), [4], [-1])
    with pytest.raises(InvalidSettingsError):
        propose_particles(X, y, np.ones(4), [0, 1], learner="xgboost")


def test_both_learners_propose_the_rule_where_no_tie_decides() -> None:
    rng = np.random.default_rng(0)
    X = rng.random((300, 10)) < 0.5
    y = X[:, 2] & ~X[:, 7]
    w = rng.random(300) + 0.5
    order = list(range(10))
    options = {"prefix_sizes": [10], "cut_depth": 0, "seeds": (0, 1, 2)}
    ours = propose_particles(X, y, w, order, learner="cart", **options)
    theirs = propose_particles(X, y, w, order, learner="sklearn", **options)
    assert ours == theirs
    assert len(ours) == 1 and ours[0].evaluate(X).tolist() == y.tolist()
