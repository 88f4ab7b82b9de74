"""ReachForTheStar beyond the generic tests: steps and expert against a naive re-implementation
of the original on random settled grids, the quirks, check_pieces and the generator."""

from __future__ import annotations

import numpy as np
import pytest

from tests.games.test_stopthefall import naive_sweeps
from twolip.errors import ExpertError, UnsupportedStateError
from twolip.games import get_game, rollout_codes
from twolip.games.reachforthestar import GRAVITY

GAME = get_game("ReachForTheStar")
EMPTY, AGENT, DRAWN, STAR, LEFT, RIGHT = range(6)
MOVABLE = {AGENT, DRAWN}


def naive_step(grid: np.ndarray, action: tuple[int, int]) -> tuple[np.ndarray, float, bool]:
    """ReachForTheStar as RULES.md words it, with the original's unchecked row r-1."""
    g = grid.copy()
    w = g.shape[1]
    tok = g[action]
    if tok == EMPTY:
        g[action] = DRAWN
        g = naive_sweeps(g, MOVABLE)
    elif tok in (LEFT, RIGHT):
        dx = -1 if tok == LEFT else 1
        r, c = (int(x) for x in np.argwhere(g == AGENT)[0])
        if 0 <= c + dx < w:
            if g[r, c + dx] in (EMPTY, STAR):
                g[r, c], g[r, c + dx] = EMPTY, AGENT
            elif g[r, c + dx] == DRAWN and g[r - 1, c + dx] in (EMPTY, STAR):
                g[r, c], g[r - 1, c + dx] = EMPTY, AGENT
        g = naive_sweeps(g, MOVABLE)
    done = not (g == STAR).any()
    return g, float(done), done


def naive_expert(g: np.ndarray) -> tuple[int, int]:
    """The expert of RULES.md, transcribed loop for loop."""
    ar, ac = np.argwhere(g == AGENT)[0]
    sr, sc = np.argwhere(g == STAR)[0]
    right = tuple(np.argwhere(g == RIGHT)[0])
    left = tuple(np.argwhere(g == LEFT)[0])
    height = ar - sr
    step = -1 if ac <= sc else 1
    if abs(ac - sc) < height:
        return left if step < 0 else right
    r, c = sr + 1, sc
    while (c > ac if step < 0 else c < ac) and r < g.shape[0] - 2:
        if g[r, c] != DRAWN:
            return int(r), int(c)
        r, c = r + 1, c + step
    return right if step < 0 else left


def random_settled_grid(rng: np.random.Generator) -> np.ndarray:
    """A small random settled grid with one agent, at most one star and both arrows."""
    h, w = int(rng.integers(2, 9)), int(rng.integers(3, 9))
    g = rng.choice([EMPTY, DRAWN], size=(h, w), p=[0.65, 0.35]).astype(np.int8)
    cells = rng.permutation(h * w)[:4]
    for code, i in zip((AGENT, LEFT, RIGHT, STAR), cells, strict=True):
        if code != STAR or rng.random() < 0.8:
            g.flat[i] = code
    return naive_sweeps(g, MOVABLE)


def test_steps_match_naive_rules_on_random_settled_grids() -> None:
    rng = np.random.default_rng(0)
    arrows = 0
    for _ in range(600):
        grid = random_settled_grid(rng)
        for _ in range(6):
            if rng.random() < 0.5:
                r, c = np.argwhere(grid == rng.choice([LEFT, RIGHT]))[0]
                action = (int(r), int(c))
                arrows += 1
            else:
                action = (int(rng.integers(grid.shape[0])), int(rng.integers(grid.shape[1])))
            got = GAME.step_codes(grid, action)
            want = naive_step(grid, action)
            assert (got[0] == want[0]).all(), (grid, action)
            assert got[1:] == want[1:]
            assert not GRAVITY.unsettled(got[0]).any()
            grid = got[0]
    assert arrows > 1000


def test_expert_matches_naive_transcription_on_random_grids() -> None:
    rng = np.random.default_rng(1)
    for _ in range(1500):
        grid = random_settled_grid(rng)
        try:
            want = naive_expert(grid)
        except IndexError:
            with pytest.raises(ExpertError):
                GAME.expert_codes(grid)
            continue
        got = GAME.expert_codes(grid)
        assert got == tuple(int(x) for x in want)
        assert all(type(x) is int for x in got)


