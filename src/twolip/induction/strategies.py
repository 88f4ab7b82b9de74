"""The guided search strategies, a registry: ``twolip learn`` runs each named one and keeps the
library that best predicts held-out demonstrations (see :mod:`twolip.induction.portfolio`)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from twolip.errors import InvalidSettingsError
from twolip.settings_checks import check_distinct


@dataclass(frozen=True)
class Strategy:
    """How a guided proposer repairs: programs added per round, how many of the posterior's
    best rules lend their programs to the screening (0: greedy splitting alone), and the
    library it starts from (None: the token library; N: the grammar's first N programs), plus
    whole program families (:data:`twolip.features.dsl.families.FAMILIES`)."""

    name: str
    per_round: int
    screen_particles: int
    about: str
    initial: int | None = None
    families: tuple[str, ...] = ()


STRATEGIES: dict[str, Strategy] = {
    s.name: s
    for s in (
        Strategy(
            "screen-map-1000-all",
            2,
            1,
            "screen-map from the grammar's first 1000 programs with every family: rays, "
            "rotations, the game's symmetries, patterns, counts, the nearest of a kind and "
            "counts along a line",
            1000,
            ("rays", "rotations", "symmetries", "patterns", "counts", "nearest", "lines"),
        ),
        Strategy("split", 4, 0, "greedy bucket splitting alone"),
        Strategy("screen-map", 2, 1, "splitting plus the programs of the posterior's best rule"),
        Strategy("screen-map-wide", 2, 1, "screen-map from the grammar's first 500 programs", 500),
    )
}
"""The strategies the product runs: the default, and the three it runs beside above 5
demonstrations. Others (the arms of a study) are added with :func:`register_strategy`."""


def register_strategy(strategy: Strategy, *, replace: bool = False) -> Strategy:
    """Add ``strategy`` to :data:`STRATEGIES` under its name, so settings and ``--strategies``
    can name it (a study's arms, a plug-in's search); a name already taken is refused unless
    ``replace``."""
    if not isinstance(strategy, Strategy):
        raise InvalidSettingsError(f"expected a Strategy, got {type(strategy).__name__}")
    if strategy.name in STRATEGIES and not replace and STRATEGIES[strategy.name] != strategy:
        raise InvalidSettingsError(
            f"a strategy named {strategy.name!r} exists; pass replace=True to replace it"
        )
    STRATEGIES[strategy.name] = strategy
    return strategy


DEFAULT_STRATEGIES = ("screen-map-1000-all",)
"""The strategies run when none are named: the guided search from the grammar's first 1000
programs with every program family. Chosen by leave-one-task-out over the paper's five tasks
and the development suite, on generated layouts (``studies/loto.py``;
``studies/results/loto_regimes.md``), over the choice by number of demonstrations it
replaces (two strategies tuned on the paper's tasks for 1 and for 2-5 demonstrations); its
line family likewise (``studies/results/line_counts.md``)."""

MANY_DEMO_STRATEGIES = ("screen-map-1000-all", "split", "screen-map", "screen-map-wide")
"""With more than ``LearnSettings.few_shot_max_demos`` demonstrations, the default strategy
and the three the paper's tasks were tuned with, the held-out demonstrations choosing among
their libraries (ties: the default's). Alone at 10 demonstrations the default loses
ReachForTheStar (0.90 to 0.52 of generated layouts, ``studies/results/regimes.csv``), which
the held-out choice keeps (0.90, ``studies/results/port10.csv``) while the suite's tasks keep
the default's library."""


def default_strategies(num_demos: int, few_shot_max_demos: int) -> tuple[str, ...]:
    """The strategies run when none are named: :data:`DEFAULT_STRATEGIES`, or above
    ``few_shot_max_demos`` demonstrations :data:`MANY_DEMO_STRATEGIES`."""
    return MANY_DEMO_STRATEGIES if num_demos > few_shot_max_demos else DEFAULT_STRATEGIES


def check_strategies(names: Sequence[str]) -> tuple[str, ...]:
    """``names`` as a tuple if it is a non-empty list of :data:`STRATEGIES`; else
    :class:`~twolip.errors.InvalidSettingsError`."""
    unknown = [n for n in names if n not in STRATEGIES]
    if unknown or not names:
        raise InvalidSettingsError(
            f"guided strategies must be a non-empty list of {', '.join(STRATEGIES)}; "
            f"got {', '.join(names) or 'none'}"
        )
    return tuple(check_distinct("guided strategy", names))
