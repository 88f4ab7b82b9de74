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

The rotation family turns each of the grammar's first :data:`SYMMETRIC_PREFIX` programs that has
a direction by every quarter turn and takes the union: ``any_rotation(at_action_cell(shifted((-1,
0), cell_is_value('black_king'))))`` is "a side of the clicked cell touches the black king".
Demonstrations that show a pattern from two sides make one such test cheaper than a clause per
side, and it then holds from the sides no demonstration showed (CheckmateTactic: the black king
on an edge none of them had). Its prior is the program's plus
:data:`~twolip.features.dsl.grammar.SYMMETRY_LOG_PRIOR`; the LPP grammar has no such node.
The mirror family does the same with a program and its mirror image (left and right swapped,
up and down kept): ``any_mirror(at_action_cell(shifted((0, -1), cell_is_value('red_token'))))``
is "a red token beside the clicked cell, on either side" (StopTheFall).

The corner family asks whether a token lies on two adjacent sides of the clicked cell or of the
first cell holding a token: ``any_rotation(both(at_cell_with_value('target', shifted((-1, 0),
cell_is_value('wall'))), at_cell_with_value('target', shifted((0, 1), cell_is_value('wall')))))``
is "the rabbit is in a corner" (Chase), a test no union of single programs can make.

The count, nearest, pattern and line families are described where they are built.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from functools import cache
from itertools import combinations

from twolip.errors import InvalidSettingsError
from twolip.features.dsl.grammar import enumerate_programs
from twolip.features.dsl.parser import program_from_tree
from twolip.features.dsl.syntax import (
    AnyMirror,
    AnyRotation,
    AnySymmetry,
    AtActionCell,
    AtCellWithValue,
    BaseRoot,
    Both,
    CellIsValue,
    CountAlong,
    CountAround,
    Direction,
    EvenCount,
    GroupElement,
    NearestOf,
    Pattern,
    Plain,
    Program,
    Scanning,
    Shifted,
    symmetric_images,
    variants,
)

SYMMETRIC_PREFIX = 1000
"""How many of the grammar's first programs the rotation and mirror families take (the
few-shot guided search starts from the same 1000)."""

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
    direction among the grammar's first :data:`SYMMETRIC_PREFIX`, one per set of programs that
    are turns of each other (the best-ranked one names it), in the grammar's order."""
    return list(_symmetric_programs(tuple(tokens), AnyRotation))


def mirror_programs(tokens: Sequence[str]) -> list[Program]:
    """The mirror family over ``tokens``: ``any_mirror(p)`` for each program ``p`` with a step
    left or right among the grammar's first :data:`SYMMETRIC_PREFIX`, one per mirror pair (the
    better-ranked one names it), in the grammar's order."""
    return list(_symmetric_programs(tuple(tokens), AnyMirror))


@cache
def _symmetric_programs(
    tokens: tuple[str, ...], kind: type[AnyRotation] | type[AnyMirror]
) -> tuple[Program, ...]:
    out: list[Program] = []
    seen: set[Plain] = set()
    for p in enumerate_programs(tokens, SYMMETRIC_PREFIX):
        tree = p.tree
        if isinstance(tree, AnyRotation | AnyMirror | AnySymmetry) or tree in seen:
            continue
        node = kind(tree)
        images = variants(node)
        seen.update(images)
        if len(images) > 1:
            out.append(program_from_tree(node, tokens))
    return tuple(out)


def corner_programs(tokens: Sequence[str]) -> list[Program]:
    """The corner family over ``tokens``: is ``v`` on two adjacent sides (above and right, turned
    every way) of the clicked cell, or of the first cell holding ``t``? In order of prior."""
    return list(_corner_programs(tuple(tokens)))


