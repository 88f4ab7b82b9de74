"""Feature buckets, collisions and R* against brute force and naive implementations."""

from __future__ import annotations

import itertools
from collections import defaultdict

import numpy as np
import pytest

from twolip.features.collisions import Bucket, find_collisions, r_star


def random_case(rng: np.random.Generator, max_n: int = 14, max_m: int = 4) -> tuple:
    n = int(rng.integers(1, max_n + 1))
    m = int(rng.integers(0, max_m + 1))
    X = rng.random((n, m)) < rng.uniform(0.2, 0.8)
    y = rng.random(n) < rng.uniform(0.2, 0.8)
    return X, y


def brute_force_r_star(X: np.ndarray, y: np.ndarray) -> float:
    """Minimum error over every labeling of the distinct feature vectors (the definition)."""
    keys = [tuple(row) for row in X.tolist()]
    distinct = sorted(set(keys))
    best = len(y)
    for labels in itertools.product((False, True), repeat=len(distinct)):
        h = dict(zip(distinct, labels, strict=True))
        best = min(best, sum(h[k] != bool(t) for k, t in zip(keys, y, strict=True)))
    return best / len(y)


def naive_buckets(X: np.ndarray, y: np.ndarray) -> tuple[list[tuple[list[int], int, int]], int]:
    groups: dict[tuple[bool, ...], list[int]] = defaultdict(list)
    for i, row in enumerate(X.tolist()):
        groups[tuple(row)].append(i)
    mixed = []
    for rows in groups.values():
        pos = sum(bool(y[i]) for i in rows)
        neg = len(rows) - pos
        if pos and neg:
            mixed.append((rows, pos, neg))
    mixed.sort(key=lambda b: (-b[1] * b[2], b[0][0]))
    return mixed, len(groups)


def test_r_star_matches_brute_force() -> None:
    rng = np.random.default_rng(0)
    for _ in range(200):
        X, y = random_case(rng, max_m=3)
        assert r_star(X, y) == pytest.approx(brute_force_r_star(X, y))
        assert find_collisions(X, y).r_star == pytest.approx(r_star(X, y))


def test_buckets_match_naive_grouping() -> None:
    rng = np.random.default_rng(1)
    for _ in range(200):
        X, y = random_case(rng, max_n=40, max_m=5)
        report = find_collisions(X, y)
        mixed, n_buckets = naive_buckets(X, y)
        assert report.n_examples == len(y)
        assert report.n_buckets == n_buckets
        assert report.n_mixed == len(mixed)
        assert report.n_pairs == sum(p * q for _, p, q in mixed)
        got = [(b.rows.tolist(), b.n_pos, b.n_neg) for b in report.mixed]
        assert got == mixed


def test_adding_a_column_never_raises_r_star() -> None:
    rng = np.random.default_rng(2)
    for _ in range(300):
        X, y = random_case(rng, max_n=30, max_m=4)
        extra = rng.random((len(y), 1)) < 0.5
        assert r_star(np.hstack([X, extra]), y) <= r_star(X, y) + 1e-12


def test_a_separating_column_strictly_reduces_r_star() -> None:
    # Proposition 1: a feature that splits a mixed bucket by label lowers R*.
    X = np.zeros((4, 1), dtype=bool)
    y = np.array([True, False, False, True])
    assert r_star(X, y) == 0.5
    assert r_star(np.hstack([X, y[:, None]]), y) == 0.0


def test_wide_rows_group_like_numpy_unique() -> None:
    rng = np.random.default_rng(3)
    base = rng.random((50, 700)) < 0.1  # more than one packed byte per row, odd width
    X = base[rng.integers(0, 50, 2000)]
    y = rng.random(2000) < 0.3
    report = find_collisions(X, y)
    _, inverse = np.unique(X, axis=0, return_inverse=True)
    assert report.n_buckets == len(np.unique(inverse))
    for b in report.mixed:
        assert len(set(inverse.reshape(-1)[b.rows].tolist())) == 1
        assert b.n_pos == int(y[b.rows].sum())


def test_edge_cases() -> None:
    empty = find_collisions(np.zeros((0, 3), dtype=bool), np.zeros(0, dtype=bool))
    assert (empty.n_examples, empty.n_buckets, empty.n_mixed, empty.r_star) == (0, 0, 0, 0.0)
    no_features = find_collisions(np.zeros((5, 0), dtype=bool), np.array([1, 1, 0, 1, 0], bool))
    assert no_features.n_buckets == 1
    assert no_features.mixed == [Bucket(rows=np.arange(5), n_pos=3, n_neg=2)]
    assert no_features.r_star == pytest.approx(0.4)
    assert no_features.n_pairs == 6
    clean = find_collisions(np.eye(3, dtype=bool), np.array([1, 0, 1], bool))
    assert clean.mixed == []
    assert clean.r_star == 0.0


def test_bucket_rows_are_sorted_and_read_only() -> None:
    X = np.array([[1], [0], [1], [0], [1]], dtype=bool)
    y = np.array([1, 0, 0, 1, 1], dtype=bool)
    report = find_collisions(X, y)
    # {0, 2, 4}: 2 positives x 1 negative = 2 pairs; {1, 3}: 1 x 1 = 1 pair
    assert [b.rows.tolist() for b in report.mixed] == [[0, 2, 4], [1, 3]]
    assert [b.pairs for b in report.mixed] == [2, 1]
    with pytest.raises(ValueError):
        report.mixed[0].rows[0] = 7


def test_ties_in_pairs_rank_by_first_row() -> None:
    X = np.array([[1], [0], [0], [1]], dtype=bool)
    y = np.array([1, 1, 0, 0], dtype=bool)
    assert [b.rows.tolist() for b in find_collisions(X, y).mixed] == [[0, 3], [1, 2]]


def test_shape_errors() -> None:
    with pytest.raises(ValueError, match="2-D"):
        find_collisions(np.zeros(3, dtype=bool), np.zeros(3, dtype=bool))
    with pytest.raises(ValueError, match="shape"):
        find_collisions(np.zeros((3, 2), dtype=bool), np.zeros(2, dtype=bool))
