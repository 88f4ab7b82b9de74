"""ReachTheCorner: goal placement, staircase geometry, shared physics with ReachForTheStar."""

from __future__ import annotations

import numpy as np
import pytest

from twolip.games import get_game, rollout_codes
from twolip.games.reachthecorner import CANONICAL_SEED, draw_corner_layout

GAME = get_game("ReachTheCorner")
RFTS = get_game("ReachForTheStar")
EMPTY, AGENT, DRAWN, STAR, LEFT, RIGHT = range(6)


def _check_goal_and_geometry(g: np.ndarray) -> None:
    h, w = g.shape
    (ar, ac), stars = np.argwhere(g == AGENT)[0], np.argwhere(g == STAR)
    assert len(stars) == 1
    sr, sc = stars[0]
    assert ar == h - 3, "the agent starts on the floor"
    assert (g[-2:] != EMPTY).all()
    assert sr == 0, "the goal is in the top row"
    assert sc == (w - 1 if ac < w / 2 else 0), "the goal is the far top corner"
    assert ac != (w - 1) / 2
    assert abs(int(sc) - int(ac)) > h - 3, "the staircase (H-3 high) fits beside the agent"
    assert (g[-1, -2], g[-1, -1]) == (LEFT, RIGHT)


def test_canonical_instances_put_the_star_in_the_far_top_corner() -> None:
    grids = GAME.canonical_codes()
    assert len(grids) == 20
    for g in grids:
        _check_goal_and_geometry(g)
    assert {int(g[0, 0] == STAR) for g in grids} == {0, 1}, "both corners occur"
    heights = [g.shape[0] for g in grids]
    assert min(heights) >= 6
    assert max(heights) <= 12


def test_canonical_instances_come_from_the_documented_seed() -> None:
    rng = np.random.default_rng(CANONICAL_SEED)
    again = [draw_corner_layout(rng, (6, 12), 4, 5) for _ in range(20)]
    assert all((a == b).all() for a, b in zip(again, GAME.canonical_codes(), strict=True))


def test_expert_climbs_into_the_corner_on_every_canonical_instance() -> None:
    for g in GAME.canonical_codes():
        h = g.shape[0]
        ro = rollout_codes(GAME, g, GAME.expert_codes, horizon=200)
        assert ro.success
        assert ro.dones[-1]
        corner = (0, int(np.argwhere(g == STAR)[0][1]))
        assert ro.states[-1][corner] == AGENT
        column = ro.states[-1][:, corner[1]]
        assert (column[1 : h - 2] == DRAWN).all(), "a full-height stair column at the border"


def test_generated_instances_are_valid_and_larger() -> None:
    grids = GAME.generate_codes(200, np.random.default_rng(3))
    for g in grids:
        _check_goal_and_geometry(g)
        assert GAME.check_pieces(g) == []
    assert max(g.shape[0] for g in grids) > 12


def test_physics_and_expert_are_reach_for_the_stars() -> None:
    assert GAME.tokens == RFTS.tokens
    rng = np.random.default_rng(0)
    for g in GAME.canonical_codes():
        for _ in range(30):
            a = GAME.expert_codes(g) if rng.random() < 0.7 else tuple(rng.integers(g.shape))
            a = (int(a[0]), int(a[1]))
            assert RFTS.expert_codes(g) == GAME.expert_codes(g)
            mine, theirs = GAME.step_codes(g, a), RFTS.step_codes(g, a)
            assert (mine[0] == theirs[0]).all()
            assert mine[1:] == theirs[1:]
            g = mine[0]
            if mine[2]:
                break


def _codes(text: str) -> np.ndarray:
    return GAME.encode([[GAME.legend()[ch] for ch in line] for line in text.split()])


@pytest.mark.parametrize("text", [".*... ..... a.... DDDDD DDD<>", "..... *.... ...a. DDDDD DDD<>"])
def test_check_pieces_wants_the_star_in_a_top_corner(text: str) -> None:
    problems = GAME.check_pieces(_codes(text))
    assert any("top corner" in p for p in problems)
    assert RFTS.check_pieces(_codes(text)) == []


def test_check_pieces_accepts_both_corners_and_the_won_state() -> None:
    for text in ["*.... ..... ...a. DDDDD DDD<>", "....* ..... a.... DDDDD DDD<>"]:
        assert GAME.check_pieces(_codes(text)) == []
    assert GAME.check_pieces(_codes("....a ....D ...DD DDDDD DDD<>")) == []
