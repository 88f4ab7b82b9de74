"""pack_rows is np.packbits(X, axis=0), on every shape, including the empty and ragged ones."""

from __future__ import annotations

import numpy as np
from hypothesis import given
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from twolip.bitpack import pack_rows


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
