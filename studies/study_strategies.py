"""The guided strategies the studies compare beside the product's own four
(:data:`twolip.induction.strategies.STRATEGIES`): the budgets, screenings and family sets the
defaults were chosen from, and that older studies name. Importing this module registers them
(:func:`twolip.induction.strategies.register_strategy`); the product never runs them unless
named."""

from __future__ import annotations

from dataclasses import replace

from twolip.induction.strategies import STRATEGIES, Strategy, register_strategy

_BASES = (
    Strategy("screen-top3", 4, 3, "splitting plus the programs of the best three rules"),
    Strategy("split-wide", 4, 0, "greedy splitting from the grammar's first 500 programs", 500),
    Strategy(
        "screen-map-wide-rotations",
        2,
        1,
        "screen-map-wide plus the rotation family (a pattern seen from any side)",
        500,
        ("rotations",),
    ),
    Strategy("screen-map-1000", 2, 1, "screen-map from the grammar's first 1000 programs", 1000),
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


def plus_families(base: Strategy, families: tuple[str, ...], about: str) -> Strategy:
    """``base`` with ``families`` added to its own, named after them."""
    name = "-".join((base.name, *families))
    return replace(
        base, name=name, about=f"{base.name} plus {about}", families=base.families + families
    )


for _strategy in _BASES:
    register_strategy(_strategy)

_CORNERS = "the corner family (a token on two adjacent sides of a cell)"
_MIRRORS = "the mirror family (a pattern seen from left or right)"
_WITH_FAMILIES = (
    plus_families(STRATEGIES["screen-map-1000-rays-rotations"], ("corners",), _CORNERS),
    *(
        plus_families(STRATEGIES[b], ("corners",), _CORNERS)
        for b in ("split", "screen-map", "screen-map-wide")
    ),
    *(
        plus_families(STRATEGIES[b], ("corners", "mirrors"), f"{_CORNERS} and the mirror family")
        for b in ("split", "screen-map", "screen-map-wide")
    ),
    *(
        plus_families(STRATEGIES[b], ("mirrors",), _MIRRORS)
        for b in ("split", "screen-map", "screen-map-wide")
    ),
)
for _strategy in _WITH_FAMILIES:
    register_strategy(_strategy)

_DEFAULT_FAMILIES = STRATEGIES["screen-map-1000-all"].families
for _base in ("split", "screen-map", "screen-map-wide"):
    register_strategy(
        replace(
            STRATEGIES[_base],
            name=f"{_base}-all",
            about=f"{_base} with every family the default strategy holds",
            families=_DEFAULT_FAMILIES,
        )
    )
