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


def group_sums(
    values: np.ndarray,
    groups: npt.NDArray[np.int64],
    n_groups: int,
    weights: np.ndarray,
    rows: npt.NDArray[np.int64] | None = None,
) -> np.ndarray:
    """``(n_groups, columns)``: per group ``g``, the sum of ``weights[i] * values[rows[i]]``
    over the items ``i`` with ``groups[i] == g`` (``rows`` default: item ``i`` is row ``i``),
    in ``values``' dtype; zero for a group without items.

    Items are summed in their order within each group; on integer data below the dtype's exact
    range (counts, 0/1 columns) any order gives the same sums. Columns go a slice at a time,
    so the weighted copy stays small whatever the width.
    """
    values = np.asarray(values)
    width = values.shape[1]
    n = len(groups)
    out = np.zeros((n_groups, width), dtype=values.dtype)
    if n == 0 or width == 0:
        return out
    order = np.argsort(groups, kind="stable")
    present, starts = np.unique(groups[order], return_index=True)
    picked = order if rows is None else np.asarray(rows)[order]
    w = np.asarray(weights)[order, None].astype(values.dtype)
    step = max(1, (1 << 22) // n)
    for lo in range(0, width, step):
        part = values[picked, lo : lo + step] * w
        out[present, lo : lo + step] = np.add.reduceat(part, starts, axis=0)
    return out
