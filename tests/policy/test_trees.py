"""Tree-to-DNF conversion and LPP-style particle proposals."""

from __future__ import annotations

import numpy as np
import pytest
from sklearn.tree import DecisionTreeClassifier

from twolip.features.collisions import r_star
from twolip.policy.dnf import DNF, FALSE, TRUE
from twolip.policy.trees import (
    balanced_weights,
    default_prefix_sizes,
    propose_particles,
    tree_to_dnf,
)


def noisy_data(rng: np.random.Generator, n: int, m: int) -> tuple[np.ndarray, np.ndarray]:
    X = rng.random((n, m)) < 0.4
    y = (X[:, 0] & ~X[:, 1]) | (X[:, 2] & X[:, 3])
    y ^= rng.random(n) < 0.15
    return X, y


@pytest.mark.parametrize("mode", ["plain", "balanced", "weighted", "shallow"])
def test_tree_to_dnf_agrees_with_predict(mode: str) -> None:
    rng = np.random.default_rng(0)
    for trial in range(15):
        X, _ = noisy_data(rng, 120, 6)
        X = X[rng.integers(0, 120, 200)]  # duplicated rows: mixed leaves and exact ties
        y = rng.random(200) < 0.5
        cols = rng.permutation(10)[:6]
        kwargs: dict = {"random_state": trial}
        weights = None
        if mode == "balanced":
            kwargs["class_weight"] = "balanced"
        elif mode == "weighted":
            weights = rng.integers(1, 4, 200).astype(float)
        elif mode == "shallow":
            kwargs["max_depth"] = 2
        tree = DecisionTreeClassifier(**kwargs).fit(X, y, sample_weight=weights)
        d = tree_to_dnf(tree, cols.tolist())
        assert d == DNF(d.clauses)  # already canonical
        wide = np.zeros((len(X), 10), dtype=bool)
        wide[:, cols] = X
        assert np.array_equal(d.evaluate(wide), tree.predict(X).astype(bool))
        Z = rng.random((300, 6)) < 0.5
        wideZ = np.zeros((300, 10), dtype=bool)
        wideZ[:, cols] = Z
        assert np.array_equal(d.evaluate(wideZ), tree.predict(Z).astype(bool))


def test_tied_leaf_is_negative_like_predict() -> None:
    X = np.array([[0], [0], [1], [1]], dtype=bool)
    y = np.array([0, 1, 1, 1], dtype=bool)
    tree = DecisionTreeClassifier(random_state=0).fit(X, y)
    assert tree.predict([[0]])[0] == 0  # the 1-1 tie goes to classes_[0]
    assert tree_to_dnf(tree, [7]) == DNF((((7, True),),))


def test_all_positive_subtree_becomes_one_clause() -> None:
    # Under f0 the tree still splits on f1 (it lowers impurity), but both sides are positive.
    X = np.array([[0, 0], [0, 1], [1, 1], [1, 1], [1, 1], [1, 0], [1, 0], [1, 0]], dtype=bool)
    y = np.array([0, 0, 1, 1, 1, 1, 1, 0], dtype=bool)
    tree = DecisionTreeClassifier(random_state=0).fit(X, y)
    assert tree.get_depth() == 2
    assert tree_to_dnf(tree, [0, 1]) == DNF((((0, True),),))


def test_truncated_tree_reads_the_node_at_the_cut() -> None:
    rng = np.random.default_rng(5)
    X, y = noisy_data(rng, 300, 6)
    tree = DecisionTreeClassifier(random_state=0).fit(X, y)
    t = tree.tree_
    positive = t.value[:, 0, 1] > t.value[:, 0, 0]
    paths = tree.decision_path(X).toarray().astype(bool)  # node ids grow along a path
    assert tree.get_depth() > 3
    for d in range(tree.get_depth() + 2):
        want = [positive[np.flatnonzero(p)[min(d, p.sum() - 1)]] for p in paths]
        assert tree_to_dnf(tree, range(6), depth=d).evaluate(X).tolist() == want
    assert tree_to_dnf(tree, range(6), depth=tree.get_depth()) == tree_to_dnf(tree, range(6))


def test_single_class_and_constant_trees() -> None:
    X = np.array([[0], [1]], dtype=bool)
    assert tree_to_dnf(DecisionTreeClassifier().fit(X, [True, True]), [0]) == TRUE
    assert tree_to_dnf(DecisionTreeClassifier().fit(X, [False, False]), [0]) == FALSE
    with pytest.raises(ValueError, match="Boolean labels"):
        tree_to_dnf(DecisionTreeClassifier().fit(X, [2, 3]), [0])


def test_default_prefix_sizes_cover_the_full_set() -> None:
    assert default_prefix_sizes(0) == []
    assert default_prefix_sizes(1) == [1]
    assert default_prefix_sizes(2) == [1, 2]
    assert default_prefix_sizes(8) == [1, 2, 3, 5, 8]
    assert default_prefix_sizes(10) == [1, 2, 3, 5, 10]
    assert default_prefix_sizes(2000)[-3:] == [610, 987, 2000]
    for m in range(1, 300):
        sizes = default_prefix_sizes(m)
        assert sizes[-1] == m
        assert sizes == sorted(set(sizes))
        assert len(sizes) == 1 or 1.5 * sizes[-2] <= m


