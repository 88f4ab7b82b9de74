"""The expert's later clicks that were ties of its click leave that step's negatives: only those
on the same token, in surroundings nothing changed, that made first reach the same state with
the same rewards."""

from __future__ import annotations

import sys

import numpy as np
import pytest

from tests.conftest import REPO
from twolip.data import DatasetSettings, Demonstration, build_dataset, tied_later_clicks
from twolip.errors import InvalidSettingsError
from twolip.games import get_game

sys.path.insert(0, str(REPO / "suite" / "src"))
import twolip_suite  # noqa: F401  (registers LowestTower)

EMPTY, BLOCK = 0, 1


def _towers(heights: list[int], rows: int = 4) -> np.ndarray:
    grid = np.full((rows, len(heights)), EMPTY, dtype=np.int8)
    for c, h in enumerate(heights):
        grid[rows - h :, c] = BLOCK
    return grid


def _expert_demo(heights: list[int]) -> Demonstration:
    """The LowestTower expert (the leftmost lowest tower first) from towers of ``heights``."""
    game = get_game("LowestTower")
    states, actions, codes, done = [], [], _towers(heights), False
    while not done:
        action = game.expert_codes(codes)
        states.append(codes)
        actions.append(action)
        codes, _, done = game.step_codes(codes, action)
    return Demonstration(instance_id=0, states=states, actions=actions, success=True)


def test_a_later_click_on_another_lowest_tower_is_a_tie() -> None:
    demo = _expert_demo([0, 1, 0])  # columns 0 and 2 are lowest; the expert takes 0, then 2
    assert demo.actions == [(3, 0), (3, 2)]
    assert tied_later_clicks(get_game("LowestTower"), demo) == [{3 * 3 + 2}, set()]


def test_a_later_click_next_to_the_clicks_before_it_is_no_tie() -> None:
    game = get_game("LowestTower")
    # Columns 1 and 2 are lowest and side by side: the block on column 1 is in the surroundings
    # of column 2's top, so what made that click right may be the block (as when stacking).
    demo = _expert_demo([1, 0, 0, 1])
    assert demo.actions == [(3, 1), (3, 2)]
    assert tied_later_clicks(game, demo) == [set(), set()]
    # The second block on column 0 needs the first (made first it does nothing), and column 1
    # is not lowest before column 0 has grown (made first, it loses).
    demo = _expert_demo([0, 1, 2])
    assert demo.actions == [(3, 0), (2, 0), (2, 1)]
    assert tied_later_clicks(game, demo) == [set(), set(), set()]


def test_the_dataset_leaves_ties_out_of_the_negatives_unless_told_otherwise() -> None:
    game = get_game("LowestTower")
    demo = _expert_demo([0, 1, 0])
    dropped = build_dataset(game, [demo])
    kept = build_dataset(game, [demo], reordered="negative")
    assert (dropped.reordered_dropped, kept.reordered_dropped) == (1, 0)
    assert len(kept) - len(dropped) == 1
    first = {tuple(c) for c in dropped.cells[dropped.state_of == 0]}
    assert (3, 2) not in first and (3, 0) in first
    assert (3, 2) in {tuple(c) for c in kept.cells[kept.state_of == 0]}
    assert (dropped.settings["reordered"], kept.settings["reordered"]) == ("drop", "negative")
    assert DatasetSettings().build(game, [demo], seed=0).reordered_dropped == 1
    with pytest.raises(InvalidSettingsError, match="reordered"):
        DatasetSettings(reordered="yes").check()  # type: ignore[arg-type]
