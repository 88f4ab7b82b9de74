"""Generation at a chosen board size (``scale``), over every registered task."""

from __future__ import annotations

import hashlib
import math

import numpy as np
import pytest

from twolip.errors import InvalidSettingsError
from twolip.games import MAX_SIDE, TASKS, get_game, parse_scale, rollout_codes

PER_TASK = 60

DEFAULT_DIGESTS = {
    "TwoPileNim": "e0b56731d066ef65",
    "CheckmateTactic": "bcc2d87d5a089946",
    "StopTheFall": "dcb9c322babd3ce7",
    "ReachForTheStar": "c6ef4032eee398d2",
    "Chase": "e700a14d5da42d35",
    "ReachTheCorner": "013563f7b6c5f7bb",
}
"""sha256 (first 16 hex digits) of 20 default instances at seeds 12345 and 2026, taken before
``scale`` existed: studies and records depend on these exact instances."""


@pytest.mark.parametrize("task", TASKS)
def test_default_generation_is_unchanged(task: str) -> None:
    game = get_game(task)
    digest = hashlib.sha256()
    for seed in (12345, 2026):
        for codes in game.generate_codes(20, np.random.default_rng(seed)):
            digest.update(repr(codes.shape).encode())
            digest.update(codes.tobytes())
    assert digest.hexdigest()[:16] == DEFAULT_DIGESTS[task]


@pytest.mark.parametrize("task", TASKS)
def test_side_range_is_relative_to_the_largest_canonical_side(task: str) -> None:
    game = get_game(task)
    side = max(max(c.shape) for c in game.canonical_codes())
    assert game.canonical_max_side == side
    assert game.side_range((1, 2)) == (side, 2 * side)
    assert game.side_range((1.5, 1.75)) == (math.ceil(1.5 * side), math.floor(1.75 * side))


@pytest.mark.parametrize("task", TASKS)
@pytest.mark.parametrize("scale", [(1.0, 2.0), (0.5, 1.0)])
def test_scaled_instances_are_in_range_deterministic_and_solvable(
    task: str, scale: tuple[float, float]
) -> None:
    game = get_game(task)
    lo, hi = game.side_range(scale)
    first = game.generate(PER_TASK, seed=7, scale=scale)
    again = game.generate(PER_TASK, seed=7, scale=scale)
    other = game.generate(PER_TASK, seed=8, scale=scale)
    assert len(first) == PER_TASK
    assert all(a.shape == b.shape and (a == b).all() for a, b in zip(first, again, strict=True))
    assert any(a.shape != b.shape or (a != b).any() for a, b in zip(first, other, strict=True))
    for i, grid in enumerate(first):
        codes = game.validate(grid)
        assert lo <= max(codes.shape) <= hi <= MAX_SIDE, f"{task} #{i}: {codes.shape}"
        ro = rollout_codes(game, codes, game.expert_codes, horizon=200)
        assert ro.success, f"{task} scaled instance {i} (seed 7) not solved by the expert"


@pytest.mark.parametrize("task", TASKS)
def test_scaled_instances_cover_the_range(task: str) -> None:
    """Both ends of (1, 2) are drawn, not only the sizes the default generator happens to reach."""
    game = get_game(task)
    lo, hi = game.side_range((1, 2))
    sides = [max(c.shape) for c in game.generate_codes(100, np.random.default_rng(3), (1, 2))]
    assert min(sides) <= lo + 0.2 * (hi - lo), sides
    assert max(sides) >= lo + 0.8 * (hi - lo), sides


@pytest.mark.parametrize("task", TASKS)
@pytest.mark.parametrize(
    ("scale", "message"),
    [
        ((2.0, 1.0), "0 < lo <= hi"),
        ((0.0, 1.0), "0 < lo <= hi"),
        ((float("nan"), 1.0), "0 < lo <= hi"),
        ((1.0, float("inf")), "0 < lo <= hi"),
        ((1.0, 5.0), "64-cell limit; use hi <= "),
        ((0.01, 0.05), "leaves no board size"),
        (("a", 2), "pair"),
        ((1.0,), "pair"),
    ],
)
def test_bad_scales_are_refused_with_the_fix(task: str, scale: object, message: str) -> None:
    game = get_game(task)
    with pytest.raises(InvalidSettingsError, match=message):
        game.generate_codes(1, np.random.default_rng(0), scale)  # type: ignore[arg-type]


@pytest.mark.parametrize("task", TASKS)
def test_the_suggested_upper_bound_is_accepted(task: str) -> None:
    game = get_game(task)
    with pytest.raises(InvalidSettingsError) as err:
        game.side_range((1.0, 5.0))
    hi = float(str(err.value).rsplit("hi <= ", 1)[1])
    assert game.side_range((1.0, hi))[1] <= MAX_SIDE


def test_parse_scale() -> None:
    assert parse_scale("1,2") == (1.0, 2.0)
    assert parse_scale("0.5:1.5") == (0.5, 1.5)
    for bad in ["2", "1,2,3", "x,2", "", "2,1", "0,1", "-1,1", "nan,1", "1,inf"]:
        with pytest.raises(InvalidSettingsError, match="expected a scale LO,HI"):
            parse_scale(bad)