def test_balanced_weights_give_each_class_half() -> None:
    y = np.array([1, 0, 0, 0, 0], dtype=bool)
    w = np.array([1.0, 0.25, 0.25, 0.25, 0.5])
    b = balanced_weights(y, w)
    assert b[y].sum() == pytest.approx(b[~y].sum()) == pytest.approx(w.sum() / 2)
    assert b[1] / b[4] == pytest.approx(0.5)


def test_the_last_feature_is_offered() -> None:
    # The reference code never offered the last <= 9 columns to a tree.
    rng = np.random.default_rng(1)
    X = rng.random((300, 13)) < 0.5
    y = X[:, 12].copy()
    particles = propose_particles(X, y, np.ones(300), list(range(13)))
    assert DNF((((12, True),),)) in particles


def test_particles_use_original_indices_and_best_prior_copy() -> None:
    rng = np.random.default_rng(2)
    X = rng.random((200, 6)) < 0.5
    X[:, 5] = X[:, 2]  # a duplicate of the rule's feature with a better prior
    X[:, 4] = True  # constant
    y = X[:, 2] & ~X[:, 0]
    order = [5, 4, 0, 3, 1, 2]
    particles = propose_particles(X, y, np.ones(200), order)
    assert particles, "expected some particles"
    assert all(2 not in p.features and 4 not in p.features for p in particles)
    assert DNF((((0, False), (5, True)),)) in particles
    assert len(set(particles)) == len(particles)


def test_proposals_are_deterministic_and_fit_separable_data() -> None:
    rng = np.random.default_rng(3)
    X, _ = noisy_data(rng, 400, 8)
    X = X[rng.integers(0, 400, 600)]  # duplicated rows exercise the row merge
    y = rng.random(600) < 0.5
    w = rng.uniform(0.1, 2.0, 600)
    order = rng.permutation(8).tolist()
    a = propose_particles(X, y, w, order, seeds=(0, 1))
    b = propose_particles(X, y, w, order, seeds=(0, 1))
    assert a == b
    one = propose_particles(X, y, w, order, prefix_sizes=[8], seeds=(0,), cut_depth=0)
    assert len(one) == 1
    cuts = propose_particles(X, y, w, order, prefix_sizes=[8], seeds=(0,))
    assert cuts[0] == one[0]
    assert len(cuts) > 1
    # Collision-free data (R* = 0): an unbounded tree on the full prefix fits it exactly.
    Xc, yc = X[:200], X[:200, 0] ^ X[:200, 5]
    assert r_star(Xc, yc) == 0.0
    clean = propose_particles(
        Xc, yc, np.ones(200), order, prefix_sizes=[8], seeds=(0,), cut_depth=0
    )
    assert np.array_equal(clean[0].evaluate(Xc), yc)


def test_the_rules_do_not_depend_on_the_threads_that_grow_them() -> None:
    rng = np.random.default_rng(11)
    X = rng.random((500, 40)) < 0.3
    y = (X[:, 3] & ~X[:, 17]) | (rng.random(500) < 0.05)  # noisy: deep, tie-prone trees
    w = rng.uniform(0.5, 1.5, 500)
    order = rng.permutation(40).tolist()
    one = propose_particles(X, y, w, order, threads=1)
    assert propose_particles(X, y, w, order, threads=3) == one  # same rules, same order
    assert propose_particles(X, y, w, order, threads=8, balance="both") == propose_particles(
        X, y, w, order, threads=1, balance="both"
    )


def test_merged_rows_give_the_same_rule_as_sklearn_on_all_rows() -> None:
    rng = np.random.default_rng(4)
    base = rng.random((40, 5)) < 0.5
    X = base[rng.integers(0, 40, 400)]
    y = base[rng.integers(0, 40, 400), 0] & X[:, 1]
    y ^= rng.random(400) < 0.1
    w = np.ones(400)
    got = propose_particles(X, y, w, [0, 1, 2, 3, 4], prefix_sizes=[5], seeds=(0,))[0]  # full tree
    tree = DecisionTreeClassifier(random_state=0).fit(X, y, sample_weight=balanced_weights(y, w))
    assert np.array_equal(got.evaluate(X), tree.predict(X).astype(bool))


def test_degenerate_inputs() -> None:
    X = np.ones((4, 3), dtype=bool)
    y = np.array([1, 0, 1, 0], dtype=bool)
    assert propose_particles(X, y, np.ones(4), [0, 1, 2]) == [FALSE, TRUE]
    assert propose_particles(X, y, np.ones(4), []) == [FALSE, TRUE]
    with pytest.raises(ValueError, match="order"):
        propose_particles(X, y, np.ones(4), [0, 3])
    with pytest.raises(ValueError, match="more than once"):
        propose_particles(X, y, np.ones(4), [0, 0])
    with pytest.raises(ValueError, match="prefix sizes"):
        propose_particles(X, y, np.ones(4), [0, 1], prefix_sizes=[3])
    with pytest.raises(ValueError, match="weights"):
        propose_particles(X, y, np.zeros(4), [0, 1])
    with pytest.raises(ValueError, match="empty"):
        propose_particles(X[:0], y[:0], np.ones(0), [0])