@cache
def _corner_programs(tokens: tuple[str, ...]) -> tuple[Program, ...]:
    def sides(v: str) -> tuple[Shifted, Shifted]:
        return Shifted((-1, 0), CellIsValue(v)), Shifted((0, 1), CellIsValue(v))

    out: list[Program] = []
    for v in tokens:
        up, right = sides(v)
        out.append(
            program_from_tree(AnyRotation(Both(AtActionCell(up), AtActionCell(right))), tokens)
        )
        for anchor in tokens:
            pair = Both(AtCellWithValue(anchor, up), AtCellWithValue(anchor, right))
            out.append(program_from_tree(AnyRotation(pair), tokens))
    order = sorted(range(len(out)), key=lambda i: (-out[i].log_prior, i))
    return tuple(out[i] for i in order)


def symmetry_programs(tokens: Sequence[str], group: Sequence[GroupElement] = ()) -> list[Program]:
    """The symmetry family over ``tokens``: ``any_symmetry(p)`` for each program ``p`` among the
    grammar's first :data:`SYMMETRIC_PREFIX` that the game's symmetry ``group`` moves, one per
    set of programs that are images of each other (the best-ranked one names it), in the
    grammar's order. Empty for a game that declares no symmetry."""
    return list(_symmetry_programs(tuple(tokens), tuple(group)))


@cache
def _symmetry_programs(
    tokens: tuple[str, ...], group: tuple[GroupElement, ...]
) -> tuple[Program, ...]:
    if len(group) < 2:
        return ()
    out: list[Program] = []
    seen: set[Plain] = set()
    for p in enumerate_programs(tokens, SYMMETRIC_PREFIX):
        tree = p.tree
        if isinstance(tree, AnyRotation | AnyMirror | AnySymmetry) or tree in seen:
            continue
        images = symmetric_images(tree, group)
        seen.update(images)
        if len(images) > 1:
            out.append(program_from_tree(AnySymmetry(tree, images), tokens))
    return tuple(out)


def count_programs(tokens: Sequence[str]) -> list[Program]:
    """The count family over ``tokens``: does the clicked cell have exactly ``k`` (0-8) of its
    eight neighbours holding ``v``, and does an even number of cells hold ``v``? In order of
    prior, then of building."""
    return list(_count_programs(tuple(tokens)))


@cache
def _count_programs(tokens: tuple[str, ...]) -> tuple[Program, ...]:
    out = [
        program_from_tree(AtActionCell(CountAround(v, k)), tokens) for v in tokens for k in range(9)
    ]
    out += [program_from_tree(AtActionCell(EvenCount(v)), tokens) for v in tokens]
    order = sorted(range(len(out)), key=lambda i: (-out[i].log_prior, i))
    return tuple(out[i] for i in order)


def nearest_programs(tokens: Sequence[str]) -> list[Program]:
    """The nearest family over ``tokens``: is the clicked cell the ``v`` nearest the first
    ``a`` (Manhattan distance), for every two tokens? In order of building."""
    return list(_nearest_programs(tuple(tokens)))


@cache
def _nearest_programs(tokens: tuple[str, ...]) -> tuple[Program, ...]:
    return tuple(
        program_from_tree(AtActionCell(NearestOf(v, a)), tokens)
        for v in tokens
        for a in tokens
        if v != a
    )


LINE_COUNTS = (0, 1, 2, 3, 4)
"""The exact counts the line family offers (beside an even count)."""


def line_programs(tokens: Sequence[str]) -> list[Program]:
    """The line family over ``tokens``: from the clicked cell along each unit direction, up to
    the grid's edge, do exactly ``k`` (:data:`LINE_COUNTS`), or an even number of, the cells
    hold ``v``, a token but the background (code 0)? "An even number of blocks below" (the
    top of a tower of odd height). Background cells are left out: how many lie between a cell
    and the edge says where the cell is, not what is around it. In order of prior, then of
    building."""
    return list(_line_programs(tuple(tokens)))


@cache
def _line_programs(tokens: tuple[str, ...]) -> tuple[Program, ...]:
    out = [
        program_from_tree(AtActionCell(CountAlong(d, v, k)), tokens)
        for d in UNIT_DIRECTIONS
        for v in tokens[1:]
        for k in (None, *LINE_COUNTS)
    ]
    order = sorted(range(len(out)), key=lambda i: (-out[i].log_prior, i))
    return tuple(out[i] for i in order)


