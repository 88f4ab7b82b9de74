"""The DSL's syntax trees and the canonical program text they print as.

Values are a task's tokens plus None, which matches out-of-bounds cells.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass

from twolip.errors import InvalidSettingsError

Value = str | None
Direction = tuple[int, int]


@dataclass(frozen=True, slots=True)
class CellIsValue:
    value: Value


@dataclass(frozen=True, slots=True)
class Shifted:
    direction: Direction
    condition: Condition


@dataclass(frozen=True, slots=True)
class Scanning:
    direction: Direction
    true_condition: LocalProgram
    false_condition: LocalProgram


@dataclass(frozen=True, slots=True)
class AtCellWithValue:
    value: Value
    local_program: LocalProgram


@dataclass(frozen=True, slots=True)
class AtActionCell:
    local_program: LocalProgram


@dataclass(frozen=True, slots=True)
class CountAround:
    """True at a cell with exactly ``count`` of its eight neighbours holding ``value`` (None:
    off the grid): "an empty cell with three plants around it"; with ``beside``, of its four
    neighbours that share a side: "a crate with one crate beside it". Not in the LPP grammar;
    built by the count family."""

    value: Value
    count: int
    beside: bool = False


@dataclass(frozen=True, slots=True)
class NearestOf:
    """True at a cell holding ``value`` that no other cell holding it beats in Manhattan
    distance to the first cell holding ``anchor`` (ties: all the nearest): "the apple nearest
    the agent", a relation between two objects on no shared line. Not in the LPP grammar;
    built by the nearest family."""

    value: str
    anchor: str


@dataclass(frozen=True, slots=True)
class EvenCount:
    """True everywhere in a state where an even number of cells (none included) hold
    ``value``: a test of the whole board, "an even number of lamps is lit". Not in the LPP
    grammar; built by the count family."""

    value: str


@dataclass(frozen=True, slots=True)
class CountAlong:
    """True at a cell from which exactly ``count`` cells further along ``direction``, up to
    the grid's edge, hold ``value`` (``count`` None: an even number of them, none included):
    "two blocks below", "an even number of blocks below this one" (the top of a tower of odd
    height). Not in the LPP grammar; built by the line family."""

    direction: Direction
    value: str
    count: int | None


Counting = CountAround | NearestOf | EvenCount | CountAlong
"""Conditions that count cells rather than walk to one."""
Condition = CellIsValue | Scanning | Counting
LocalProgram = CellIsValue | Scanning | Shifted | Counting
BaseRoot = AtCellWithValue | AtActionCell


@dataclass(frozen=True, slots=True)
class Both:
    """True where ``first`` and ``second`` both are: under ``any_rotation``, two tests of one
    cell from adjacent sides (``both(up(target) = wall, right(target) = wall)`` turned every way
    is "the rabbit is in a corner", Chase). With ``negated``, ``first`` and not ``second``
    (program text ``both(P, not Q)``): under ``any_mirror``, "a block beside the rabbit and the
    agent's way on the other side not empty", which a tree over single programs can only say
    with one clause per side. Not in the LPP grammar; the corner family builds the plain form."""

    first: BaseRoot
    second: BaseRoot
    negated: bool = False


@dataclass(frozen=True, slots=True)
class Pattern:
    """True where all of ``parts`` (two or three base programs) hold: a small shape of cells
    around one place read as one test, "blocks right, below and below-right of the click"
    (the click completes a square). Priced as one part plus a little per further part
    (:data:`~twolip.features.dsl.grammar.PATTERN_PART_LOG_PRIOR`), as a person reads a shape,
    not as the grammar would nest it. Not in the LPP grammar; built by the pattern family."""

    parts: tuple[BaseRoot, ...]


Plain = BaseRoot | Both | Pattern
"""A program without a symmetric union: what ``any_rotation`` and ``any_mirror`` wrap."""


@dataclass(frozen=True, slots=True)
class AnyRotation:
    """True where ``program``, or ``program`` with every direction turned by a quarter, a half
    or three quarters of a turn, is true: one test for a pattern seen from any side (the square
    between two kings whichever edge the black king is on). Not in the LPP grammar; built only
    by the rotation and corner families (:mod:`twolip.features.dsl.families`)."""

    program: Plain


@dataclass(frozen=True, slots=True)
class AnyMirror:
    """True where ``program``, or its mirror image (every direction's column step negated), is
    true: one test for a pattern seen from the left or the right (a red token beside the
    landing cell, on either side), keeping up and down apart. Not in the LPP grammar; built
    only by the mirror family."""

    program: Plain


GroupElement = tuple[tuple[int, int, int, int], tuple[tuple[str, str], ...]]
"""A game's symmetry as the grammar reads it: a step matrix ``(a, b, c, d)`` moving ``(dr, dc)``
to ``(a*dr + b*dc, c*dr + d*dc)``, and the tokens it renames as ``(token, image)`` pairs
(:attr:`twolip.games.Game.symmetry_group`)."""


@dataclass(frozen=True, slots=True)
class AnySymmetry:
    """True where ``program`` holds, or its image under any symmetry the game declares (every
    direction moved, the tokens the symmetry renames renamed): one test for a pattern in every
    orientation the game's rule allows, an up-arrow reading as a left-arrow under a quarter
    turn. ``images`` are the distinct images, ``program`` first; they come from the game's
    symmetry group (:func:`symmetric_images`), so the text ``any_symmetry(P)`` means what the
    game's declarations say. Not in the LPP grammar; built by the symmetry family."""

    program: Plain
    images: tuple[Plain, ...]


Symmetric = AnyRotation | AnyMirror | AnySymmetry
Root = Plain | Symmetric


def turn(direction: Direction, quarters: int) -> Direction:
    """``direction`` turned clockwise by ``quarters`` quarter turns (rows grow downwards, so
    up ``(-1, 0)`` turns to right ``(0, 1)``)."""
    dr, dc = direction
    for _ in range(quarters % 4):
        dr, dc = dc, -dr
    return (dr, dc)


def mirror(direction: Direction) -> Direction:
    """``direction`` in a mirror standing upright: left and right swap, up and down stay."""
    return (direction[0], -direction[1])


DirectionMap = Callable[[Direction], Direction]
ValueMap = Callable[[Value], Value]


def _same(value: Value) -> Value:
    return value


def _map_condition(node: Condition, f: DirectionMap, v: ValueMap) -> Condition:
    if isinstance(node, CellIsValue):
        return CellIsValue(v(node.value))
    if isinstance(node, CountAround):
        return CountAround(v(node.value), node.count, node.beside)
    if isinstance(node, NearestOf):
        return NearestOf(str(v(node.value)), str(v(node.anchor)))
    if isinstance(node, EvenCount):
        return EvenCount(str(v(node.value)))
    if isinstance(node, CountAlong):
        return CountAlong(f(node.direction), str(v(node.value)), node.count)
    return Scanning(
        f(node.direction),
        _map_local(node.true_condition, f, v),
        _map_local(node.false_condition, f, v),
    )


def _map_local(node: LocalProgram, f: DirectionMap, v: ValueMap) -> LocalProgram:
    if isinstance(node, Shifted):
        return Shifted(f(node.direction), _map_condition(node.condition, f, v))
    return _map_condition(node, f, v)


def _map_base(tree: BaseRoot, f: DirectionMap, v: ValueMap) -> BaseRoot:
    if isinstance(tree, AtActionCell):
        return AtActionCell(_map_local(tree.local_program, f, v))
    return AtCellWithValue(v(tree.value), _map_local(tree.local_program, f, v))


def _map_directions(tree: Plain, f: DirectionMap, v: ValueMap = _same) -> Plain:
    if isinstance(tree, Both):
        return Both(_map_base(tree.first, f, v), _map_base(tree.second, f, v), tree.negated)
    if isinstance(tree, Pattern):
        return Pattern(tuple(_map_base(p, f, v) for p in tree.parts))
    return _map_base(tree, f, v)


def moved(tree: Plain, element: GroupElement) -> Plain:
    """``tree`` under one symmetry: every direction through its matrix, its tokens renamed."""
    (a, b, c, d), pairs = element
    rename = dict(pairs)

    def step(direction: Direction) -> Direction:
        dr, dc = direction
        return (a * dr + b * dc, c * dr + d * dc)

    def value(v: Value) -> Value:
        return v if v is None else rename.get(v, v)

    return _map_directions(tree, step, value)


def symmetric_images(tree: Plain, group: Sequence[GroupElement]) -> tuple[Plain, ...]:
    """The distinct images of ``tree`` under every element of ``group`` (``tree`` first); two
    patterns of the same parts in another order are one image."""
    out: dict[object, Plain] = {}
    for image in (tree, *(moved(tree, g) for g in group)):
        key = frozenset(image.parts) if isinstance(image, Pattern) else image
        out.setdefault(key, image)
    return tuple(out.values())


def turned(tree: Plain, quarters: int) -> Plain:
    """``tree`` with every direction in it turned by ``quarters`` quarter turns."""
    return _map_directions(tree, lambda d: turn(d, quarters))


def mirrored(tree: Plain) -> Plain:
    """``tree`` with every direction in it mirrored (:func:`mirror`)."""
    return _map_directions(tree, mirror)


def _distinct(trees: Sequence[Plain]) -> tuple[Plain, ...]:
    out: list[Plain] = []
    for t in trees:
        if t not in out:
            out.append(t)
    return tuple(out)


def rotations(tree: Plain) -> tuple[Plain, ...]:
    """The distinct trees among ``tree`` turned by 0, 1, 2 and 3 quarter turns, in that order."""
    return _distinct([turned(tree, q) for q in range(4)])


def mirrors(tree: Plain) -> tuple[Plain, ...]:
    """``tree`` and its mirror image, once if they are the same."""
    return _distinct([tree, mirrored(tree)])


def variants(node: Symmetric) -> tuple[Plain, ...]:
    """The programs whose union ``node`` is: its program's rotations, mirror images, or images
    under the game's symmetries."""
    if isinstance(node, AnySymmetry):
        return node.images
    return rotations(node.program) if isinstance(node, AnyRotation) else mirrors(node.program)


SignedBase = tuple[BaseRoot, bool]
"""A base program and whether it must hold (True) or must not (False)."""


def conjuncts(tree: Plain) -> tuple[SignedBase, ...]:
    """The base programs that must all hold (or, signed False, fail): both of a ``both``, else
    the program itself."""
    if isinstance(tree, Both):
        return (tree.first, True), (tree.second, not tree.negated)
    if isinstance(tree, Pattern):
        return tuple((p, True) for p in tree.parts)
    return ((tree, True),)


def disjunctive_form(tree: Root) -> tuple[tuple[SignedBase, ...], ...]:
    """``tree`` as a union of conjunctions of signed base programs: what the compiler and the
    reference interpreter evaluate."""
    plains = variants(tree) if isinstance(tree, AnyRotation | AnyMirror | AnySymmetry) else (tree,)
    return tuple(conjuncts(p) for p in plains)


def symmetric_name(node: Symmetric) -> str:
    """The node's name in program text: ``any_rotation``, ``any_mirror`` or ``any_symmetry``."""
    if isinstance(node, AnySymmetry):
        return "any_symmetry"
    return "any_rotation" if isinstance(node, AnyRotation) else "any_mirror"


@dataclass(frozen=True)
class Program:
    """One DSL program: canonical text, PCFG log prior and syntax tree."""

    text: str
    log_prior: float
    tree: Root

    def __str__(self) -> str:
        return self.text


def clicked_cell_test(tree: Root) -> CellIsValue | None:
    """The test of ``at_action_cell(cell_is_value(v))`` (what the clicked cell holds), or None
    for any other program."""
    if isinstance(tree, AtActionCell) and isinstance(tree.local_program, CellIsValue):
        return tree.local_program
    return None  # a symmetric node never wraps a test its symmetry leaves alone (the parser)


def format_value(value: Value) -> str:
    return "None" if value is None else repr(value)


def format_tree(node: Root | LocalProgram) -> str:
    if isinstance(node, AnyRotation | AnyMirror | AnySymmetry):
        return f"{symmetric_name(node)}({format_tree(node.program)})"
    if isinstance(node, Both):
        second = format_tree(node.second)
        return f"both({format_tree(node.first)}, {'not ' if node.negated else ''}{second})"
    if isinstance(node, Pattern):
        return f"pattern({', '.join(format_tree(p) for p in node.parts)})"
    if isinstance(node, CellIsValue):
        return f"cell_is_value({format_value(node.value)})"
    if isinstance(node, CountAround):
        name = "beside" if node.beside else "around"
        return f"{name}({format_value(node.value)}, {node.count})"
    if isinstance(node, NearestOf):
        return f"nearest({format_value(node.value)}, {format_value(node.anchor)})"
    if isinstance(node, EvenCount):
        return f"even_count({format_value(node.value)})"
    if isinstance(node, CountAlong):
        if node.count is None:
            return f"even_along({node.direction}, {format_value(node.value)})"
        return f"along({node.direction}, {format_value(node.value)}, {node.count})"
    if isinstance(node, Shifted):
        return f"shifted({node.direction}, {format_tree(node.condition)})"
    if isinstance(node, Scanning):
        t, f = format_tree(node.true_condition), format_tree(node.false_condition)
        return f"scanning({node.direction}, {t}, {f})"
    if isinstance(node, AtCellWithValue):
        return f"at_cell_with_value({format_value(node.value)}, {format_tree(node.local_program)})"
    return f"at_action_cell({format_tree(node.local_program)})"


def value_list(tokens: Sequence[str]) -> tuple[Value, ...]:
    """The grammar's VALUE list: ``tokens`` in order, then None."""
    toks = tuple(tokens)
    if not toks or any(not isinstance(t, str) for t in toks) or len(set(toks)) != len(toks):
        raise InvalidSettingsError(f"tokens must be distinct strings (at least one), got {toks!r}")
    return (*toks, None)


def reach(tree: Root | LocalProgram) -> int:
    """How far from its cell a program can look, in steps of the longer axis, summed along its
    deepest chain of shifts and scans (under any rotation or mirror): the margin the compiled
    evaluator pads every plane with."""
    if isinstance(tree, AnySymmetry):
        return max(reach(image) for image in tree.images)
    if isinstance(tree, AnyRotation | AnyMirror):
        return reach(tree.program)
    if isinstance(tree, Both):
        return max(reach(tree.first), reach(tree.second))
    if isinstance(tree, Pattern):
        return max(reach(p) for p in tree.parts)
    if isinstance(tree, AtCellWithValue | AtActionCell):
        return reach(tree.local_program)
    if isinstance(tree, Shifted):
        return max(map(abs, tree.direction)) + reach(tree.condition)
    if isinstance(tree, Scanning):
        step = max(map(abs, tree.direction))
        return step + max(reach(tree.true_condition), reach(tree.false_condition))
    if isinstance(tree, CountAround):
        return 1
    return 0  # along counts to the grid's edge from any cell, padded or not: no margin


def values_of(tree: Root | LocalProgram) -> Iterator[Value]:
    if isinstance(tree, AnySymmetry):
        for image in tree.images:
            yield from values_of(image)
        return
    if isinstance(tree, AnyRotation | AnyMirror):
        yield from values_of(tree.program)
        return
    if isinstance(tree, Both):
        yield from values_of(tree.first)
        yield from values_of(tree.second)
        return
    if isinstance(tree, Pattern):
        for part in tree.parts:
            yield from values_of(part)
        return
    if isinstance(tree, CellIsValue | AtCellWithValue | CountAround | EvenCount | CountAlong):
        yield tree.value
    if isinstance(tree, NearestOf):
        yield tree.value
        yield tree.anchor
    if isinstance(tree, AtCellWithValue | AtActionCell):
        yield from values_of(tree.local_program)
    elif isinstance(tree, Shifted):
        yield from values_of(tree.condition)
    elif isinstance(tree, Scanning):
        yield from values_of(tree.true_condition)
        yield from values_of(tree.false_condition)
