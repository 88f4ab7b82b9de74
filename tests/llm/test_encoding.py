"""Demonstrations as prompt text: clicked cell, local view, rays, distances, effects, budget."""

from __future__ import annotations

import numpy as np
import pytest

from twolip.data import Demonstration, collect_demonstrations
from twolip.games import get_game
from twolip.llm.encoding import encode_demonstrations, environment_description, feature_interface
from twolip.llm.views import (
    Ray,
    grid_text,
    local_view,
    nearest_text,
    rays,
    state_differences,
    transition,
)

STF = get_game("StopTheFall")
# A hand-made StopTheFall board; the click is the centre cell (2, 2).
BOARD = [
    ["empty", "empty", "falling_token", "empty", "empty"],
    ["empty", "empty", "empty", "empty", "empty"],
    ["red_token", "empty", "empty", "empty", "static_token"],
    ["empty", "empty", "empty", "drawn_token", "empty"],
    ["empty", "empty", "advance_token", "empty", "empty"],
]


def test_rays_on_a_hand_made_grid() -> None:
    got = {ray.direction: (ray.token, ray.distance) for ray in rays(STF, STF.encode(BOARD), (2, 2))}
    assert got == {
        "up": ("falling_token", 2),
        "down": ("advance_token", 2),
        "left": ("red_token", 2),
        "right": ("static_token", 2),
        "up-left": (None, 3),
        "up-right": (None, 3),
        "down-left": (None, 3),
        "down-right": ("drawn_token", 1),
    }
    assert str(Ray("up", None, 1)) == "up=border@1"


def test_rays_from_a_corner_meet_the_border_at_once() -> None:
    got = {ray.direction: ray for ray in rays(STF, STF.encode(BOARD), (0, 0))}
    assert got["up"] == Ray("up", None, 1)
    assert got["left"] == Ray("left", None, 1)
    assert got["right"] == Ray("right", "falling_token", 2)


def test_local_view_marks_the_click_and_the_border() -> None:
    view = local_view(STF, STF.encode(BOARD), (0, 0), indent="")
    lines = view.split("\n")
    assert len(lines) == 5
    assert lines[0].split() == ["~"] * 5  # two rows above the top are off the grid
    assert lines[2].split() == ["~", "~", "[.]", ".", "F"]


def test_nearest_rare_tokens_give_distance_and_offset() -> None:
    text = nearest_text(STF, STF.encode(BOARD), (2, 2))
    assert "falling_token 2 at (0, 2), offset (-2, +0)" in text
    assert "drawn_token 2 at (3, 3), offset (+1, +1)" in text
    assert "empty" not in text  # the background is never a rare token
    assert "falling_token only at the clicked cell" in nearest_text(STF, STF.encode(BOARD), (0, 2))


def test_transition_uses_step_codes_and_leaves_the_state_alone() -> None:
    codes = STF.encode(BOARD)
    before = codes.copy()
    t = transition(STF, codes, (1, 1))
    assert t.changes == [(1, 1, "empty", "drawn_token")]
    assert (t.reward, t.done) == (0.0, False)
    assert np.array_equal(codes, before)
    assert transition(STF, codes, (2, 0)).changes == []  # fire: nothing happens


def test_state_differences_lists_cells() -> None:
    a = STF.encode(BOARD)
    b = a.copy()
    b[1, 1] = STF.code["drawn_token"]
    assert state_differences(STF, a, b) == "1 cell(s) differ: (1, 1) empty/drawn_token"
    assert state_differences(STF, a, a) == "identical boards"
    assert "different sizes" in state_differences(STF, a, a[:3])


def test_grid_text_has_row_numbers_and_a_ruler() -> None:
    text = grid_text(STF, STF.encode(BOARD), indent="")
    assert text.split("\n")[0] == "  |01234"
    assert text.split("\n")[1] == "0 |..F.."


def _stf_demo() -> Demonstration:
    return Demonstration(instance_id=7, states=[STF.encode(BOARD)], actions=[(3, 2)], success=False)


def test_a_step_shows_the_clicked_cell_its_token_and_effect() -> None:
    enc = encode_demonstrations(STF, [_stf_demo()], budget=100_000)
    assert enc.omitted == []
    assert "instance 7" in enc.text
    assert "the expert clicks (3, 2), which holds empty" in enc.text
    assert "[.]" in enc.text
    assert "rays: up=falling_token@3, down=advance_token@1" in enc.text
    assert "effect: 1 cell(s) changed: (3, 2) empty->drawn_token" in enc.text


def test_environment_description_is_built_from_the_game() -> None:
    demos = collect_demonstrations(STF, [0])
    text = environment_description(STF, demos)
    assert STF.rules in text
    for token in STF.tokens:
        assert token in text
    assert "clicking empty: the grid changed" in text
    assert "clicking red_token: nothing changed" in text
    assert "the expert clicked 3 times" in text
    nim = get_game("TwoPileNim")
    assert "computer player replies" in environment_description(
        nim, collect_demonstrations(nim, [0])
    )


def test_feature_interface_lists_the_sandbox_helpers() -> None:
    text = feature_interface()
    assert "out_of_bounds(r, c, s)" in text
    assert "def f(s, a):" in text


@pytest.fixture(scope="module")
def long_demos() -> list[Demonstration]:
    return collect_demonstrations(get_game("ReachForTheStar"), [0, 1])  # 31 and 15 steps


def test_truncation_respects_the_budget_and_says_what_it_dropped(
    long_demos: list[Demonstration],
) -> None:
    game = get_game("ReachForTheStar")
    full = encode_demonstrations(game, long_demos, budget=10**7)
    assert full.omitted == [] and full.steps_shown == full.steps_total == 46
    for budget in (40_000, 20_000, 9_000, 4_000, 1_500, 300):
        enc = encode_demonstrations(game, long_demos, budget)
        assert len(enc.text) <= budget, budget
        assert enc.omitted, budget
        assert enc.text.startswith("Omitted to fit the prompt budget") or "cut here" in enc.text


def test_truncation_keeps_first_and_last_steps(long_demos: list[Demonstration]) -> None:
    game = get_game("ReachForTheStar")
    enc = encode_demonstrations(game, long_demos, 20_000)
    assert "full grids shown only for the first state of each demonstration" in enc.omitted
    dropped = [n for n in enc.omitted if n.startswith("demonstration 1: steps")]
    assert dropped, enc.omitted
    assert "Step 0 of 31" in enc.text and "Step 30 of 31" in enc.text
    assert "Step 0 of 15" in enc.text and "Step 14 of 15" in enc.text
    assert "omitted to fit the prompt budget]" in enc.text
    assert enc.text.count("grid before the click") == 2  # one per demonstration
    assert enc.steps_shown < enc.steps_total


def test_truncation_is_deterministic(long_demos: list[Demonstration]) -> None:
    game = get_game("ReachForTheStar")
    assert encode_demonstrations(game, long_demos, 7_000) == encode_demonstrations(
        game, long_demos, 7_000
    )