NEIGHBOURS: tuple[Direction, ...] = tuple(
    (dr, dc) for dr in (-1, 0, 1) for dc in (-1, 0, 1) if dr or dc
)


def pattern_programs(tokens: Sequence[str], group: Sequence[GroupElement] = ()) -> list[Program]:
    """The pattern family over ``tokens``: ``any_symmetry(pattern(...))`` of the clicked cell
    and a neighbour, or of two cells around the clicked cell, holding any two tokens but the
    background (code 0), or three cells holding one such token (:func:`pattern_shapes`), one
    per set of
    patterns that are images of each other under the game's symmetry ``group``, in order of
    prior. A shape seen in one orientation in the demonstrations then holds in every
    orientation the game declares. Empty for a game that declares no symmetry."""
    return list(_pattern_programs(tuple(tokens), tuple(group)))


def pattern_shapes(things: Sequence[str]) -> list[Pattern]:
    """The pattern family's shapes, of ``things`` (tokens but the background): the clicked
    cell holding one thing with a neighbour holding another ("an up arrow with a gem above
    it"), two neighbours holding any two, and three holding one."""

    def cell(d: Direction, v: str) -> AtActionCell:
        return AtActionCell(Shifted(d, CellIsValue(v)))

    shapes = [
        Pattern((AtActionCell(CellIsValue(v1)), cell(d, v2)))
        for d in NEIGHBOURS
        for v1 in things
        for v2 in things
    ]
    shapes += [
        Pattern((cell(d1, v1), cell(d2, v2)))
        for d1, d2 in combinations(NEIGHBOURS, 2)
        for v1 in things
        for v2 in things
    ]
    shapes += [
        Pattern((cell(d1, v), cell(d2, v), cell(d3, v)))
        for d1, d2, d3 in combinations(NEIGHBOURS, 3)
        for v in things
    ]
    return shapes


@cache
def _pattern_programs(
    tokens: tuple[str, ...], group: tuple[GroupElement, ...]
) -> tuple[Program, ...]:
    if len(group) < 2:
        return ()
    out: list[Program] = []
    seen: set[frozenset[frozenset[BaseRoot]]] = set()
    for shape in pattern_shapes(tokens[1:]):
        images = symmetric_images(shape, group)
        orbit = frozenset(frozenset(i.parts) for i in images if isinstance(i, Pattern))
        if orbit in seen:
            continue
        seen.add(orbit)
        tree = AnySymmetry(shape, images) if len(images) > 1 else shape
        out.append(program_from_tree(tree, tokens))
    order = sorted(range(len(out)), key=lambda i: (-out[i].log_prior, i))
    return tuple(out[i] for i in order)


def _tokens_only(
    build: Callable[[Sequence[str]], list[Program]],
) -> Callable[[Sequence[str], Sequence[GroupElement]], list[Program]]:
    return lambda tokens, group: build(tokens)


_BUILDERS: dict[str, Callable[[Sequence[str], Sequence[GroupElement]], list[Program]]] = {
    "rays": _tokens_only(ray_programs),
    "rotations": _tokens_only(rotation_programs),
    "mirrors": _tokens_only(mirror_programs),
    "corners": _tokens_only(corner_programs),
    "symmetries": symmetry_programs,
    "patterns": pattern_programs,
    "counts": _tokens_only(count_programs),
    "nearest": _tokens_only(nearest_programs),
    "lines": _tokens_only(line_programs),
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


def family_programs(
    names: Sequence[str], tokens: Sequence[str], group: Sequence[GroupElement] = ()
) -> list[Program]:
    """The programs of the named families (:data:`FAMILIES`), each once, in the order named;
    ``group`` is the game's symmetry group, which the symmetry family closes programs under."""
    seen: set[str] = set()
    out: list[Program] = []
    for name in check_families(names):
        for p in _BUILDERS[name](tokens, group):
            if p.text not in seen:
                seen.add(p.text)
                out.append(p)
    return out
