"""The game contract over every registered task: ``check_game``'s checks, each a test of its own,
and the checks of the base class's input handling. A new game is tested the day it is
registered (FlagRun, from examples/, is registered by conftest)."""

from __future__ import annotations

import warnings
from functools import cache

import numpy as np
import pytest

from twolip.errors import (
    InvalidActionError,
    InvalidGridError,
    InvalidSettingsError,
    UnknownTaskError,
)
from twolip.games import game_checks, get_game, task_names
from twolip.games.checker import CheckContext, GameCheck, GameContractWarning

CHECKS = list(game_checks())


@cache
def _context(task: str) -> CheckContext:
    """One context per task, so the expert's rollouts are played once for all checks."""
    return CheckContext(get_game(task), generated=200, seed=7)


@pytest.mark.parametrize("check", CHECKS, ids=lambda c: c.name)
@pytest.mark.parametrize("task", task_names())
def test_game_contract(task: str, check: GameCheck) -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", GameContractWarning)
        check(get_game(task), _context(task))


def test_the_registry_holds_the_example_game_beside_the_built_in_ones() -> None:
    names = task_names()
    assert names[:6] == (
        "TwoPileNim",
        "CheckmateTactic",
        "StopTheFall",
        "ReachForTheStar",
        "Chase",
        "ReachTheCorner",
    )
    assert "FlagRun" in names


def test_unknown_task_names_the_nearest() -> None:
    with pytest.raises(UnknownTaskError, match="did you mean 'StopTheFall'"):
        get_game("StopTheFal")


@pytest.mark.parametrize("task", task_names())
def test_bad_grids_and_actions_are_refused(task: str) -> None:
    game = get_game(task)
    grid = game.canonical_instances()[0]
    bad = grid.copy()
    bad[0, 0] = "dragon"
    with pytest.raises(InvalidGridError, match="unknown token"):
        game.step(bad, (0, 0))
    rows = grid.tolist()
    if len(rows) > 1:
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
    empty = np.full_like(grid, game.tokens[0])
    if any(lo > 0 for lo, _ in game.required_pieces.values()):
        with pytest.raises(InvalidGridError):
            game.validate(empty)


@pytest.mark.parametrize(
    ("n", "seed"),
    [(1, -1), (1.5, 0), (1, "a"), (-1, 0), (True, 0), (1, 2**32), (10**9, 0)],
)
def test_generate_refuses_a_bad_count_or_seed_with_the_typed_error(n: object, seed: object) -> None:
    """The seed as the bounds table says it (every door's message), the count bounded too."""
    with pytest.raises(
        InvalidSettingsError, match=r"^(n must be an integer|seed must be an integer in 0\.\.)"
    ):
        get_game("TwoPileNim").generate(n, seed)  # type: ignore[arg-type]


@pytest.mark.parametrize("task", task_names())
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
    assert game.to_text(np.zeros((1, 2), dtype=np.int8)) == game.symbol(game.tokens[0]) * 2
