"""The counting conditions (around, nearest, even_count) and the symmetry closure any_symmetry:
each is what it says (brute force on random grids), the compiled evaluator agrees with the
reference interpreter, the text parses back to the same program and prior, and a symmetry
image renames the tokens the game's symmetry renames."""

from __future__ import annotations

import numpy as np
import pytest

from tests.features.reference_check import assert_agrees_with_reference
from twolip.errors import FeatureFileError
from twolip.features.dsl.compiler import ProgramEvaluator
from twolip.features.dsl.families import (
    count_programs,
    family_programs,
    nearest_programs,
    symmetry_programs,
)
from twolip.features.dsl.parser import parse_program
from twolip.features.dsl.reference import evaluate_reference
from twolip.features.dsl.syntax import (
    AtActionCell,
    AtCellWithValue,
    CellIsValue,
    CountAround,
    EvenCount,
    NearestOf,
    Scanning,
    symmetric_images,
)
from twolip.features.readable import program_name
from twolip.games import Symmetry, mirror_lr
from twolip.games.symmetry import TRANSFORMS, symmetry_group

TOKENS = ("empty", "plant", "rock", "up_arrow", "left_arrow", "down_arrow", "right_arrow")
ARROWS = {"up_arrow": (-1, 0), "left_arrow": (0, -1), "down_arrow": (1, 0), "right_arrow": (0, 1)}


def _grids(rng: np.random.Generator, n: int) -> list[np.ndarray]:
    return [
        rng.choice(len(TOKENS), size=(int(rng.integers(3, 8)), int(rng.integers(3, 8)))).astype(
            np.int8
        )
        for _ in range(n)
    ]


def _around(codes: np.ndarray, r: int, c: int, v: int) -> int:
    h, w = codes.shape
    cells = [(r + a, c + b) for a in (-1, 0, 1) for b in (-1, 0, 1) if a or b]
    return sum(0 <= i < h and 0 <= j < w and codes[i, j] == v for i, j in cells)


def test_counting_programs_answer_the_brute_force() -> None:
    programs = [*count_programs(TOKENS), *nearest_programs(TOKENS)]
    evaluator = ProgramEvaluator(programs, TOKENS)
    for codes in _grids(np.random.default_rng(3), 8):
        masks = evaluator.masks(codes)
        for i, p in enumerate(programs):
            assert isinstance(p.tree, AtActionCell)
            node = p.tree.local_program
            for r in range(codes.shape[0]):
                for c in range(codes.shape[1]):
                    if isinstance(node, CountAround):
                        want = _around(codes, r, c, TOKENS.index(str(node.value))) == node.count
                    elif isinstance(node, EvenCount):
                        want = int((codes == TOKENS.index(node.value)).sum()) % 2 == 0
                    else:
                        assert isinstance(node, NearestOf)
                        v, a = TOKENS.index(node.value), TOKENS.index(node.anchor)
                        anchors = np.argwhere(codes == a)
                        want = False
                        if codes[r, c] == v and len(anchors):
                            ar, ac = anchors[0]
                            dist = [abs(i - ar) + abs(j - ac) for i, j in np.argwhere(codes == v)]
                            want = abs(r - ar) + abs(c - ac) == min(dist)
                    assert bool(masks[i, r, c]) == want, (p.text, r, c)


def test_counting_conditions_compose_like_any_condition() -> None:
    """Shifted, scanned and anchored, the compiled planes agree with the reference."""
    texts = [
        "at_action_cell(shifted((1, 1), around('plant', 2)))",
        "at_cell_with_value('rock', around(None, 5))",
        "at_action_cell(scanning((0, 1), around('rock', 1), cell_is_value('plant')))",
        "at_cell_with_value('plant', shifted((0, -1), even_count('rock')))",
        "both(at_action_cell(nearest('plant', 'rock')), not at_action_cell(around('rock', 0)))",
    ]
    assert_agrees_with_reference(texts, TOKENS, _grids(np.random.default_rng(11), 12))


