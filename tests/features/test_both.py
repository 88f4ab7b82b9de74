"""``both(P, Q)``, ``both(P, not Q)`` and the corner family: a conjunction of two base programs
(the second maybe negated), alone, turned every way or mirrored, checked against a brute force
and the reference interpreter on random grids; its text parses back with its prior; malformed
nesting is refused."""

from __future__ import annotations

import math

import numpy as np
import pytest

from twolip.errors import FeatureFileError
from twolip.features.dsl.compiler import ProgramEvaluator
from twolip.features.dsl.families import corner_programs, family_programs, rotation_programs
from twolip.features.dsl.grammar import enumerate_programs
from twolip.features.dsl.parser import parse_program, program_from_tree
from twolip.features.dsl.reference import evaluate_reference
from twolip.features.dsl.syntax import (
    AnyMirror,
    AnyRotation,
    AtActionCell,
    AtCellWithValue,
    Both,
    CellIsValue,
    Shifted,
    mirrored,
    rotations,
)
from twolip.features.readable import program_name
from twolip.induction.guided import is_position_anchor, is_token_program
from twolip.induction.strategies import STRATEGIES

TOKENS = ("empty", "target", "agent", "wall")
UP_WALL = AtCellWithValue("target", Shifted((-1, 0), CellIsValue("wall")))
RIGHT_WALL = AtCellWithValue("target", Shifted((0, 1), CellIsValue("wall")))
CORNER = AnyRotation(Both(UP_WALL, RIGHT_WALL))


def _random_grids(rng: np.random.Generator, n: int) -> list[np.ndarray]:
    grids = []
    for _ in range(n):
        h, w = int(rng.integers(2, 7)), int(rng.integers(2, 7))
        grids.append(rng.choice(len(TOKENS), size=(h, w)).astype(np.int64))
    return grids


def _in_a_corner(codes: np.ndarray, anchor: int, value: int) -> bool:
    """Brute force: the first ``anchor`` cell (row-major) has ``value`` on two adjacent sides."""
    found = np.argwhere(codes == anchor)
    if not len(found):
        return False
    r, c = (int(x) for x in found[0])
    h, w = codes.shape

    def holds(dr: int, dc: int) -> bool:
        rr, cc = r + dr, c + dc
        return 0 <= rr < h and 0 <= cc < w and int(codes[rr, cc]) == value

    sides = [(-1, 0), (0, 1), (1, 0), (0, -1)]
    return any(holds(*sides[k]) and holds(*sides[(k + 1) % 4]) for k in range(4))


def test_the_rabbit_is_in_a_corner_exactly_when_walls_touch_it_on_two_adjacent_sides() -> None:
    program = program_from_tree(CORNER, TOKENS)
    evaluator = ProgramEvaluator([program], TOKENS)
    rng = np.random.default_rng(5)
    seen = set()
    for codes in _random_grids(rng, 200):
        want = _in_a_corner(codes, TOKENS.index("target"), TOKENS.index("wall"))
        masks = evaluator.masks(codes)[0]
        assert (masks == want).all()  # a test of the state: the same at every click
        seen.add(want)
    assert seen == {True, False}


def test_both_alone_is_the_conjunction_of_its_two_programs() -> None:
    both = program_from_tree(Both(UP_WALL, RIGHT_WALL), TOKENS)
    parts = [program_from_tree(UP_WALL, TOKENS), program_from_tree(RIGHT_WALL, TOKENS)]
    rng = np.random.default_rng(6)
    for codes in _random_grids(rng, 50):
        got = ProgramEvaluator([both], TOKENS).masks(codes)[0]
        want = ProgramEvaluator(parts, TOKENS).masks(codes).all(axis=0)
        assert (got == want).all()


def test_corner_programs_match_the_reference_interpreter_among_other_programs() -> None:
    corners = corner_programs(TOKENS)[::2]
    plain = enumerate_programs(TOKENS, 30)
    turned = rotation_programs(TOKENS)[::40]
    mixed = [*plain[:10], *corners, *turned, program_from_tree(Both(UP_WALL, RIGHT_WALL), TOKENS)]
    mixed += plain[10:]
    evaluator = ProgramEvaluator(mixed, TOKENS)
    rng = np.random.default_rng(7)
    for codes in _random_grids(rng, 6):
        grid = np.array(TOKENS, dtype=object)[codes]
        masks = evaluator.masks(codes)
        for i, p in enumerate(mixed):
            for r in range(codes.shape[0]):
                for c in range(codes.shape[1]):
                    assert bool(masks[i, r, c]) == evaluate_reference(p, grid, (r, c)), p.text


