"""StopTheFall beyond the generic tests: gravity and steps against a naive re-implementation of
the original, the quirks, the expert's crash cases, the layouts file and the generator."""

from __future__ import annotations

import numpy as np
import pytest

from tests.conftest import load_ggg
from twolip.errors import ExpertError
from twolip.games import get_game, rollout_codes
from twolip.games.gravity import Gravity
from twolip.games.stopthefall import _canonical

GAME = get_game("StopTheFall")
EMPTY, FALLING, RED, STATIC, ADVANCE, DRAWN = range(6)


def naive_sweeps(grid: np.ndarray, movable: set[int]) -> np.ndarray:
    """The original's gravity: sweep rows H-2..0, columns left to right, until nothing moves."""
    g = grid.copy()
    h, w = g.shape
    moved = True
    while moved:
        moved = False
        for r in range(h - 2, -1, -1):
            for c in range(w):
                if g[r, c] in movable and g[r + 1, c] == EMPTY:
                    g[r + 1, c], g[r, c] = g[r, c], EMPTY
                    moved = True
    return g


def naive_step(grid: np.ndarray, action: tuple[int, int]) -> tuple[np.ndarray, float, bool]:
    """StopTheFall as RULES.md words it, cell by cell."""
    g = grid.copy()
    h, w = g.shape
    r, c = action
    if g[r, c] == EMPTY:
        g[r, c] = DRAWN
    elif g[r, c] == ADVANCE:
        g[r, c] = STATIC
        g = naive_sweeps(g, {FALLING, DRAWN})
    reward = 1.0
    if (g == ADVANCE).any():
        reward = 0.0
    else:
        for fr, fc in np.argwhere(g == FALLING):
            for nr, nc in ((fr - 1, fc), (fr + 1, fc), (fr, fc - 1), (fr, fc + 1)):
                if 0 <= nr < h and 0 <= nc < w and g[nr, nc] == RED:
                    reward = 0.0
    return g, reward, reward > 0


def _random_grid(rng: np.random.Generator) -> np.ndarray:
    h, w = int(rng.integers(2, 12)), int(rng.integers(1, 12))
    return rng.choice(6, size=(h, w), p=[0.45, 0.12, 0.1, 0.15, 0.06, 0.12]).astype(np.int8)


def test_gravity_matches_repeated_sweeps_on_random_grids() -> None:
    rng = np.random.default_rng(0)
    gravity = Gravity(6, (FALLING, DRAWN))
    for _ in range(1500):
        grid = _random_grid(rng)
        before = grid.copy()
        settled = gravity.settle(grid)
        assert (grid == before).all()
        assert (settled == naive_sweeps(grid, {FALLING, DRAWN})).all()
        assert not gravity.unsettled(settled).any()


def test_step_matches_naive_rules_on_random_grids_and_clicks() -> None:
    rng = np.random.default_rng(1)
    for _ in range(800):
        grid = _random_grid(rng)
        for _ in range(4):
            action = (int(rng.integers(grid.shape[0])), int(rng.integers(grid.shape[1])))
            got = GAME.step_codes(grid, action)
            want = naive_step(grid, action)
            assert (got[0] == want[0]).all(), (grid, action)
            assert got[1:] == want[1:]
            grid = got[0]


def _codes(text: str) -> np.ndarray:
    return GAME.encode([[GAME.legend()[ch] for ch in line] for line in text.split()])


def test_drawn_blocks_float_until_advance_and_losing_is_a_dead_end() -> None:
    grid = _codes(".F.. .... ..R. ###A")
    grid, reward, done = GAME.step_codes(grid, (0, 3))
    assert grid[0, 3] == DRAWN
    assert (reward, done) == (0.0, False)
    grid, reward, done = GAME.step_codes(grid, (3, 3))
    assert GAME.to_text(grid).split() == ["....", "....", ".FRD", "####"]
    assert (reward, done) == (0.0, False)
    for _ in range(3):
        grid, reward, done = GAME.step_codes(grid, (0, 0))
        assert (reward, done) == (0.0, False)
    assert grid[0, 0] == DRAWN, "without an advance token, blocks never fall"


def test_diagonal_fire_does_not_count_and_clicks_on_other_tokens_do_nothing() -> None:
    grid = _codes(".F.. .... ..R. ###A")
    for action in [(0, 1), (2, 2), (3, 0)]:
        nxt, reward, done = GAME.step_codes(grid, action)
        assert (nxt == grid).all()
        assert (reward, done) == (0.0, False)
    grid, _, _ = GAME.step_codes(grid, (2, 1))
    grid, reward, done = GAME.step_codes(grid, (3, 3))
    assert (reward, done) == (1.0, True)
    assert grid[1, 1] == FALLING
    assert grid[2, 2] == RED


