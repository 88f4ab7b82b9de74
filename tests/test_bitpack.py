"""pack_rows is np.packbits(X, axis=0), on every shape, including the empty and ragged ones."""

from __future__ import annotations

import numpy as np
from hypothesis import given
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from twolip.bitpack import pack_rows, transpose_packed


@given(
    arrays(
        np.bool_,
        st.tuples(st.integers(0, 40), st.integers(0, 12)),
    )
)
def test_pack_rows_is_packbits_down_the_rows(X: np.ndarray) -> None:
    out = pack_rows(X)
    assert out.dtype == np.uint8
    assert np.array_equal(out, np.packbits(X, axis=0))


def test_pack_rows_reads_any_memory_order() -> None:
    X = np.random.default_rng(0).random((29, 7)) < 0.5
    assert np.array_equal(pack_rows(np.asfortranarray(X)), np.packbits(X, axis=0))
    assert np.array_equal(pack_rows(X[:, ::2]), np.packbits(X[:, ::2], axis=0))


def test_filtering_packed_columns_gives_the_matrix_verdicts() -> None:
    """The featurize step filters values packed by column as it filters the matrix: the same
    kept features, verdicts and kept columns."""
    from twolip.bitpack import PackedColumns
    from twolip.features.filtering import filter_features
    from twolip.features.library import FeatureLibrary, dsl_feature

    rng = np.random.default_rng(3)
    base = rng.random((37, 6)) < 0.4
    X = np.concatenate([base, base[:, :2], np.zeros((37, 1), bool), np.ones((37, 1), bool)], 1)
    lib = FeatureLibrary(
        [dsl_feature(f"at_action_cell(cell_is_value('t{j}'))", -1.0, j) for j in range(10)]
    )
    packed = PackedColumns(pack_rows(X).T.copy(), 37)
    assert packed.shape == X.shape
    assert np.array_equal(packed.ones(), X.sum(axis=0))
    errors = [None] * 10
    kept, verdicts = filter_features(lib, X, errors)
    assert (kept, verdicts) == filter_features(lib, packed, errors)
    assert len(kept) == 6  # two twins and two constants dropped
    assert np.array_equal(packed.columns(kept), X[:, kept])
    assert packed.columns(kept).flags.c_contiguous


@given(
    arrays(
        np.bool_,
        st.tuples(st.integers(0, 40), st.integers(0, 30)),
    )
)
def test_transpose_packed_repacks_along_the_other_axis(B: np.ndarray) -> None:
    out = transpose_packed(np.packbits(B, axis=1), B.shape[1])
    assert out.dtype == np.uint8
    assert np.array_equal(out, np.packbits(B.T, axis=1))
