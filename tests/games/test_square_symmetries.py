"""``square_symmetries`` renames tokens that point somewhere as the board turns: the renamings
that where cells land implies (a step from the middle of a 3x3 board, moved with the board),
and clear refusals."""

from __future__ import annotations

import pytest

from twolip.errors import InvalidSettingsError
from twolip.games import TRANSFORMS, Symmetry, mirror_lr, square_symmetries

ARROWS = {
    "up_arrow": "up",
    "down_arrow": "down",
    "left_arrow": "left",
    "right_arrow": "right",
}


def test_arrows_rename_as_the_board_turns() -> None:
    by_transform = {s.transform: s for s in square_symmetries(ARROWS)}
    assert tuple(by_transform) == TRANSFORMS
    assert by_transform["rot90"].rename["right_arrow"] == "up_arrow"
    assert by_transform["flip_lr"] == mirror_lr({"left_arrow": "right_arrow"})
    assert by_transform["rot180"].rename == {
        "up_arrow": "down_arrow",
        "down_arrow": "up_arrow",
        "left_arrow": "right_arrow",
        "right_arrow": "left_arrow",
    }
    steps = {"up": (-1, 0), "down": (1, 0), "left": (0, -1), "right": (0, 1)}
    token_of = {steps[d]: t for t, d in ARROWS.items()}
    for sym in square_symmetries(ARROWS):
        for token, direction in ARROWS.items():
            dr, dc = steps[direction]
            r, c = Symmetry(sym.transform).cell((1 + dr, 1 + dc), (3, 3))
            assert sym.rename.get(token, token) == token_of[(r - 1, c - 1)]


def test_without_pointing_tokens_nothing_is_renamed() -> None:
    assert square_symmetries() == tuple(Symmetry(t) for t in TRANSFORMS)  # type: ignore[arg-type]
    assert square_symmetries(transforms=["rot180"]) == (Symmetry("rot180"),)


@pytest.mark.parametrize(
    ("pointing", "transforms", "match"),
    [
        ({"up_arrow": "up"}, ["rot90"], "under rot90 the token 'up_arrow' points left"),
        ({"a": "north"}, TRANSFORMS, "points 'north'; expected one of up, down"),
        ({"a": "up", "b": "up"}, TRANSFORMS, "two tokens point the same way"),
        ({"a": "up", "b": "down"}, ["spin"], "unknown symmetry 'spin'"),
    ],
)
def test_bad_declarations_are_refused(
    pointing: dict[str, str], transforms: list[str], match: str
) -> None:
    with pytest.raises(InvalidSettingsError, match=match):
        square_symmetries(pointing, transforms)
