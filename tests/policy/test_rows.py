"""Group sums (twolip.policy.rows.group_sums) against a plain loop."""

from __future__ import annotations

import numpy as np

from twolip.policy.rows import group_sums


def test_group_sums_are_the_weighted_sums_of_each_groups_items() -> None:
    rng = np.random.default_rng(0)
    for _ in range(20):
        n, width, n_groups = int(rng.integers(0, 40)), int(rng.integers(1, 9)), 6
        values = rng.integers(0, 2, (15, width)).astype(np.float64)
        groups = rng.integers(0, n_groups - 1, n)  # the last group never has an item
        rows = rng.integers(0, 15, n)
        weights = rng.integers(1, 5, n).astype(np.float64)
        want = np.zeros((n_groups, width))
        for i in range(n):
            want[groups[i]] += weights[i] * values[rows[i]]
        got = group_sums(values, groups, n_groups, weights, rows=rows)
        assert np.array_equal(got, want)
        own = rng.integers(0, n_groups, 15)  # without rows: item i is row i
        want_own = np.zeros((n_groups, width))
        for i in range(15):
            want_own[own[i]] += 2.0 * values[i]
        assert np.array_equal(group_sums(values, own, n_groups, np.full(15, 2.0)), want_own)


def test_group_sums_go_a_slice_of_columns_at_a_time_on_wide_values() -> None:
    rng = np.random.default_rng(1)
    values = rng.integers(0, 2, (3000, 2000)).astype(np.float32)  # several slices of columns
    groups = rng.integers(0, 7, 3000)
    weights = rng.integers(1, 3, 3000)
    want = np.stack([(weights[groups == g, None] * values[groups == g]).sum(0) for g in range(7)])
    assert np.array_equal(group_sums(values, groups, 7, weights), want)