def test_counting_programs_parse_back_with_their_prior_and_read_as_said() -> None:
    for p in [*count_programs(TOKENS)[::5], *nearest_programs(TOKENS)[::7]]:
        again = parse_program(p.text, TOKENS)
        assert (again.text, again.log_prior, again.tree) == (p.text, p.log_prior, p.tree)
        assert p.log_prior < 0
    tree = parse_program("at_action_cell(around('plant', 3))", TOKENS).tree
    assert program_name(tree) == "3 plant around click"
    near = parse_program("at_action_cell(nearest('plant', 'rock'))", TOKENS).tree
    assert program_name(near) == "click = the plant nearest the rock"
    for bad, why in [
        ("at_action_cell(around('plant', 9))", "counts 0 to 8"),
        ("at_action_cell(nearest(None, 'rock'))", "expected a token here"),
        ("at_action_cell(even_count('tree'))", "unknown value"),
    ]:
        with pytest.raises(FeatureFileError, match=why):
            parse_program(bad, TOKENS)


ARROW_GROUP = symmetry_group(
    [
        Symmetry(t, rename)  # type: ignore[arg-type]
        for t, rename in {
            "flip_lr": {"left_arrow": "right_arrow", "right_arrow": "left_arrow"},
            "rot90": {
                "right_arrow": "up_arrow",
                "up_arrow": "left_arrow",
                "left_arrow": "down_arrow",
                "down_arrow": "right_arrow",
            },
        }.items()
    ],
    TOKENS,
)


def test_two_symmetries_generate_the_eight_of_the_square_with_arrows_renamed() -> None:
    assert len(ARROW_GROUP) == 8 and ARROW_GROUP[0] == ((1, 0, 0, 1), ())
    assert len(symmetry_group([mirror_lr()], TOKENS)) == 2
    assert len(symmetry_group([Symmetry(t) for t in TRANSFORMS], TOKENS)) == 8  # type: ignore[arg-type]


def test_an_arrow_pointing_at_the_click_reads_every_way_under_the_closure() -> None:
    """ "An up-arrow below me, first along the column" turned every way is "an arrow points at
    me": a scan towards each arrow for the arrow pointing back, the tokens renamed."""
    seed = AtActionCell(Scanning((1, 0), CellIsValue("up_arrow"), CellIsValue("rock")))
    images = symmetric_images(seed, ARROW_GROUP)
    scans = set()
    for image in images:
        assert isinstance(image, AtActionCell) and isinstance(image.local_program, Scanning)
        scan = image.local_program
        assert isinstance(scan.true_condition, CellIsValue)
        arrow = str(scan.true_condition.value)
        assert ARROWS[arrow] == (-scan.direction[0], -scan.direction[1]), "points back at it"
        scans.add(scan.direction)
    assert len(images) == 4 and scans == {(1, 0), (-1, 0), (0, 1), (0, -1)}
    program = parse_program(f"any_symmetry({_text(seed)})", TOKENS, ARROW_GROUP)
    evaluator = ProgramEvaluator([program], TOKENS)
    names = np.array(TOKENS, dtype=object)
    for codes in _grids(np.random.default_rng(5), 10):
        mask = evaluator.masks(codes)[0]
        for r in range(codes.shape[0]):
            for c in range(codes.shape[1]):
                assert bool(mask[r, c]) == evaluate_reference(program, names[codes], (r, c))


def _text(tree: AtActionCell) -> str:
    from twolip.features.dsl.syntax import format_tree

    return format_tree(tree)


def test_the_symmetry_family_is_one_program_per_orbit_and_empty_without_symmetries() -> None:
    programs = symmetry_programs(TOKENS, ARROW_GROUP)
    assert programs and len({p.text for p in programs}) == len(programs)
    orbits = [frozenset(p.tree.images) for p in programs]  # type: ignore[union-attr]
    assert len(set(orbits)) == len(orbits)
    assert symmetry_programs(TOKENS, ARROW_GROUP[:1]) == []
    assert family_programs(["symmetries"], TOKENS) == []
    with pytest.raises(FeatureFileError, match="the same under all of them"):
        parse_program("any_symmetry(at_action_cell(cell_is_value('rock')))", TOKENS, ARROW_GROUP)
    anchored = AtCellWithValue("plant", CellIsValue("plant"))
    assert len(symmetric_images(anchored, ARROW_GROUP)) == 1
