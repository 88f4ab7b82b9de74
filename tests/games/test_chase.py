"""Chase beyond the recorded data: rabbit rule, turn passing, bounds, expert corners, generator."""

from __future__ import annotations

import numpy as np
import pytest

from tests.conftest import load_ggg
from twolip.errors import ExpertError, InvalidGridError, UnsupportedStateError
from twolip.games import get_game, rollout_codes
from twolip.games.grids import MAX_SIDE

GAME = get_game("Chase")
SYM = GAME.legend()


def _grid(text: str) -> np.ndarray:
    rows = [line.strip() for line in text.strip().splitlines()]
    return np.array([[SYM[ch] for ch in row] for row in rows], dtype=object)


def _find(grid: np.ndarray, token: str) -> tuple[int, int]:
    (r, c), *_ = np.argwhere(grid == token)
    return int(r), int(c)


ARROWS = "#<>^v##"

ROOM = f"""
#######
#.....#
#.a.T.#
#.....#
#######
{ARROWS}
"""


def test_tokens_and_flags() -> None:
    assert list(GAME.tokens) == load_ggg("layouts/ALL_TOKENS.json")["Chase"]
    assert GAME.versus_computer is True
    assert "rabbit" in GAME.rules


def test_canonical_layouts_come_from_the_text_file_and_are_fresh() -> None:
    recorded = load_ggg("layouts/Chase.json")
    a, b = GAME.canonical_codes(), GAME.canonical_codes()
    assert [g.tolist() for g in GAME.canonical_instances()] == [r["grid"] for r in recorded]
    assert all(x is not y and x.flags.writeable for x, y in zip(a, b, strict=True))
    a[0][...] = GAME.code["wall"]
    assert (GAME.canonical_codes()[0] != GAME.code["wall"]).any()


def test_wall_click_passes_the_turn_and_the_rabbit_prefers_right() -> None:
    grid = _grid(ROOM)
    nxt, reward, done = GAME.step(grid, (0, 0))
    assert _find(nxt, "target") == (2, 5)
    assert (reward, done) == (0.0, False)
    assert (grid == _grid(ROOM)).all(), "input mutated"


def _rabbit_after_wait(rows: str) -> tuple[int, int]:
    nxt, _, _ = GAME.step(_grid(rows + "\n" + ARROWS), (0, 0))
    return _find(nxt, "target")


def test_rabbit_direction_order() -> None:
    # Right blocked: left would come closer, so up, which comes before down.
    assert _rabbit_after_wait("#######\n#.....#\n#.a.T##\n#.....#\n#######") == (1, 4)
    # Agent straight above: left qualifies (farther) and comes before down.
    assert _rabbit_after_wait("#######\n#...a.#\n#...T##\n#.....#\n#######") == (2, 3)
    # Left blocked too: up would come closer, so down.
    assert _rabbit_after_wait("#######\n#...a.#\n#..#T##\n#.....#\n#######") == (3, 4)


def test_cornered_rabbit_clicks_00() -> None:
    grid = _grid(
        f"""
        #####
        #T..#
        #.a.#
        #...#
        #####
        {ARROWS[:5]}
        """
    )
    grid[1, 2] = grid[2, 1] = "drawn"
    nxt, _, _ = GAME.step(grid, (0, 0))
    assert (nxt == grid).all()
    grid[0, 0] = "empty"
    nxt, _, _ = GAME.step(grid, (3, 3))
    assert nxt[0, 0] == "drawn"
    assert nxt[3, 3] == "drawn"


def test_draw_and_capture() -> None:
    grid = _grid(
        f"""
        ######
        #aT..#
        ######
        {ARROWS[:6]}
        """
    )
    nxt, reward, done = GAME.step(grid, (1, 4))
    assert nxt[1, 4] == "drawn"
    assert _find(nxt, "target") == (1, 3)
    nxt, reward, done = GAME.step(nxt, (3, 2))
    assert _find(nxt, "agent") == (1, 2)
    assert (reward, done) == (0.0, False)
    nxt, reward, done = GAME.step(nxt, (3, 2))
    assert "target" not in nxt
    assert (reward, done) == (1.0, True)


def test_step_returns_fresh_writable_int8() -> None:
    codes = GAME.canonical_codes()[1]
    before = codes.copy()
    nxt, reward, done = GAME.step_codes(codes, (0, 0))
    assert (codes == before).all()
    assert nxt.dtype == np.int8
    assert nxt.flags.writeable
    assert not np.shares_memory(nxt, codes)
    assert type(reward) is float
    assert type(done) is bool


