"""``any_rotation`` / ``any_mirror`` and their families: the union of a program's quarter turns
or of it and its mirror image (brute force on random grids), a text that parses back with its
prior, refusals of what a symmetry leaves unchanged, and a family with one program per set of
turns or mirror pair."""

from __future__ import annotations

import math

import numpy as np
import pytest

from twolip.errors import FeatureFileError
from twolip.features.dsl.compiler import ProgramEvaluator
from twolip.features.dsl.families import (
    SYMMETRIC_PREFIX,
    family_programs,
    mirror_programs,
    rotation_programs,
)
from twolip.features.dsl.grammar import enumerate_programs
from twolip.features.dsl.parser import parse_program, program_from_tree
from twolip.features.dsl.reference import evaluate_reference
from twolip.features.dsl.syntax import (
    AnyMirror,
    AnyRotation,
    AtActionCell,
    CellIsValue,
    Shifted,
    mirror,
    mirrored,
    mirrors,
    rotations,
    turn,
    turned,
)
from twolip.features.readable import program_name
from twolip.induction.guided import is_position_anchor, is_token_program
from twolip.induction.strategies import STRATEGIES

TOKENS = ("empty", "black_king", "white_king", "white_queen")


def test_a_quarter_turn_takes_up_to_right_and_four_make_a_whole_turn() -> None:
    assert turn((-1, 0), 1) == (0, 1)
    assert turn((0, 1), 1) == (1, 0)
    assert turn((1, 0), 1) == (0, -1)
    assert turn((-1, 1), 1) == (1, 1)
    for d in [(2, -1), (0, 3), (-1, -1)]:
        assert turn(d, 4) == d
        assert turn(turn(d, 1), 3) == d


def test_a_side_touches_the_token_exactly_at_its_four_neighbours() -> None:
    up = AtActionCell(Shifted((-1, 0), CellIsValue("black_king")))
    program = program_from_tree(AnyRotation(up), TOKENS)
    codes = np.zeros((5, 6), dtype=np.int64)
    codes[0, 2] = TOKENS.index("black_king")  # on the top edge
    codes[3, 4] = TOKENS.index("black_king")
    want = np.zeros(codes.shape, dtype=bool)
    for r, c in [(0, 2), (3, 4)]:
        for dr, dc in [(1, 0), (-1, 0), (0, 1), (0, -1)]:
            if 0 <= r + dr < 5 and 0 <= c + dc < 6:
                want[r + dr, c + dc] = True
    got = ProgramEvaluator([program], TOKENS).masks(codes)[0]
    assert (got == want).all()


def test_either_side_touches_the_token_at_its_left_and_right_neighbours_only() -> None:
    left = AtActionCell(Shifted((0, -1), CellIsValue("black_king")))
    program = program_from_tree(AnyMirror(left), TOKENS)
    codes = np.zeros((4, 5), dtype=np.int64)
    codes[1, 0] = TOKENS.index("black_king")  # on the left edge
    codes[2, 3] = TOKENS.index("black_king")
    want = np.zeros(codes.shape, dtype=bool)
    want[1, 1] = want[2, 2] = want[2, 4] = True
    got = ProgramEvaluator([program], TOKENS).masks(codes)[0]
    assert (got == want).all()
    assert mirror((-1, 2)) == (-1, -2) and mirror((1, 0)) == (1, 0)


@pytest.mark.parametrize("family", [rotation_programs, mirror_programs])
def test_symmetric_programs_are_the_union_of_their_images_on_random_grids(family) -> None:  # type: ignore[no-untyped-def]
    programs = family(TOKENS)[::3]
    plain = enumerate_programs(TOKENS, 40)
    mixed = [*plain[:20], *programs, *plain[20:]]  # rotated and plain rows interleave
    evaluator = ProgramEvaluator(mixed, TOKENS)
    rng = np.random.default_rng(11)
    for _ in range(5):
        h, w = int(rng.integers(2, 7)), int(rng.integers(2, 7))
        codes = rng.choice(len(TOKENS), size=(h, w)).astype(np.int64)
        grid = np.array(TOKENS, dtype=object)[codes]
        masks = evaluator.masks(codes)
        for i, p in enumerate(mixed):
            for r in range(h):
                for c in range(w):
                    assert bool(masks[i, r, c]) == evaluate_reference(p, grid, (r, c)), p.text
            if isinstance(p.tree, AnyRotation | AnyMirror):
                images = rotations if isinstance(p.tree, AnyRotation) else mirrors
                turns = [program_from_tree(t, TOKENS) for t in images(p.tree.program)]
                union = ProgramEvaluator(turns, TOKENS).masks(codes).any(axis=0)
                assert (masks[i] == union).all(), p.text


