"""Counts along a line (``along``, ``even_along``): each is what it says (brute force on random
grids, from cells inside and outside the grid), the compiled evaluator agrees with the reference
interpreter, the text parses back to the same program and prior and reads as said, and a
symmetry moves the line's direction and renames its token."""

from __future__ import annotations

import numpy as np
import pytest

from tests.features.reference_check import assert_agrees_with_reference, random_grids
from twolip.errors import FeatureFileError
from twolip.features.dsl.compiler import ProgramEvaluator
from twolip.features.dsl.families import LINE_COUNTS, UNIT_DIRECTIONS, line_programs
from twolip.features.dsl.parser import parse_program
from twolip.features.dsl.syntax import AtActionCell, CountAlong, moved
from twolip.features.readable import program_name

TOKENS = ("empty", "block", "gem")


def _beyond(codes: np.ndarray, r: int, c: int, d: tuple[int, int], v: int) -> int:
    h, w = codes.shape
    count, (r, c) = 0, (r + d[0], c + d[1])
    while 0 <= r < h and 0 <= c < w:
        count += int(codes[r, c] == v)
        r, c = r + d[0], c + d[1]
    return count


def test_the_line_family_counts_things_along_every_unit_direction() -> None:
    programs = line_programs(TOKENS)
    assert len(programs) == len(UNIT_DIRECTIONS) * 2 * (1 + len(LINE_COUNTS))  # no background
    evaluator = ProgramEvaluator(programs, TOKENS)
    for codes in random_grids(1, 20):
        masks = evaluator.masks(codes)
        for i, p in enumerate(programs):
            assert isinstance(p.tree, AtActionCell) and isinstance(p.tree.local_program, CountAlong)
            node = p.tree.local_program
            assert node.value != "empty"
            for r in range(codes.shape[0]):
                for c in range(codes.shape[1]):
                    n = _beyond(codes, r, c, node.direction, TOKENS.index(node.value))
                    want = n % 2 == 0 if node.count is None else n == node.count
                    assert bool(masks[i, r, c]) == want, (p.text, r, c)


def test_lines_read_from_shifted_scanned_and_anchored_cells_agree_with_the_reference() -> None:
    """From a cell off the grid the line still counts the grid's cells it crosses."""
    texts = [
        "at_action_cell(shifted((-3, 0), along((1, 0), 'block', 2)))",
        "at_action_cell(shifted((2, 1), even_along((1, -1), 'gem')))",
        "at_cell_with_value('gem', along((0, 2), 'block', 1))",
        "at_action_cell(scanning((0, 1), even_along((1, 0), 'gem'), cell_is_value('block')))",
        "both(at_action_cell(cell_is_value('block')), not at_action_cell(along((-1, 0), 'block', 0)))",
    ]
    assert_agrees_with_reference(texts, TOKENS, random_grids(2, 25))


def test_lines_parse_back_with_their_prior_read_as_said_and_refuse_bad_text() -> None:
    for p in line_programs(TOKENS)[::3]:
        again = parse_program(p.text, TOKENS)
        assert (again.text, again.log_prior, again.tree) == (p.text, p.log_prior, p.tree)
    even = parse_program("at_action_cell(even_along((1, 0), 'block'))", TOKENS)
    two = parse_program("at_action_cell(along((0, -1), 'gem', 2))", TOKENS)
    assert program_name(even.tree) == "an even number of block down from click"
    assert program_name(two.tree) == "2 gem left from click"
    plain = parse_program("at_action_cell(shifted((1, 0), cell_is_value('block')))", TOKENS)
    assert plain.log_prior > even.log_prior  # a count costs more than a look at one cell
    for bad, why in [
        ("at_action_cell(along((1, 0), 'block', 9))", "counts 0 to 8"),
        ("at_action_cell(along((1, 0), None, 1))", "expected a token here"),
        ("at_action_cell(even_along((0, 0), 'gem'))", "must be nonzero"),
        ("at_action_cell(even_along((1, 0), 'gem', 2))", "takes 2 argument"),
        ("at_action_cell(along((1, 0), 'gem', 'two'))", "expected an integer"),
    ]:
        with pytest.raises(FeatureFileError, match=why):
            parse_program(bad, TOKENS)


def test_a_symmetry_moves_the_line_and_renames_its_token() -> None:
    quarter = ((0, 1, -1, 0), (("block", "gem"),))  # (dr, dc) -> (dc, -dr): up turns right
    tree = AtActionCell(CountAlong((-1, 0), "block", 3))
    assert moved(tree, quarter) == AtActionCell(CountAlong((0, 1), "gem", 3))