def test_the_corner_family_has_one_program_per_value_and_anchor_best_prior_first() -> None:
    family = corner_programs(TOKENS)
    assert len(family) == len(TOKENS) * (len(TOKENS) + 1)  # the click, or the first of a token
    assert len({p.text for p in family}) == len(family)
    priors = [p.log_prior for p in family]
    assert priors == sorted(priors, reverse=True)
    for p in family:
        assert isinstance(p.tree, AnyRotation) and isinstance(p.tree.program, Both)
        assert len(rotations(p.tree.program)) == 4
        assert not is_token_program(p) and not is_position_anchor(p)
    assert family_programs(["corners"], TOKENS) == family
    assert all("corners" in STRATEGIES[n].families for n in STRATEGIES if "corners" in n)


def test_both_prints_parses_back_and_costs_its_programs_and_one_binary_choice() -> None:
    program = program_from_tree(CORNER, TOKENS)
    again = parse_program(program.text, TOKENS)
    assert (again.text, again.tree) == (program.text, program.tree)
    first = program_from_tree(UP_WALL, TOKENS).log_prior
    second = program_from_tree(RIGHT_WALL, TOKENS).log_prior
    assert again.log_prior == pytest.approx(first + second + 2 * math.log(0.5))
    assert program.text.startswith("any_rotation(both(at_cell_with_value('target'")
    assert program_name(program.tree) == (
        "any rotation of (up(target) = wall and right(target) = wall)"
    )
    plain = parse_program(f"both({UP_WALL_TEXT}, {RIGHT_WALL_TEXT})", TOKENS)
    assert plain.tree == Both(UP_WALL, RIGHT_WALL)
    assert program_name(plain.tree) == "(up(target) = wall and right(target) = wall)"


UP_WALL_TEXT = "at_cell_with_value('target', shifted((-1, 0), cell_is_value('wall')))"
RIGHT_WALL_TEXT = "at_cell_with_value('target', shifted((0, 1), cell_is_value('wall')))"
CLICK = "at_action_cell(cell_is_value('empty'))"


@pytest.mark.parametrize(
    ("text", "why"),
    [
        (f"both({UP_WALL_TEXT})", "takes 2 argument"),
        (f"both({UP_WALL_TEXT}, {RIGHT_WALL_TEXT}, {CLICK})", "takes 2 argument"),
        (f"both(both({UP_WALL_TEXT}, {CLICK}), {CLICK})", "'both' is not allowed here"),
        (f"both(any_rotation({UP_WALL_TEXT}), {CLICK})", "'any_rotation' is not allowed here"),
        (f"any_rotation(any_mirror(both({UP_WALL_TEXT}, {CLICK})))", "not allowed here"),
        (f"both({UP_WALL_TEXT}, cell_is_value('wall'))", "not allowed here"),
        (f"any_rotation(both({CLICK}, {CLICK}))", "direction to turn"),
        (f"both({UP_WALL_TEXT}, at_action_cell(cell_is_value('lava')))", "unknown value"),
    ],
)
def test_malformed_both_is_refused_with_the_reason(text: str, why: str) -> None:
    with pytest.raises(FeatureFileError, match=why):
        parse_program(text, TOKENS)


def test_a_clicked_cell_corner_turns_with_its_two_sides() -> None:
    up = AtActionCell(Shifted((-1, 0), CellIsValue("wall")))
    right = AtActionCell(Shifted((0, 1), CellIsValue("wall")))
    program = program_from_tree(AnyRotation(Both(up, right)), TOKENS)
    codes = np.full((3, 3), TOKENS.index("wall"), dtype=np.int64)
    codes[1, 1] = TOKENS.index("empty")
    codes[0, 1] = codes[1, 0] = TOKENS.index("empty")  # only the right and bottom are walls
    got = ProgramEvaluator([program], TOKENS).masks(codes)[0]
    assert got[1, 1]  # right and below: a turned pair of sides
    codes[2, 1] = TOKENS.index("empty")  # now only the right: no two adjacent sides
    assert not ProgramEvaluator([program], TOKENS).masks(codes)[0][1, 1]


