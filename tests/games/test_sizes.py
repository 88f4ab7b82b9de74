"""Generation at a chosen board size (``scale``), over every registered task that draws sizes."""

from __future__ import annotations

import hashlib
import json
import math
from pathlib import Path

import numpy as np
import pytest

from twolip.errors import GenerationError, InvalidSettingsError
from twolip.games import MAX_SIDE, get_game, parse_scale, rollout_codes, task_names

PER_TASK = 60
GOLDEN = Path(__file__).with_name("golden")
"""One file per game with a recorded trace of its generator (``golden/<Task>.json``)."""
SIZED = [t for t in task_names() if get_game(t).draws_sizes]


@pytest.mark.parametrize("golden", sorted(GOLDEN.glob("*.json")), ids=lambda p: p.stem)
def test_default_generation_is_unchanged(golden: Path) -> None:
    """Studies and records depend on these exact instances: sha256 (first 16 hex digits) of the
    default instances at the recorded seeds, taken before ``scale`` existed."""
    recorded = json.loads(golden.read_text())
    game = get_game(recorded["task"])
    spec = recorded["default_generation"]
    digest = hashlib.sha256()
    for seed in spec["seeds"]:
        for codes in game.generate_codes(spec["per_seed"], np.random.default_rng(seed)):
            digest.update(repr(codes.shape).encode())
            digest.update(codes.tobytes())
    assert digest.hexdigest()[:16] == spec["sha256_16"]


def test_every_built_in_game_has_a_golden_file() -> None:
    assert {p.stem for p in GOLDEN.glob("*.json")} == set(task_names()[:6])


def test_a_game_without_sized_drawing_says_so_when_a_scale_cannot_be_met() -> None:
    game = get_game("FlagRun")
    assert not game.draws_sizes
    with pytest.raises(GenerationError, match="draws no layouts of a chosen size"):
        game.generate_codes(3, np.random.default_rng(0), (3.0, 4.0))


@pytest.mark.parametrize("task", SIZED)
def test_side_range_is_relative_to_the_largest_canonical_side(task: str) -> None:
    game = get_game(task)
    side = max(max(c.shape) for c in game.canonical_codes())
    assert game.canonical_max_side == side
    assert game.side_range((1, 2)) == (side, 2 * side)
    assert game.side_range((1.5, 1.75)) == (math.ceil(1.5 * side), math.floor(1.75 * side))


@pytest.mark.parametrize("task", SIZED)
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


@pytest.mark.parametrize("task", SIZED)
def test_scaled_instances_cover_the_range(task: str) -> None:
    """Both ends of (1, 2) are drawn, not only the sizes the default generator happens to reach."""
    game = get_game(task)
    lo, hi = game.side_range((1, 2))
    sides = [max(c.shape) for c in game.generate_codes(100, np.random.default_rng(3), (1, 2))]
    assert min(sides) <= lo + 0.2 * (hi - lo), sides
    assert max(sides) >= lo + 0.8 * (hi - lo), sides


@pytest.mark.parametrize("task", SIZED)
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


@pytest.mark.parametrize("task", SIZED)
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
