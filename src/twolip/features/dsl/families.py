"""Program families beyond the grammar's best-first prefix: whole kinds of relational test that
its prior ranks too low for any prefix a learner can afford.

The ray family asks, of the first cell holding a token or a cell next to it, whether a token
lies anywhere along a straight line from there: ``at_cell_with_value(t, scanning(d,
cell_is_value(v), cell_is_value(None)))`` and the same from ``shifted(e, ...)`` of that cell.
"Is any cell of the diagonal below the star still empty" (ReachForTheStar: are the stairs
built?) is one of them; the grammar ranks it about 38,000th, past the guided search's pool
and the oracle's 2000 programs. They are ordinary DSL programs (same syntax, same PCFG prior),
so a learner weighs them exactly as it weighs the rest; they ignore the click, so they cost
one value per state.

The rotation family turns each of the grammar's first :data:`ROTATED_PREFIX` programs that has a
direction by every quarter turn and takes the union: ``any_rotation(at_action_cell(shifted((-1,
0), cell_is_value('black_king'))))`` is "a side of the clicked cell touches the black king".
Demonstrations that show a pattern from two sides make one such test cheaper than a clause per
side, and it then holds from the sides no demonstration showed (CheckmateTactic: the black king
on an edge none of them had). Its prior is the program's plus
:data:`~twolip.features.dsl.grammar.ROTATION_LOG_PRIOR`; the LPP grammar has no such node.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from functools import cache

from twolip.errors import InvalidSettingsError
from twolip.features.dsl.grammar import enumerate_programs
from twolip.features.dsl.parser import program_from_tree
from twolip.features.dsl.syntax import (
    AnyRotation,
    AtCellWithValue,
    CellIsValue,
    Direction,
    Program,
    Scanning,
    Shifted,
    has_direction,
    rotations,
)

ROTATED_PREFIX = 1000
"""How many of the grammar's first programs the rotation family turns (the few-shot guided
search starts from the same 1000)."""

UNIT_DIRECTIONS: tuple[Direction, ...] = (
    (1, 0),
    (0, 1),
    (-1, 0),
    (0, -1),
    (1, 1),
    (-1, 1),
    (1, -1),
    (-1, -1),
)


def ray_programs(tokens: Sequence[str]) -> list[Program]:
    """The ray family over ``tokens``: from the first cell holding ``t`` (or the cell one unit
    step ``e`` from it), is there a token ``v`` along direction ``d`` before the grid ends? In
    order of prior, then of building."""
    return list(_ray_programs(tuple(tokens)))


@cache
def _ray_programs(tokens: tuple[str, ...]) -> tuple[Program, ...]:
    out: list[Program] = []
    for anchor in tokens:
        for d in UNIT_DIRECTIONS:
            for v in tokens:
                scan = Scanning(d, CellIsValue(v), CellIsValue(None))
                out.append(program_from_tree(AtCellWithValue(anchor, scan), tokens))
                for e in UNIT_DIRECTIONS:
                    shifted = Shifted(e, scan)
                    out.append(program_from_tree(AtCellWithValue(anchor, shifted), tokens))
    order = sorted(range(len(out)), key=lambda i: (-out[i].log_prior, i))
    return tuple(out[i] for i in order)


def rotation_programs(tokens: Sequence[str]) -> list[Program]:
    """The rotation family over ``tokens``: ``any_rotation(p)`` for each program ``p`` with a
    direction among the grammar's first :data:`ROTATED_PREFIX`, one per set of programs that
    are turns of each other (the best-ranked one names it), in the grammar's order."""
    return list(_rotation_programs(tuple(tokens)))


@cache
def _rotation_programs(tokens: tuple[str, ...]) -> tuple[Program, ...]:
    out: list[Program] = []
    seen: set[object] = set()
    for p in enumerate_programs(tokens, ROTATED_PREFIX):
        tree = p.tree
        if isinstance(tree, AnyRotation) or not has_direction(tree) or tree in seen:
            continue
        seen.update(rotations(tree))
        out.append(program_from_tree(AnyRotation(tree), tokens))
    return tuple(out)


_BUILDERS: dict[str, Callable[[Sequence[str]], list[Program]]] = {
    "rays": ray_programs,
    "rotations": rotation_programs,
}

FAMILIES = tuple(_BUILDERS)
"""The named families (:func:`family_programs`)."""


def check_families(names: Sequence[str]) -> tuple[str, ...]:
    """``names`` as a tuple if each is one of :data:`FAMILIES`; else
    :class:`~twolip.errors.InvalidSettingsError`."""
    for name in names:
        if name not in _BUILDERS:
            raise InvalidSettingsError(
                f"unknown program family {name!r}: expected one of {', '.join(FAMILIES)}"
            )
    return tuple(names)


def family_programs(names: Sequence[str], tokens: Sequence[str]) -> list[Program]:
    """The programs of the named families (:data:`FAMILIES`), each once, in the order named."""
    seen: set[str] = set()
    out: list[Program] = []
    for name in check_families(names):
        for p in _BUILDERS[name](tokens):
            if p.text not in seen:
                seen.add(p.text)
                out.append(p)
    return out
