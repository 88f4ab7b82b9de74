"""Readable feature names: what a learned rule prints."""

from __future__ import annotations

import pytest

from twolip.features.library import Feature, dsl_feature
from twolip.features.readable import MAX_NAME, feature_name, readable_names
from twolip.games import get_game
from twolip.policy.dnf import DNF

CHECKMATE = get_game("CheckmateTactic").tokens


@pytest.mark.parametrize(
    ("program", "name"),
    [
        ("at_action_cell(cell_is_value('white_queen'))", "click = white_queen"),
        (
            "at_action_cell(shifted((1, 0), cell_is_value('black_king')))",
            "down(click) = black_king",
        ),
        ("at_action_cell(shifted((-2, 1), cell_is_value(None)))", "up2-right(click) = off-grid"),
        (
            "at_cell_with_value('black_king', shifted((0, -1), cell_is_value('empty')))",
            "left(black_king) = empty",
        ),
        (
            "at_cell_with_value('highlighted_white_queen', cell_is_value('highlighted_white_queen'))",
            "highlighted_white_queen present",
        ),
        (
            "at_action_cell(scanning((-1, 0), cell_is_value('black_king'), cell_is_value('empty')))",
            "scan up from click: black_king before empty",
        ),
        (
            "at_action_cell(scanning((1, 1), shifted((0, 1), cell_is_value('white_king')), "
            "cell_is_value('empty')))",
            "scan down-right from click: (right(cell) = white_king) before empty",
        ),
        ("at_cell_with_value(None, cell_is_value('empty'))", "nowhere = empty"),
    ],
)
def test_dsl_programs_read_as_what_they_test(program: str, name: str) -> None:
    assert feature_name(dsl_feature(program, -4.0, 0), CHECKMATE) == name


def test_source_features_keep_their_names_unique_and_short() -> None:
    feats = [
        Feature("f1", "faller lands beside fire", "source", "def f(s, a):\n    return True\n"),
        Feature("f2", "faller lands beside fire", "source", "def f(s, a):\n    return False\n"),
        Feature("f3", "x" * 200, "source", "def f(s, a):\n    return False\n"),
        Feature("f4", "  two\n  lines ", "source", "def f(s, a):\n    return False\n"),
    ]
    names = readable_names(feats, CHECKMATE)
    assert names[:2] == ["faller lands beside fire [f1]", "faller lands beside fire [f2]"]
    assert len(names[2]) == MAX_NAME and names[2].endswith("…")
    assert names[3] == "two lines"


def test_a_rule_prints_with_readable_names() -> None:
    lib = [
        dsl_feature("at_action_cell(cell_is_value('white_queen'))", -4.0, 0),
        dsl_feature("at_action_cell(shifted((1, 0), cell_is_value('black_king')))", -6.0, 1),
    ]
    rule = DNF((((0, True),), ((0, False), (1, True))))
    assert rule.to_str(readable_names(lib, CHECKMATE)) == (
        "(not click = white_queen and down(click) = black_king) or (click = white_queen)"
    )
