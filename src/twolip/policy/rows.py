"""The rows the posterior sees: examples merged where trees, likelihoods and priors cannot
tell them apart, their weights summed."""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from twolip.features.collisions import bucket_ids


def aggregate_rows(
    X: npt.NDArray[np.bool_], y: npt.NDArray[np.bool_], w: npt.NDArray[np.float64]
) -> tuple[npt.NDArray[np.bool_], npt.NDArray[np.bool_], npt.NDArray[np.float64]]:
    """Merge examples with the same feature vector and label, summing their weights.

    Trees, likelihoods and priors only see (x, y, weight), so the merged data give the same
    posterior; on all-cells datasets it is often ten times smaller.
    """
    ids, _ = bucket_ids(np.concatenate([X, y[:, None]], axis=1))
    _, first, inverse = np.unique(ids, return_index=True, return_inverse=True)
    weights = np.bincount(inverse.ravel(), weights=w).astype(np.float64)
    return X[first], y[first], weights


def aggregate_state_rows(
    X: npt.NDArray[np.bool_],
    y: npt.NDArray[np.bool_],
    w: npt.NDArray[np.float64],
    groups: npt.NDArray[np.int64],
) -> tuple[
    npt.NDArray[np.bool_],
    npt.NDArray[np.bool_],
    npt.NDArray[np.float64],
    npt.NDArray[np.int64],
    npt.NDArray[np.float64],
]:
    """Merge examples of the same state with the same feature vector and label: rows, labels,
    summed weights, their state, and how many examples (cells) each row stands for."""
    ids, _ = bucket_ids(np.concatenate([X, y[:, None]], axis=1))
    key = ids.astype(np.int64) * (int(groups.max()) + 1) + groups
    _, first, inverse = np.unique(key, return_index=True, return_inverse=True)
    inverse = inverse.ravel()
    weights = np.bincount(inverse, weights=w).astype(np.float64)
    counts = np.bincount(inverse).astype(np.float64)
    return X[first], y[first], weights, groups[first], counts
