"""The featurize step, written once: a library evaluated on a dataset, filtered with a verdict
for every feature offered, and its collisions measured.

The learner, the repair loop's initial library and each repair round all go through here, so
every path evaluates, filters and measures the same way.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from twolip.bitpack import PackedColumns
from twolip.data import ContrastiveDataset
from twolip.features.collisions import CollisionReport, find_collisions
from twolip.features.engine import FeatureEngine, with_prior
from twolip.features.filtering import Verdict, filter_features
from twolip.features.library import Feature, FeatureLibrary
from twolip.games import Game

BoolMatrix = npt.NDArray[np.bool_]
Values = BoolMatrix | PackedColumns
"""Features' values on a dataset (examples x features): a matrix, or packed by column."""


@dataclass
class Featurized:
    """A library evaluated and filtered on a dataset."""

    library: FeatureLibrary
    """The kept features, in the order offered (of two twins, the first offered)."""
    X: BoolMatrix
    """Their values on the dataset (examples x kept features)."""
    verdicts: list[Verdict]
    """One per feature offered, kept or not, with the reason."""
    collisions: CollisionReport


@dataclass
class Extension:
    """New features offered to a featurized library."""

    verdicts: list[Verdict]
    """One per new feature."""
    added: list[str]
    """Ids of the new features that survived filtering."""
    extended: Featurized | None
    """The library with the survivors appended and its collisions; None when none survived."""


def evaluate_features(
    game: Game,
    data: ContrastiveDataset,
    features: Sequence[Feature],
    *,
    workers: int = 2,
) -> tuple[FeatureLibrary, BoolMatrix, list[str | None]]:
    """The features (priors filled in), their values on ``data`` and, per feature, why it could
    not be evaluated."""
    with FeatureEngine(game, FeatureLibrary(features), workers=workers) as engine:
        X, errors = engine.matrix(data)
        return engine.library, X, errors


def _values(
    game: Game,
    data: ContrastiveDataset,
    features: Sequence[Feature],
    workers: int,
    values: Values | None,
) -> tuple[FeatureLibrary, Values, list[str | None]]:
    """As :func:`evaluate_features`, unless the caller already computed the values (the guided
    search evaluates its whole program pool once): then only the priors are filled in."""
    if values is None:
        return evaluate_features(game, data, features, workers=workers)
    library = FeatureLibrary([with_prior(f, game) for f in features])
    return library, values, [None] * len(features)


def featurize(
    game: Game,
    data: ContrastiveDataset,
    features: Sequence[Feature],
    *,
    workers: int = 2,
    values: Values | None = None,
) -> Featurized:
    """Evaluate ``features`` on ``data``, drop the rejected ones, and measure collisions."""
    library, evaluated, errors = _values(game, data, features, workers, values)
    kept, verdicts = filter_features(library, evaluated, errors)
    X = _kept_columns(evaluated, kept)
    return Featurized(library.subset(kept), X, verdicts, find_collisions(X, data.y))


def _kept_columns(values: Values, kept: list[int]) -> BoolMatrix:
    """Columns ``kept`` of ``values`` as a row-major matrix."""
    if isinstance(values, PackedColumns):
        return values.columns(kept)
    return values[:, kept]


def extend(
    current: Featurized,
    game: Game,
    data: ContrastiveDataset,
    features: Sequence[Feature],
    *,
    workers: int = 2,
    values: Values | None = None,
) -> Extension:
    """Offer ``features`` to ``current``: they are filtered against its columns too (a new
    feature that duplicates a kept one is rejected), and the survivors appended."""
    library, X_new, errors = _values(game, data, features, workers, values)
    kept, verdicts = filter_features(library, X_new, errors, existing=current.X)
    if not kept:
        return Extension(verdicts, [], None)
    X = np.concatenate([current.X, _kept_columns(X_new, kept)], axis=1)
    survivors = library.subset(kept)
    extended = Featurized(
        FeatureLibrary([*current.library, *survivors]),
        X,
        [*current.verdicts, *verdicts],
        find_collisions(X, data.y),
    )
    return Extension(verdicts, [f.id for f in survivors], extended)
