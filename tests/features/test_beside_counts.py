"""Counts of the four side neighbours (``beside``, a DSL condition the count family leaves out:
``studies/results/neighbour_counts.md``): each is what it says (brute force on random grids,
off-grid neighbours included), the compiled evaluator agrees with the reference interpreter,
the text parses back to the same program and prior and reads as said, and a symmetry keeps
the count and renames its token."""

from __future__ import annotations

import numpy as np
import pytest

from tests.features.reference_check import assert_agrees_with_reference, random_grids
from twolip.errors import FeatureFileError
from twolip.features.dsl.compiler import ProgramEvaluator
from twolip.features.dsl.parser import parse_program
from twolip.features.dsl.syntax import AtActionCell, CountAround, moved
from twolip.features.readable import program_name

TOKENS = ("empty", "crate", "gem")
SIDES = ((1, 0), (-1, 0), (0, 1), (0, -1))
CORNERS = ((1, 1), (1, -1), (-1, 1), (-1, -1))


def _neighbours(
    codes: np.ndarray, r: int, c: int, offsets: tuple[tuple[int, int], ...], v: int | None
) -> int:
    """How many of the cells at ``offsets`` from (r, c) hold ``v`` (None: are off the grid)."""
    h, w = codes.shape
    near = [(r + dr, c + dc) for dr, dc in offsets]
    return sum(v is None if not (0 <= a < h and 0 <= b < w) else codes[a, b] == v for a, b in near)


def test_side_counts_count_the_four_neighbours_that_share_a_side() -> None:
    """Against brute force, off-grid neighbours (None) included; the counts of all eight
    neighbours beside them are unchanged."""
    programs = [
        parse_program(f"at_action_cell({name}({v!r}, {k}))", TOKENS)
        for name, most in (("beside", 4), ("around", 8))
        for v in (*TOKENS, None)
        for k in range(most + 1)
    ]
    evaluator = ProgramEvaluator(programs, TOKENS)
    for codes in random_grids(1, 20):
        masks = evaluator.masks(codes)
        for i, p in enumerate(programs):
            assert isinstance(p.tree, AtActionCell)
            node = p.tree.local_program
            assert isinstance(node, CountAround)
            offsets = SIDES if node.beside else SIDES + CORNERS
            v = None if node.value is None else TOKENS.index(node.value)
            for r in range(codes.shape[0]):
                for c in range(codes.shape[1]):
                    want = _neighbours(codes, r, c, offsets, v) == node.count
                    assert bool(masks[i, r, c]) == want, (p.text, r, c)


def test_side_counts_from_shifted_scanned_and_anchored_cells_agree_with_the_reference() -> None:
    """Off the grid too: a side neighbour off the grid holds None."""
    texts = [
        "at_action_cell(shifted((-2, 0), beside('crate', 1)))",
        "at_action_cell(beside(None, 2))",
        "at_cell_with_value('gem', beside('crate', 0))",
        "at_action_cell(scanning((0, 1), beside('crate', 2), cell_is_value('gem')))",
        "both(at_action_cell(cell_is_value('crate')), not at_action_cell(beside('crate', 1)))",
    ]
    assert_agrees_with_reference(texts, TOKENS, random_grids(2, 25))


def test_side_counts_parse_back_with_their_prior_read_as_said_and_refuse_bad_text() -> None:
    one = parse_program("at_action_cell(beside('crate', 1))", TOKENS)
    eight = parse_program("at_action_cell(around('crate', 1))", TOKENS)
    assert one.text == "at_action_cell(beside('crate', 1))"
    again = parse_program(one.text, TOKENS)
    assert (again.log_prior, again.tree) == (one.log_prior, one.tree)
    assert one.tree != eight.tree
    assert one.log_prior == eight.log_prior  # a side count costs what a count around does
    assert program_name(one.tree) == "1 crate beside click"
    assert program_name(eight.tree) == "1 crate around click"
    for bad, why in [
        ("at_action_cell(beside('crate', 5))", "counts 0 to 4"),
        ("at_action_cell(beside('crate'))", "takes 2 argument"),
        ("at_action_cell(beside('crate', 'one'))", "expected an integer"),
    ]:
        with pytest.raises(FeatureFileError, match=why):
            parse_program(bad, TOKENS)


def test_a_symmetry_keeps_the_side_count_and_renames_its_token() -> None:
    quarter = ((0, 1, -1, 0), (("crate", "gem"),))
    tree = AtActionCell(CountAround("crate", 2, beside=True))
    assert moved(tree, quarter) == AtActionCell(CountAround("gem", 2, beside=True))