def test_expert_wraps_column_zero_and_raises_where_the_original_crashes() -> None:
    assert GAME.expert_codes(_codes("F... .... ###A")) == (2, 3)
    assert GAME.expert_codes(_codes("F... ...R ###A")) == (1, 0)
    with pytest.raises(ExpertError, match="last column"):
        GAME.expert_codes(_codes("...F .... #### A###"))
    with pytest.raises(ExpertError, match="last column"):
        GAME.expert_codes(_codes("...F .... #### A###"))
    with pytest.raises(ExpertError, match="nothing static or drawn"):
        GAME.expert_codes(_codes(".F.. .... #.#A"))
    with pytest.raises(ExpertError, match="falling_token"):
        GAME.expert_codes(_codes(".... .... ###A"))
    with pytest.raises(ExpertError, match="advance_token"):
        GAME.expert_codes(_codes(".F.. .... ####"))
    action = GAME.expert_codes(_codes(".F.. R... ####"))
    assert action == (1, 1)
    assert all(type(x) is int for x in action)


def test_expert_looks_through_fire_and_advance_when_predicting_the_landing() -> None:
    assert GAME.expert_codes(_codes(".F.. .A.. R... ####")) == (2, 1)
    assert GAME.expert_codes(_codes(".F.. .R.. .... ##A#")) == (3, 2)


def test_layouts_file_holds_the_originals_and_is_parsed_once() -> None:
    recorded = load_ggg("layouts/StopTheFall.json")
    assert _canonical() is _canonical()
    for rec, codes in zip(recorded, GAME.canonical_codes(), strict=True):
        assert GAME.decode(codes).tolist() == rec["grid"]
        assert codes.flags.writeable
    assert all(not g.flags.writeable for g in _canonical())


@pytest.mark.parametrize(
    ("text", "problem"),
    [
        (".... .... ###A", "at least 1 'falling_token'"),
        (".FF. .... ###A", "at most 1 'falling_token'"),
        (".F.. A... ###A", "at most 1 'advance_token'"),
    ],
)
def test_check_pieces_names_the_problem(text: str, problem: str) -> None:
    assert any(problem in p for p in GAME.check_pieces(_codes(text)))


def test_check_pieces_accepts_a_state_after_the_advance() -> None:
    assert GAME.check_pieces(_codes(".... .F.. ####")) == []


def test_generated_layouts_are_new_safe_and_varied() -> None:
    grids = GAME.generate_codes(300, np.random.default_rng(11))
    heights = [g.shape[0] for g in grids]
    widths = [g.shape[1] for g in grids]
    assert max(heights) > 30
    assert max(widths) > 17
    assert max(max(heights), max(widths)) <= 64
    advance_rows, fire, blocks = set(), 0, []
    for g in grids:
        h, w = g.shape
        (fr, fc), ar = np.argwhere(g == FALLING)[0], np.argwhere(g == ADVANCE)[0][0]
        assert 1 <= fc <= w - 2, "the landing column keeps away from the borders"
        below = g[fr + 1 :, fc]
        surface = int(np.flatnonzero(below != EMPTY)[0])
        assert below[surface] == STATIC, "the faller falls through empty cells onto static"
        advance_rows.add(round(4 * ar / h))
        fire += bool((g == RED).any())
        ro = rollout_codes(GAME, g, GAME.expert_codes, horizon=200)
        assert ro.success
        blocks.append(ro.num_steps - 1)
    assert advance_rows == {0, 1, 2, 3, 4}
    assert fire > 0.9 * len(grids)
    assert max(blocks) >= 8
    assert min(blocks) == 0


def test_dead_end_after_a_bad_landing() -> None:
    from twolip.games import get_game

    game = get_game("StopTheFall")
    codes = game.canonical_codes()[1]
    assert not game.is_dead_end_codes(codes)
    adv = np.argwhere(codes == game.code["advance_token"])[0]
    lost, reward, done = game.step_codes(codes, (int(adv[0]), int(adv[1])))
    assert reward == 0.0 and not done
    assert game.is_dead_end_codes(lost)
    # no click changes anything any more: every next state is still lost
    for r in range(lost.shape[0]):
        for c in range(lost.shape[1]):
            nxt, reward, _ = game.step_codes(lost, (r, c))
            assert reward == 0.0 and game.is_dead_end_codes(nxt)
