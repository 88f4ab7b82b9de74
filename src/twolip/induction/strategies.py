"""The guided search strategies, a registry: ``twolip learn`` runs each named one and keeps the
library that best predicts held-out demonstrations (see :mod:`twolip.induction.portfolio`)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace

from twolip.errors import InvalidSettingsError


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
        Strategy("split", 4, 0, "greedy bucket splitting alone"),
        Strategy("screen-map", 2, 1, "splitting plus the programs of the posterior's best rule"),
        Strategy("screen-top3", 4, 3, "splitting plus the programs of the best three rules"),
        Strategy("split-wide", 4, 0, "greedy splitting from the grammar's first 500 programs", 500),
        Strategy(
            "screen-map-wide",
            2,
            1,
            "screen-map from the grammar's first 500 programs",
            500,
        ),
        Strategy(
            "screen-map-wide-rotations",
            2,
            1,
            "screen-map-wide plus the rotation family (a pattern seen from any side)",
            500,
            ("rotations",),
        ),
        Strategy(
            "screen-map-1000",
            2,
            1,
            "screen-map from the grammar's first 1000 programs",
            1000,
        ),
        Strategy(
            "screen-map-1000-rays",
            2,
            1,
            "screen-map-1000 plus the ray family (is a token anywhere along a line from one)",
            1000,
            ("rays",),
        ),
        Strategy(
            "screen-map-1000-rays-rotations",
            2,
            1,
            "screen-map-1000-rays plus the rotation family (a pattern seen from any side)",
            1000,
            ("rays", "rotations"),
        ),
        Strategy(
            "screen-map-1000-rays-rotations-mirrors",
            2,
            1,
            "screen-map-1000-rays-rotations plus the mirror family (a pattern seen from left or right)",
            1000,
            ("rays", "rotations", "mirrors"),
        ),
        Strategy(
            "screen-map-1000-rays-mirrors",
            2,
            1,
            "screen-map-1000-rays plus the mirror family (a pattern seen from left or right)",
            1000,
            ("rays", "mirrors"),
        ),
        Strategy(
            "screen-map-wide-rotations-mirrors",
            2,
            1,
            "screen-map-wide-rotations plus the mirror family (a pattern seen from left or right)",
            500,
            ("rotations", "mirrors"),
        ),
        Strategy(
            "screen-map-2000",
            2,
            1,
            "screen-map from the grammar's first 2000 programs (the oracle's library)",
            2000,
        ),
    )
}


def _plus_families(base: Strategy, families: tuple[str, ...], about: str) -> Strategy:
    """``base`` with ``families`` added to its own, named after them."""
    name = "-".join((base.name, *families))
    return replace(
        base, name=name, about=f"{base.name} plus {about}", families=base.families + families
    )


_CORNERS = "the corner family (a token on two adjacent sides of a cell)"
_MIRRORS = "the mirror family (a pattern seen from left or right)"
STRATEGIES.update(
    (s.name, s)
    for s in (
        _plus_families(STRATEGIES["screen-map-1000-rays-rotations"], ("corners",), _CORNERS),
        *(
            _plus_families(STRATEGIES[b], ("corners",), _CORNERS)
            for b in ("split", "screen-map", "screen-map-wide")
        ),
        *(
            _plus_families(
                STRATEGIES[b], ("corners", "mirrors"), f"{_CORNERS} and the mirror family"
            )
            for b in ("split", "screen-map", "screen-map-wide")
        ),
        *(
            _plus_families(STRATEGIES[b], ("mirrors",), _MIRRORS)
            for b in ("split", "screen-map", "screen-map-wide")
        ),
    )
)
"""Offered for study, not run by default (``results/study/README.md``, "Session 11" and
"Session 12")."""


DEFAULT_STRATEGIES = ("split", "screen-map", "screen-map-wide")
"""With more than ``LearnSettings.few_shot_max_demos`` demonstrations: every one runs and the
held-out check keeps the best library (10 demonstrations, 20 generated instances per task: 97
of 100, against 81 for ``screen-map-wide`` alone; ``results/study/strategy_alone_ten.csv``)."""

FEW_SHOT_STRATEGIES = ("screen-map-1000-rays-rotations",)
"""With 2-5 demonstrations (up to ``LearnSettings.few_shot_max_demos``):
``screen-map-1000-rays-rotations`` alone. Holding out one of 2-5 demonstrations is too noisy a
guide there: always taking ``screen-map-wide`` beat the held-out choice among the three
(``results/study/strategy_alone1.csv``, ``strategy_alone_fresh.csv``); starting it from 1000
programs instead of 500 beat that on three sets of generated instances (``strategy_start1.csv``,
``strategy_start_fresh.csv``, ``strategy_start_third.csv``; StopTheFall gains most), adding
the ray family to that start beat it on three more and tied on larger boards (``rays_*.csv``:
4627 vs 4554 and 4384 vs 4202 of 7500, 900 vs 874 and 871 vs 869 of 1500; Chase with 5
demonstrations and ReachForTheStar with 3 gain most), and adding the rotation family beat that
(``rotations_*.csv``: 5062 vs 4627 and 4856 vs 4384 of 7500; CheckmateTactic gains most). The
mirror family beside it trades tasks (``mirrors_*.csv``: +3, +141, -12 and +2; Chase with 5
demonstrations gains, ReachForTheStar with 5 and CheckmateTactic with 2 lose), so it is left
out here."""

ONE_SHOT_STRATEGIES = ("screen-map-wide-rotations-mirrors",)
"""With a single demonstration: ``screen-map-wide`` (500 programs) with the rotation and mirror
families; the 1000-program start loses there, on CheckmateTactic most
(``strategy_alone_one.csv``, ``strategy_start_one.csv``, ``strategy_start_one_third.csv``), and
so does the ray family (``rays_one.csv``); the rotation family wins on two sets
(``rotations_one.csv``, ``rotations_one_third.csv``: 865 vs 792 and 679 vs 672 of 2500;
TwoPileNim gains most), and the mirror family beside it wins on the same two again
(``mirrors_one.csv``, ``mirrors_one_third.csv``: 873 vs 865 and 723 vs 679)."""


def default_strategies(num_demos: int, few_shot_max_demos: int) -> tuple[str, ...]:
    """The strategies run when none are named: by the number of demonstrations, as chosen on
    generated instances (see the three constants above)."""
    if num_demos > few_shot_max_demos:
        return DEFAULT_STRATEGIES
    return ONE_SHOT_STRATEGIES if num_demos <= 1 else FEW_SHOT_STRATEGIES


def check_strategies(names: Sequence[str]) -> tuple[str, ...]:
    """``names`` as a tuple if it is a non-empty list of :data:`STRATEGIES`; else
    :class:`~twolip.errors.InvalidSettingsError`."""
    unknown = [n for n in names if n not in STRATEGIES]
    if unknown or not names:
        raise InvalidSettingsError(
            f"guided strategies must be a non-empty list of {', '.join(STRATEGIES)}; "
            f"got {', '.join(names) or 'none'}"
        )
    return tuple(names)
