"""TwoPileNim beyond the generic tests: the opponent's rule, rewards, crashes, generator ranges."""

from __future__ import annotations

import numpy as np
import pytest

from tests.conftest import load_ggg
from twolip.errors import ExpertError, InvalidGridError, UnsupportedStateError
from twolip.games import get_game, rollout_codes
from twolip.games.twopilenim import EMPTY, TOKEN

GAME = get_game("TwoPileNim")


def piles(height: int, left: int, right: int) -> np.ndarray:
    """A height x 2 code grid with solid piles of ``left`` and ``right`` tokens."""
    codes = np.zeros((height, 2), dtype=np.int8)
    codes[height - left :, 0] = TOKEN
    codes[height - right :, 1] = TOKEN
    return codes


def pile_sizes(codes: np.ndarray) -> tuple[int, int]:
    return int(codes[:, 0].sum()), int(codes[:, 1].sum())


def test_attributes() -> None:
    assert GAME.versus_computer
    assert GAME.tokens == ("empty", "token")
    assert (GAME.code["empty"], GAME.code["token"]) == (EMPTY, TOKEN)


def test_click_takes_the_token_and_all_above_then_opponent_equalises() -> None:
    start = piles(6, 5, 3)
    nxt, reward, done = GAME.step_codes(start, (1, 0))  # left 5 -> 4, opponent cuts it to 3
    assert pile_sizes(nxt) == (3, 3)
    assert (reward, done) == (0.0, False)
    nxt, _, _ = GAME.step_codes(start, (5, 1))  # right 3 -> 0, opponent empties the left pile
    assert pile_sizes(nxt) == (0, 0)


def test_opponent_cuts_the_right_pile_when_it_is_larger() -> None:
    nxt, _, _ = GAME.step_codes(piles(8, 2, 6), (6, 0))  # left 2 -> 1; right cut to 1
    assert pile_sizes(nxt) == (1, 1)


def test_opponent_takes_one_from_the_left_with_equal_piles() -> None:
    nxt, reward, done = GAME.step_codes(piles(7, 5, 2), (4, 0))  # left 5 -> 2 = right
    assert pile_sizes(nxt) == (1, 2)
    assert (reward, done) == (0.0, False)


def test_empty_click_is_a_free_no_op() -> None:
    start = piles(5, 3, 1)
    nxt, reward, done = GAME.step_codes(start, (0, 0))
    assert (nxt == start).all() and nxt is not start
    assert (reward, done) == (0.0, False)


def test_taking_the_last_token_wins_but_losing_it_to_the_opponent_pays_nothing() -> None:
    nxt, reward, done = GAME.step_codes(piles(4, 2, 0), (3, 0))
    assert not nxt.any() and (reward, done) == (1.0, True)
    nxt, reward, done = GAME.step_codes(piles(4, 2, 1), (3, 1))  # opponent takes the left pile
    assert not nxt.any() and (reward, done) == (0.0, True)


def test_reward_needs_a_bottom_row_click_on_the_only_pile() -> None:
    nxt, reward, done = GAME.step_codes(piles(4, 2, 1), (2, 0))  # 1-1, opponent takes the left
    assert pile_sizes(nxt) == (0, 1) and (reward, done) == (0.0, False)
    assert GAME.step_codes(nxt, (3, 1))[1:] == (1.0, True)
    # The original's test ignores whether the click took anything: on an empty board a
    # bottom-row click in column 0 or 1 "wins" again.
    assert GAME.step_codes(piles(3, 0, 0), (2, 1))[1:] == (1.0, True)
    assert GAME.step_codes(piles(3, 0, 0), (1, 1))[1:] == (0.0, True)


def test_opponent_without_a_move_is_refused() -> None:
    floating = np.array([[TOKEN, TOKEN], [EMPTY, EMPTY]], dtype=np.int8)
    with pytest.raises(UnsupportedStateError, match="opponent"):
        GAME.step_codes(floating, (0, 0))


def test_expert_is_the_opponent_rule_and_wins_quickly() -> None:
    assert GAME.expert_codes(piles(6, 5, 3)) == (2, 0)
    assert GAME.expert_codes(piles(6, 2, 4)) == (3, 1)
    assert GAME.expert_codes(piles(6, 3, 3)) == (3, 0)
    action = GAME.expert_codes(piles(6, 5, 3))
    assert all(type(x) is int for x in action)
    ro = rollout_codes(GAME, piles(30, 29, 17), GAME.expert_codes)
    assert ro.success and ro.num_steps == 18


def test_expert_cannot_act_on_a_full_board() -> None:
    with pytest.raises(ExpertError):
        GAME.expert_codes(np.ones((3, 2), dtype=np.int8))


def test_check_pieces() -> None:
    assert GAME.check_pieces(piles(5, 3, 1)) == []
    assert GAME.check_pieces(piles(5, 4, 0)) == []
    assert any("2 columns" in p for p in GAME.check_pieces(np.ones((4, 3), dtype=np.int8)))
    assert any("token" in p for p in GAME.check_pieces(piles(4, 0, 0)))
    floating = piles(5, 3, 1)
    floating[4, 0] = EMPTY
    assert any("left pile" in p for p in GAME.check_pieces(floating))
    with pytest.raises(InvalidGridError, match="2 columns"):
        GAME.validate([["empty", "token", "token"], ["token", "token", "token"]])


def test_canonical_instances_follow_the_recorded_draws() -> None:
    params = load_ggg("layouts/GEN_PARAMS.json")["TwoPileNim"]
    for rec, codes in zip(params, GAME.canonical_codes(), strict=True):
        assert codes.shape == (rec["height"], 2)
        assert pile_sizes(codes) == (rec["left_pile"], rec["right_pile"])


def test_generator_reaches_the_new_ranges_and_the_expert_wins() -> None:
    grids = GAME.generate_codes(300, np.random.default_rng(1))
    heights = [g.shape[0] for g in grids]
    assert min(heights) >= 3 and max(heights) == 41
    assert max(max(pile_sizes(g)) for g in grids) > 30
    for g in grids:
        left, right = pile_sizes(g)
        assert left != right and min(left, right) >= 1 and max(left, right) <= g.shape[0] - 1
        assert GAME.check_pieces(g) == []
        ro = rollout_codes(GAME, g, GAME.expert_codes, horizon=200)
        assert ro.success and ro.num_steps == min(left, right) + 1
    again = GAME.generate_codes(300, np.random.default_rng(1))
    assert all((a == b).all() for a, b in zip(grids, again, strict=True))