AGENT_LEFT_EMPTY = AtCellWithValue("agent", Shifted((0, -1), CellIsValue("empty")))
DRAWN_RIGHT = AtCellWithValue("target", Shifted((0, 1), CellIsValue("wall")))
BLOCKED = AnyMirror(Both(DRAWN_RIGHT, AGENT_LEFT_EMPTY, negated=True))
BLOCKED_TEXT = (
    "any_mirror(both(at_cell_with_value('target', shifted((0, 1), cell_is_value('wall'))), "
    "not at_cell_with_value('agent', shifted((0, -1), cell_is_value('empty')))))"
)


def _first(codes: np.ndarray, token: str) -> tuple[int, int] | None:
    found = np.argwhere(codes == TOKENS.index(token))
    return (int(found[0][0]), int(found[0][1])) if len(found) else None


def _blocked(codes: np.ndarray) -> bool:
    """Brute force: a wall on one side of the first target, and the cell on the other side of
    the first agent not empty (off the grid, no agent: not empty), mirrored."""
    w = codes.shape[1]

    def at(cell: tuple[int, int] | None, dc: int) -> int | None:
        if cell is None or not 0 <= cell[1] + dc < w:
            return None
        return int(codes[cell[0], cell[1] + dc])

    t, a = _first(codes, "target"), _first(codes, "agent")
    wall, empty = TOKENS.index("wall"), TOKENS.index("empty")
    return any(at(t, side) == wall and at(a, -side) != empty for side in (1, -1))


def test_a_negated_second_program_holds_where_the_first_does_and_the_second_does_not() -> None:
    program = program_from_tree(BLOCKED, TOKENS)
    plain = program_from_tree(Both(DRAWN_RIGHT, AGENT_LEFT_EMPTY, negated=True), TOKENS)
    parts = [program_from_tree(DRAWN_RIGHT, TOKENS), program_from_tree(AGENT_LEFT_EMPTY, TOKENS)]
    evaluator = ProgramEvaluator([parts[0], program, plain, parts[1]], TOKENS)
    rng = np.random.default_rng(8)
    seen = set()
    for codes in _random_grids(rng, 300):
        masks = evaluator.masks(codes)
        assert (masks[2] == (masks[0] & ~masks[3])).all()
        want = _blocked(codes)
        assert (masks[1] == want).all()
        seen.add(want)
        grid = np.array(TOKENS, dtype=object)[codes]
        r, c = (int(x) for x in rng.integers(0, codes.shape))
        for i, p in enumerate([parts[0], program, plain, parts[1]]):
            assert bool(masks[i, r, c]) == evaluate_reference(p, grid, (r, c)), p.text
    assert seen == {True, False}


def test_a_negated_both_prints_parses_back_reads_and_costs_one_more_binary_choice() -> None:
    program = program_from_tree(BLOCKED, TOKENS)
    assert program.text == BLOCKED_TEXT
    again = parse_program(BLOCKED_TEXT, TOKENS)
    assert (again.text, again.tree) == (program.text, program.tree)
    plain = program_from_tree(AnyMirror(Both(DRAWN_RIGHT, AGENT_LEFT_EMPTY)), TOKENS)
    assert again.log_prior == pytest.approx(plain.log_prior + math.log(0.5))
    assert program_name(again.tree) == (
        "either mirror of (right(target) = wall and not left(agent) = empty)"
    )
    assert mirrored(Both(DRAWN_RIGHT, AGENT_LEFT_EMPTY, negated=True)).negated


@pytest.mark.parametrize(
    "text",
    [
        f"both(not {UP_WALL_TEXT}, {RIGHT_WALL_TEXT})",
        f"not {UP_WALL_TEXT}",
        f"any_rotation(not both({UP_WALL_TEXT}, {RIGHT_WALL_TEXT}))",
        f"both({UP_WALL_TEXT}, not not {RIGHT_WALL_TEXT})",
        f"both({UP_WALL_TEXT}, -{RIGHT_WALL_TEXT})",
    ],
)
def test_a_negation_anywhere_but_a_boths_second_program_is_refused(text: str) -> None:
    with pytest.raises(FeatureFileError, match="expected a call"):
        parse_program(text, TOKENS)
