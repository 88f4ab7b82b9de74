"""Weighted column sums counted per weight class are exactly the float product's, on any rows;
weights that are not a few whole numbers get no classes, so callers keep the product."""

from __future__ import annotations

import numpy as np

from twolip.policy.weighted_sums import WeightClasses, class_column_sums


def test_sums_per_class_equal_the_float_product_bit_for_bit() -> None:
    rng = np.random.default_rng(7)
    for n, m in ((300, 40), (2000, 7), (65, 129)):
        X = rng.random((n, m)) < rng.random()
        w = rng.integers(1, 9, n).astype(np.float64)
        y = rng.random(n) < 0.3
        V = np.stack([np.ones(n), w, w * y])
        classes = WeightClasses.of(V)
        assert classes is not None and len(classes.values) <= 16
        for size in (n, n // 2, min(n, 70)):
            rows = np.sort(rng.choice(n, size, replace=False))
            for width in (None, m // 2 + 1):
                cols = m if width is None else width
                want = V[:, rows] @ X[rows, :cols].astype(np.float64)
                got = class_column_sums(X, rows, classes, width)
                assert got.shape == want.shape and np.array_equal(got, want)


def test_weights_that_are_not_few_whole_numbers_get_no_classes() -> None:
    rng = np.random.default_rng(8)
    assert WeightClasses.of(np.stack([np.ones(50), rng.random(50)])) is None  # fractions
    assert WeightClasses.of(np.stack([np.arange(200.0)])) is None  # too many classes
    assert WeightClasses.of(np.stack([-np.ones(5)])) is None  # negative
    assert WeightClasses.of(np.zeros((2, 0))) is None  # no rows
