"""Feature filtering (paper Section 3.4): every feature gets a verdict with its reason.

A feature is rejected when it fails to compile, breaks the sandbox rules, raises or times out on
an example, returns a non-Boolean, is constant on the dataset, or duplicates the column of a
feature kept before it: the twin first in library order survives, whatever its prior (the
guided proposer appends its families' programs after the grammar's, so its library is not in
prior order; learned models depend on which twin is kept, so the rule stays).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from twolip.bitpack import PackedColumns, pack_rows
from twolip.errors import InvalidSettingsError
from twolip.features.library import FeatureLibrary


@dataclass(frozen=True)
class Verdict:
    feature_id: str
    kept: bool
    reason: str

    def __str__(self) -> str:
        return f"{self.feature_id}\t{'kept' if self.kept else 'rejected'}\t{self.reason}"


def filter_features(
    library: FeatureLibrary,
    X: npt.NDArray[np.bool_] | PackedColumns,
    errors: Sequence[str | None],
    *,
    existing: npt.NDArray[np.bool_] | None = None,
) -> tuple[list[int], list[Verdict]]:
    """Indices of the kept features (in library order) and one verdict per feature.

    ``X`` holds the features' values (examples x features), as a matrix or packed by column.
    ``existing`` holds columns of an already-accepted library that new features must not
    duplicate (the repair loop uses it).
    """
    n, m = X.shape
    if len(library) != m or len(errors) != m:
        raise InvalidSettingsError(
            f"library has {len(library)} features, X has {m} columns, {len(errors)} errors"
        )
    if isinstance(X, PackedColumns):
        packed, ones_per_col = X.packed, X.ones()
    else:
        packed = pack_rows(X).T  # one row of bytes per feature column
        ones_per_col = np.count_nonzero(X, axis=0)
    seen: dict[bytes, str] = {}
    if existing is not None:
        for j, col in enumerate(pack_rows(existing).T):
            seen.setdefault(col.tobytes(), f"existing column {j}")
    kept: list[int] = []
    verdicts: list[Verdict] = []
    for j, feature in enumerate(library):
        err = errors[j]
        if err is not None:
            verdicts.append(Verdict(feature.id, False, err))
            continue
        ones = int(ones_per_col[j])
        if ones in (0, n):
            verdicts.append(
                Verdict(feature.id, False, f"constant: always {ones == n} on the {n} examples")
            )
            continue
        key = packed[j].tobytes()
        twin = seen.get(key)
        if twin is not None:
            verdicts.append(Verdict(feature.id, False, f"duplicates {twin} on the dataset"))
            continue
        seen[key] = feature.id
        kept.append(j)
        verdicts.append(Verdict(feature.id, True, f"fires on {ones} of {n} examples"))
    return kept, verdicts
