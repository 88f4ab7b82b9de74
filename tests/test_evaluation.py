"""Evaluation: outcomes, wasted steps, dead ends, refused states, reproducible tie-breaking."""

from __future__ import annotations

import numpy as np
import pytest

from twolip.errors import InvalidSettingsError
from twolip.evaluation import evaluate
from twolip.games import get_game


def test_expert_wins_and_wasted_steps_count_toward_the_horizon() -> None:
    game = get_game("TwoPileNim")
    codes = game.canonical_codes()[:3]
    rep = evaluate(game, lambda s, rng: game.expert_codes(s), codes, [0, 1, 2], split="x")
    assert rep.success == 3 and rep.rate == 1.0
    never = evaluate(game, lambda s, rng: None, codes, [0, 1, 2], split="x", horizon=7)
    assert never.success == 0
    assert all(e.steps == 7 and e.wasted == 7 and not e.dead_end for e in never.episodes)


def test_dead_end_stops_stopthefall_early() -> None:
    game = get_game("StopTheFall")
    codes = game.canonical_codes()[1]
    adv = tuple(int(v) for v in np.argwhere(codes == game.code["advance_token"])[0])
    rep = evaluate(game, lambda s, rng: adv, [codes], [1], split="x")
    (e,) = rep.episodes
    assert not e.success and e.dead_end and e.steps == 1


def test_random_policy_is_reproducible_per_seed() -> None:
    game = get_game("ReachForTheStar")
    codes = game.canonical_codes()[:4]

    def rand(s: np.ndarray, rng: np.random.Generator) -> tuple[int, int]:
        return int(rng.integers(s.shape[0])), int(rng.integers(s.shape[1]))

    a = evaluate(game, rand, codes, [0, 1, 2, 3], split="x", seed=5, horizon=30)
    b = evaluate(game, rand, codes, [0, 1, 2, 3], split="x", seed=5, horizon=30)
    assert a.to_json() == b.to_json()


def test_ids_and_seeds_that_cannot_seed_an_episode_are_refused_by_name() -> None:
    """Each episode's tie-breaking stream is seeded by (seed, id): numpy needs both >= 0."""
    game = get_game("TwoPileNim")
    codes = game.canonical_codes()[:1]
    act = lambda c, rng: game.expert_codes(c)  # noqa: E731
    with pytest.raises(InvalidSettingsError, match="instance id must be an integer >= 0, got -1"):
        evaluate(game, act, codes, [-1], split="x")
    with pytest.raises(
        InvalidSettingsError,
        match=r"seed must be an integer in 0\.\.4294967295 \(a seed numpy accepts\), got -2",
    ):
        evaluate(game, act, codes, [0], split="x", seed=-2)
    with pytest.raises(InvalidSettingsError, match="1 instances but 2 ids"):
        evaluate(game, act, codes, [0, 1], split="x")


def test_abstention_is_null_in_json_unless_measured() -> None:
    """Without ``abstains`` nothing was measured: 0 would claim the policy never abstained."""
    game = get_game("TwoPileNim")
    codes = game.canonical_codes()[:2]
    act = lambda c, rng: game.expert_codes(c)  # noqa: E731
    plain = evaluate(game, act, codes, [0, 1], split="x").to_json()
    assert plain["abstain_rate"] is None
    assert [i["abstained"] for i in plain["instances"]] == [None, None]
    always = evaluate(game, act, codes, [0, 1], split="x", abstains=lambda c: True).to_json()
    assert always["abstain_rate"] == 1.0
    assert [i["abstained"] for i in always["instances"]] == [i["steps"] for i in plain["instances"]]


@pytest.mark.parametrize("horizon", [0, -3, 2.5, True])
def test_a_horizon_that_is_not_a_positive_count_is_refused(horizon: object) -> None:
    game = get_game("TwoPileNim")
    act = lambda c, rng: game.expert_codes(c)  # noqa: E731
    with pytest.raises(InvalidSettingsError, match="horizon must be an integer >= 1"):
        evaluate(game, act, game.canonical_codes()[:1], [0], split="x", horizon=horizon)  # type: ignore[arg-type]


def test_a_canonical_split_of_another_name_is_refused() -> None:
    """A misspelt "train" must not evaluate on the held-out instances."""
    from twolip.splits import canonical_split

    game = get_game("TwoPileNim")
    assert canonical_split(game, "train").ids == list(range(10))
    assert canonical_split(game, "test").ids == list(range(10, 20))
    with pytest.raises(InvalidSettingsError, match="one of train, test, got 'training'"):
        canonical_split(game, "training")  # type: ignore[arg-type]