def _codes(text: str) -> np.ndarray:
    return GAME.encode([[GAME.legend()[ch] for ch in line] for line in text.split()])


def test_climb_at_the_top_row_reads_the_bottom_row_like_the_original() -> None:
    floor = _codes(".aD.> .D*.. DDDD<")
    nxt, _, _ = GAME.step_codes(floor, (0, 4))
    assert (nxt == floor).all(), "with a floor the wrapped read blocks the climb"
    holed = _codes(".aD.> .D*.. DD.D<")
    nxt, reward, done = GAME.step_codes(holed, (0, 4))
    assert GAME.to_text(nxt).split() == ["..D.>", ".D*..", "DDaD<"]
    assert (reward, done) == (0.0, False)


def test_blocks_rest_on_the_star_and_fall_with_the_agent_that_takes_it() -> None:
    grid = _codes("....> ....< .a*.. .D... DD...")
    grid, _, _ = GAME.step_codes(grid, (0, 2))
    assert GAME.to_text(grid).split()[1] == "..D.<", "the block rests on the star"
    grid, reward, done = GAME.step_codes(grid, (0, 4))
    assert GAME.to_text(grid).split() == ["....>", "....<", ".....", ".DD..", "DDa.."]
    assert (reward, done) == (1.0, True)


def test_noop_clicks_and_blocked_moves() -> None:
    grid = _codes("*.... ..... a.... DDDDD DDD<>")
    for action in [(2, 0), (0, 0), (3, 1)]:
        nxt, reward, done = GAME.step_codes(grid, action)
        assert (nxt == grid).all()
        assert (reward, done) == (0.0, False)
    nxt, _, _ = GAME.step_codes(grid, (4, 3))
    assert (nxt == grid).all(), "the board's edge blocks the agent"


def test_arrow_without_agent_is_refused_and_expert_needs_every_piece() -> None:
    with pytest.raises(UnsupportedStateError, match="no 'agent'"):
        GAME.step_codes(_codes("*.... ..... ..... DDDDD DDD<>"), (4, 4))
    for text, missing in [
        ("..... ..... a.... DDDDD DDD<>", "'star'"),
        ("*.... ..... a.... DDDDD DDDD>", "'left_arrow'"),
        ("*.... ..... a.... DDDDD DDDD<", "'right_arrow'"),
    ]:
        with pytest.raises(ExpertError, match=missing):
            GAME.expert_codes(_codes(text))


@pytest.mark.parametrize(
    ("text", "problem"),
    [
        ("*.... ..a.. ..... DDDDD DDD<>", "float above an empty cell"),
        ("*.... ..... aa... DDDDD DDD<>", "at most 1 'agent'"),
        ("**... ..... a.... DDDDD DDD<>", "at most 1 'star'"),
        ("*.... ..... a.... DDDDD DDDDD", "at least 1 'left_arrow'"),
    ],
)
def test_check_pieces_names_the_problem(text: str, problem: str) -> None:
    assert any(problem in p for p in GAME.check_pieces(_codes(text)))


def test_check_pieces_accepts_the_won_state() -> None:
    assert GAME.check_pieces(_codes("..... ....a ....D DDDDD DDD<>")) == []


def test_generated_layouts_reach_the_new_ranges() -> None:
    grids = GAME.generate_codes(300, np.random.default_rng(5))
    stairs, widths, heights, backoffs = [], [], [], 0
    for g in grids:
        (ar, ac), (sr, sc) = np.argwhere(g == AGENT)[0], np.argwhere(g == STAR)[0]
        assert ar == g.shape[0] - 3
        assert (g[-2:] != EMPTY).all()
        stairs.append(int(ar - sr) + 1)
        heights.append(g.shape[0])
        widths.append(g.shape[1])
        first = GAME.expert_codes(g)
        backoffs += g[first] == (LEFT if ac <= sc else RIGHT)
        assert rollout_codes(GAME, g, GAME.expert_codes, horizon=200).success
    assert max(stairs) == 12
    assert min(stairs) == 2
    assert max(heights) > 15
    assert max(widths) > 26
    assert max(widths) <= 40
    assert max(heights) <= 20
    assert 30 < backoffs < 150, "some layouts make the expert back off first"