def test_moves_off_the_board_are_refused() -> None:
    grid = _grid(
        """
        a....
        .....
        ..T..
        .....
        <>^v#
        """
    )
    with pytest.raises(UnsupportedStateError, match="leaves the board"):
        GAME.step(grid, (4, 0))
    # The rabbit on the edge would read off the board in the original.
    edge = _grid(
        """
        #....
        .a..T
        .....
        <>^v#
        """
    )
    with pytest.raises(UnsupportedStateError, match="edge"):
        GAME.step(edge, (0, 0))
    with pytest.raises(ExpertError, match="edge"):
        GAME.expert(edge)


@pytest.mark.parametrize(
    ("layout", "expected"),
    [
        # top-left corner: draw right of the rabbit
        ("#T..#|#...#|#.a.#", (1, 2)),
        # top-right corner: draw left of the rabbit
        ("#..T#|#...#|#a..#", (1, 2)),
        # bottom-left corner: draw right of the rabbit
        ("#.a.#|#...#|#T..#", (3, 2)),
        # bottom-right corner: draw left of the rabbit
        ("#.a.#|#...#|#..T#", (3, 2)),
        # no corner: wait at (0, 0)
        ("#...#|#.T.#|#a..#", (0, 0)),
    ],
)
def test_expert_draws_in_corners(layout: str, expected: tuple[int, int]) -> None:
    rows = "#####\n" + layout.replace("|", "\n") + "\n#####\n" + ARROWS[:5]
    assert GAME.expert(_grid(rows)) == expected


def test_expert_presses_arrows_once_the_block_is_drawn() -> None:
    arrows = _grid(ARROWS[:5])[0]
    arrow_at = {tok: (5, c) for c, tok in enumerate(arrows) if "arrow" in tok}
    base = "#####\n#TD.#\n#...#\n#.a.#\n#####\n" + ARROWS[:5]
    assert GAME.expert(_grid(base)) == arrow_at["left_arrow"]
    grid = _grid(base)
    grid[3, 1] = "drawn"
    assert GAME.expert(grid) == arrow_at["up_arrow"]
    base = "#####\n#.a.#\n#...#\n#.DT#\n#####\n" + ARROWS[:5]
    assert GAME.expert(_grid(base)) == arrow_at["right_arrow"]
    grid = _grid(base)
    grid[1, 3] = "wall"
    assert GAME.expert(grid) == arrow_at["down_arrow"]


def test_drawn_blocks_do_not_make_corners() -> None:
    grid = _grid("#####\n#.T.#\n#...#\n#.a.#\n#####\n" + ARROWS[:5])
    grid[1, 1] = "drawn"
    assert GAME.expert(grid) == (0, 0)


def test_expert_needs_a_target() -> None:
    grid = _grid(ROOM)
    grid[2, 4] = "empty"
    with pytest.raises(ExpertError, match="target"):
        GAME.expert(grid)


def test_required_pieces() -> None:
    grid = _grid(ROOM)
    GAME.validate(grid)
    no_target = grid.copy()
    no_target[2, 4] = "empty"
    GAME.validate(no_target)  # a finished game is a valid state
    for cell, tok, what in [
        ((1, 1), "agent", "agent"),
        ((1, 1), "target", "target"),
        ((5, 1), "wall", "left_arrow"),
        ((1, 1), "up_arrow", "up_arrow"),
    ]:
        bad = grid.copy()
        bad[cell] = tok
        with pytest.raises(InvalidGridError, match=what):
            GAME.validate(bad)


def test_generated_layouts_are_varied_walled_and_solved() -> None:
    grids = GAME.generate_codes(150, np.random.default_rng(3))
    shapes = {g.shape for g in grids}
    assert len(shapes) > 50
    assert any(h > 21 or w > 19 for h, w in shapes)
    assert any(h < 8 for h, w in shapes)
    assert max(max(s) for s in shapes) <= MAX_SIDE
    arrow_codes = [GAME.code[t] for t in ("left_arrow", "right_arrow", "up_arrow", "down_arrow")]
    places = set()
    for g in grids:
        assert not GAME.check_pieces(g)
        assert g[0, 0] == GAME.code["wall"], "the expert's wait must be a no-op"
        border = np.concatenate([g[0], g[-1], g[:, 0], g[:, -1]])
        assert not np.isin(border, [GAME.code[t] for t in ("empty", "agent", "target")]).any()
        places.add(tuple(tuple(np.argwhere(g == a)[0]) for a in arrow_codes))
        ro = rollout_codes(GAME, g, GAME.expert_codes, horizon=200)
        assert ro.success
    assert len(places) > 100
    assert any((g == GAME.code["drawn"]).any() for g in grids)


def test_generate_is_deterministic_per_generator() -> None:
    a = GAME.generate_codes(20, np.random.default_rng(11))
    b = GAME.generate_codes(20, np.random.default_rng(11))
    assert all(x.shape == y.shape and (x == y).all() for x, y in zip(a, b, strict=True))
    assert GAME.generate_codes(0, np.random.default_rng(0)) == []