def test_symmetric_programs_print_parse_back_and_cost_one_binary_choice() -> None:
    for p in [*rotation_programs(TOKENS)[::17], *mirror_programs(TOKENS)[::17]]:
        again = parse_program(p.text, TOKENS)
        assert (again.text, again.tree) == (p.text, p.tree)
        assert isinstance(p.tree, AnyRotation | AnyMirror)
        base = program_from_tree(p.tree.program, TOKENS)
        assert again.log_prior == pytest.approx(base.log_prior + math.log(0.5))
    text = "any_rotation(at_action_cell(shifted((-1, 0), cell_is_value('black_king'))))"
    assert parse_program(text, TOKENS).text == text


@pytest.mark.parametrize(
    ("text", "why"),
    [
        ("any_rotation(at_action_cell(cell_is_value('empty')))", "direction to turn"),
        (
            "any_rotation(at_cell_with_value('empty', cell_is_value('empty')))",
            "is the same either way",
        ),
        (
            "any_rotation(any_rotation(at_action_cell(shifted((1, 0), cell_is_value(None)))))",
            "'any_rotation' is not allowed here",
        ),
        ("at_action_cell(any_rotation(cell_is_value('empty')))", "not allowed here"),
        ("any_rotation()", "takes 1 argument"),
        ("any_mirror(at_action_cell(shifted((1, 0), cell_is_value(None))))", "left or right"),
        (
            "any_mirror(any_rotation(at_action_cell(shifted((0, 1), cell_is_value(None)))))",
            "'any_rotation' is not allowed here",
        ),
    ],
)
def test_what_cannot_be_turned_is_refused_with_the_reason(text: str, why: str) -> None:
    with pytest.raises(FeatureFileError, match=why):
        parse_program(text, TOKENS)


def test_the_family_has_one_program_per_set_of_turns_of_the_grammar_prefix() -> None:
    programs = rotation_programs(TOKENS)
    prefix = [p.tree for p in enumerate_programs(TOKENS, SYMMETRIC_PREFIX)]
    classes = {frozenset(rotations(t)) for t in prefix if len(rotations(t)) > 1}  # type: ignore[arg-type]
    inner = [p.tree.program for p in programs if isinstance(p.tree, AnyRotation)]
    assert len(inner) == len(programs) == len(classes)
    assert {frozenset(rotations(t)) for t in inner} == classes
    for t in inner:  # each set is named by its best-ranked member
        assert t == min(rotations(t), key=lambda u: prefix.index(u) if u in prefix else 10**9)
    assert family_programs(["rotations"], TOKENS) == programs
    assert {"rays", "rotations"} <= set(STRATEGIES["screen-map-1000-all"].families)


def test_the_mirror_family_has_one_program_per_mirror_pair_of_the_grammar_prefix() -> None:
    programs = mirror_programs(TOKENS)
    prefix = [p.tree for p in enumerate_programs(TOKENS, SYMMETRIC_PREFIX)]
    pairs = {frozenset((t, mirrored(t))) for t in prefix if mirrored(t) != t}  # type: ignore[arg-type]
    inner = [p.tree.program for p in programs if isinstance(p.tree, AnyMirror)]
    assert len(inner) == len(programs) == len(pairs)
    assert {frozenset((t, mirrored(t))) for t in inner} == pairs
    for t in inner:
        other = mirrored(t)
        assert other not in prefix or prefix.index(t) < prefix.index(other)
    assert family_programs(["rays", "mirrors"], TOKENS)[-len(programs) :] == programs


def test_a_rotated_program_reads_as_one_and_is_screened_like_its_program() -> None:
    up = AtActionCell(Shifted((-1, 0), CellIsValue("black_king")))
    program = program_from_tree(AnyRotation(up), TOKENS)
    assert program_name(program.tree) == "any rotation of (up(click) = black_king)"
    side = program_from_tree(
        AnyMirror(AtActionCell(Shifted((0, -1), CellIsValue("empty")))), TOKENS
    )
    assert program_name(side.tree) == "either mirror of (left(click) = empty)"
    assert not is_token_program(side)
    assert not is_token_program(program)
    far = AtActionCell(Shifted((-2, 0), CellIsValue(None)))
    assert is_position_anchor(program_from_tree(AnyRotation(far), TOKENS))
    assert turned(far, 2) == AtActionCell(Shifted((2, 0), CellIsValue(None)))
