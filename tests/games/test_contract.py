"""Contract tests over every registered task: a new game is tested the day it is added."""

from __future__ import annotations

import numpy as np
import pytest

from twolip.errors import (
    InvalidActionError,
    InvalidGridError,
    InvalidSettingsError,
    TwolipError,
    UnknownTaskError,
)
from twolip.games import MAX_SIDE, TASKS, get_game, rollout_codes
from twolip.games.base import SYMBOLS

GENERATED_PER_TASK = 200


def test_unknown_task_names_the_choices() -> None:
    with pytest.raises(UnknownTaskError, match="StopTheFall"):
        get_game("StopTheFal")


@pytest.mark.parametrize("task", TASKS)
def test_basic_attributes(task: str) -> None:
    game = get_game(task)
    assert game.name == task
    assert len(set(game.tokens)) == len(game.tokens)
    assert "empty" in game.tokens
    assert len({SYMBOLS[t] for t in game.tokens}) == len(game.tokens), "symbols must be unique"
    assert game.rules.strip()
    dsl = game.dsl_tokens
    assert len(set(dsl)) == len(dsl) and set(dsl) <= set(game.tokens), "DSL values are tokens"


@pytest.mark.parametrize("task", TASKS)
def test_canonical_instances_are_valid_and_fresh(task: str) -> None:
    game = get_game(task)
    a = game.canonical_instances()
    assert len(a) == 20
    for grid in a:
        game.validate(grid)
    a[0][0, 0] = "junk"
    assert game.canonical_instances()[0][0, 0] != "junk", "canonical instances must be copies"


@pytest.mark.parametrize("task", TASKS)
def test_expert_wins_every_canonical_instance(task: str) -> None:
    game = get_game(task)
    for i, codes in enumerate(game.canonical_codes()):
        ro = rollout_codes(game, codes, game.expert_codes, horizon=200)
        assert ro.success, f"{task} instance {i}: expert failed"


@pytest.mark.parametrize("task", TASKS)
def test_step_is_pure(task: str) -> None:
    game = get_game(task)
    rng = np.random.default_rng(0)
    for codes in game.canonical_codes()[:5]:
        for _ in range(20):
            before = codes.copy()
            action = (int(rng.integers(codes.shape[0])), int(rng.integers(codes.shape[1])))
            nxt, reward, done = game.step_codes(codes, action)
            assert (codes == before).all(), "step_codes mutated its input"
            assert nxt is not codes
            assert nxt.dtype == np.int8 and nxt.shape == codes.shape
            assert isinstance(reward, float) and isinstance(done, bool)
            if done:
                break
            codes = nxt


@pytest.mark.parametrize("task", TASKS)
def test_generate_is_deterministic_and_solvable(task: str) -> None:
    game = get_game(task)
    first = game.generate(GENERATED_PER_TASK, seed=7)
    again = game.generate(GENERATED_PER_TASK, seed=7)
    other = game.generate(GENERATED_PER_TASK, seed=8)
    assert len(first) == GENERATED_PER_TASK
    assert all((a == b).all() for a, b in zip(first, again, strict=True))
    assert any(a.shape != b.shape or (a != b).any() for a, b in zip(first, other, strict=True))
    for i, grid in enumerate(first):
        codes = game.validate(grid)
        assert max(codes.shape) <= MAX_SIDE
        ro = rollout_codes(game, codes, game.expert_codes, horizon=200)
        assert ro.success, f"{task} generated instance {i} (seed 7) not solved by the expert"


@pytest.mark.parametrize("task", TASKS)
def test_bad_grids_and_actions_are_refused(task: str) -> None:
    game = get_game(task)
    grid = game.canonical_instances()[0]
    bad = grid.copy()
    bad[0, 0] = "dragon"
    with pytest.raises(InvalidGridError, match="unknown token"):
        game.step(bad, (0, 0))
    rows = grid.tolist()
    rows[1] = rows[1][:-1]
    with pytest.raises(InvalidGridError, match="ragged"):
        game.step(rows, (0, 0))
    with pytest.raises(InvalidGridError):
        game.step([], (0, 0))
    with pytest.raises(InvalidActionError, match="off the"):
        game.step(grid, (grid.shape[0], 0))
    with pytest.raises(InvalidActionError):
        game.step(grid, (-1, 0))
    with pytest.raises(InvalidActionError):
        game.step(grid, "a1")
    for endless in ((float("inf"), 0), (0, float("-inf"))):
        with pytest.raises(InvalidActionError, match="two integers"):
            game.step(grid, endless)
    empty = np.full_like(grid, "empty")
    if game.required_pieces:
        with pytest.raises(InvalidGridError):
            game.validate(empty)


@pytest.mark.parametrize(("n", "seed"), [(1, -1), (1.5, 0), (1, "a"), (-1, 0), (True, 0)])
def test_generate_refuses_a_bad_count_or_seed_with_the_typed_error(n: object, seed: object) -> None:
    with pytest.raises(InvalidSettingsError, match=r"^(n|seed) must be an integer >= 0"):
        get_game("TwoPileNim").generate(n, seed)  # type: ignore[arg-type]


@pytest.mark.parametrize("task", TASKS)
def test_text_and_render_refuse_codes_of_no_token(task: str) -> None:
    """A code past the tokens would index out of range; a negative one would wrap round."""
    game = get_game(task)
    for code in (len(game.tokens), 50, -1):
        codes = np.zeros((2, 2), dtype=np.int8)
        codes[1, 0] = code
        with pytest.raises(InvalidGridError, match=rf"unknown code\(s\) {code}; expected codes"):
            game.to_text(codes)
        with pytest.raises(InvalidGridError, match="unknown code"):
            game.render(codes)
    with pytest.raises(InvalidGridError, match="2-D code grid"):
        game.to_text(np.zeros(3, dtype=np.int8))
    assert game.to_text(np.zeros((1, 2), dtype=np.int8)) == SYMBOLS[game.tokens[0]] * 2


@pytest.mark.parametrize("task", TASKS)
def test_text_and_render(task: str) -> None:
    game = get_game(task)
    grid = game.canonical_instances()[0]
    text = game.to_text(grid)
    lines = text.splitlines()
    assert len(lines) == grid.shape[0] and all(len(line) == grid.shape[1] for line in lines)
    legend = game.legend()
    assert [[legend[ch] for ch in line] for line in lines] == grid.tolist()
    img = game.render(grid, action=(0, 0))
    assert img.dtype == np.uint8 and img.ndim == 3 and img.shape[2] == 3
    assert img.shape[0] % grid.shape[0] == 0 and img.shape[1] % grid.shape[1] == 0
    assert len(np.unique(img.reshape(-1, 3), axis=0)) > 2


@pytest.mark.parametrize("task", TASKS)
def test_every_state_random_clicks_reach_is_a_valid_grid_of_the_task(task: str) -> None:
    """Every state the game's own moves lead to while play goes on, validate, instance files
    and ``grid=`` accept (the black king can take the queen, so a CheckmateTactic state may
    have none)."""
    game = get_game(task)
    rng = np.random.default_rng(7)
    for codes in game.canonical_codes()[:5]:
        for _ in range(40):
            h, w = codes.shape
            try:
                codes, _, done = game.step_codes(
                    codes, (int(rng.integers(h)), int(rng.integers(w)))
                )
            except TwolipError:  # a state the original refuses (its own typed error)
                break
            if done:  # a finished game may lack what play needs (Nim's last token taken)
                break
            assert game.check_pieces(codes) == [], game.to_text(game.decode(codes))
