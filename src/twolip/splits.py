"""The instance splits every experiment learns from and evaluates on, named once.

Demonstrations come from the canonical training instances; the held-out canonical instances
and freshly generated ones (from a fixed seed, so every run faces the same) measure success.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Literal

from twolip.settings_checks import check_choice

if TYPE_CHECKING:  # the command line's parser reads this module's seed without numpy
    from twolip.games import CodeGrid, Game

TRAIN_POOL: tuple[int, ...] = tuple(range(10))
"""Canonical instances demonstrations are drawn from (the paper's protocol)."""
TEST_SPLIT: tuple[int, ...] = tuple(range(10, 20))
"""Held-out canonical instances."""
GENERATED_SEED = 2026
"""Seed of the generated held-out instances (fixed, so every run faces the same ones)."""


@dataclass(frozen=True)
class Split:
    """Instances to evaluate on: ``name`` is train, test or generated; ``label`` is for people."""

    name: str
    label: str
    ids: list[int]
    codes: list[CodeGrid]


def canonical_split(game: Game, name: Literal["train", "test"]) -> Split:
    """The canonical training instances 0-9 or the held-out ones 10-19 (any other name is
    refused: a misspelt "train" must not evaluate on the test instances)."""
    check_choice("canonical split", name, ("train", "test"))
    canonical = game.canonical_codes()
    ids = list(TRAIN_POOL if name == "train" else TEST_SPLIT)
    label = f"{name} (canonical {ids[0]}-{ids[-1]})"
    return Split(name, label, ids, [canonical[i] for i in ids])


def generated_split(
    game: Game, n: int, seed: int = GENERATED_SEED, scale: tuple[float, float] | None = None
) -> Split:
    """``n`` freshly generated instances, numbered 0..n-1; ``scale`` as in
    :meth:`~twolip.games.Game.generate_codes` (None: the generator's own sizes)."""
    import numpy as np  # here, not above: see the imports

    codes = game.generate_codes(n, np.random.default_rng(seed), scale)
    label = f"generated ({n}, seed {seed})"
    if scale is not None:
        lo, hi = game.side_range(scale)
        label = f"generated ({n}, seed {seed}, longer side {lo}..{hi})"
    return Split("generated", label, list(range(n)), codes)


def evaluation_splits(
    game: Game,
    generated: int,
    seed: int = GENERATED_SEED,
    scale: tuple[float, float] | None = None,
) -> list[Split]:
    """Train, test and (when ``generated`` > 0) generated instances, in that order; ``scale``
    sizes the generated ones as in :func:`generated_split`."""
    splits = [canonical_split(game, "train"), canonical_split(game, "test")]
    if generated > 0:
        splits.append(generated_split(game, generated, seed, scale))
    return splits
