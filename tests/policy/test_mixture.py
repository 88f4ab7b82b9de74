"""Posterior-mixture scoring, argmax tie-breaking and explanations."""

from __future__ import annotations

from collections import Counter

import numpy as np
import pytest

from twolip.policy.dnf import DNF, FALSE
from twolip.policy.mixture import MixturePolicy

A = DNF((((0, True), (1, False)),))  # f0 and not f1
B = DNF((((0, True),),))  # f0
NAMES = ["near_goal", "blocked", "unused"]


def masks() -> np.ndarray:
    F = np.zeros((3, 2, 3), dtype=bool)
    F[0] = [[1, 1, 0], [1, 0, 0]]
    F[1] = [[0, 1, 0], [0, 0, 0]]
    return F


def test_scores_are_the_weighted_vote() -> None:
    policy = MixturePolicy([A, B], np.array([3.0, 1.0]))
    np.testing.assert_allclose(policy.scores(masks()), [[1.0, 0.25, 0.0], [1.0, 0.0, 0.0]])
    assert policy.features == (0, 1)
    only_map = MixturePolicy([A, B], np.array([3.0, 1.0]), use_map=True)
    np.testing.assert_allclose(only_map.scores(masks()), [[1.0, 0.0, 0.0], [1.0, 0.0, 0.0]])
    assert only_map.map_particle == A


def test_unused_feature_rows_are_ignored() -> None:
    policy = MixturePolicy([A, B], np.array([0.5, 0.5]))
    F = masks()
    G = F.copy()
    G[2] = ~G[2]
    np.testing.assert_array_equal(policy.scores(F), policy.scores(G))


def test_choose_takes_the_unique_argmax() -> None:
    policy = MixturePolicy([A], np.array([1.0]))
    s = np.array([[0.1, 0.7, 0.2], [0.0, 0.3, 0.69]])
    assert policy.choose(s, np.random.default_rng(0)) == (0, 1)


def test_ties_are_deterministic_per_rng_and_uniform() -> None:
    policy = MixturePolicy([A, B], np.array([3.0, 1.0]))
    s = policy.scores(masks())  # cells (0, 0) and (1, 0) tie at 1.0
    picks = [policy.choose(s, np.random.default_rng(seed)) for seed in range(20)]
    assert picks == [policy.choose(s, np.random.default_rng(seed)) for seed in range(20)]
    rng = np.random.default_rng(1)
    counts = Counter(policy.choose(s, rng) for _ in range(2000))
    assert set(counts) == {(0, 0), (1, 0)}
    assert 880 <= counts[(0, 0)] <= 1120


def test_all_zero_scores_choose_uniformly_over_the_grid() -> None:
    policy = MixturePolicy([FALSE], np.array([1.0]))
    s = policy.scores(masks())
    assert not s.any()
    rng = np.random.default_rng(2)
    counts = Counter(policy.choose(s, rng) for _ in range(3000))
    assert len(counts) == 6
    assert all(400 <= c <= 600 for c in counts.values())


def test_first_ties_take_the_first_cell_in_row_major_order() -> None:
    policy = MixturePolicy([A, B], np.array([3.0, 1.0]), ties="first")
    s = policy.scores(masks())  # cells (0, 0) and (1, 0) tie at 1.0
    assert {policy.choose(s, np.random.default_rng(seed)) for seed in range(50)} == {(0, 0)}
    s2 = np.array([[0.0, 0.5, 0.2], [0.5, 0.1, 0.5]])
    assert policy.choose(s2, np.random.default_rng(0)) == (0, 1)


def test_first_ties_click_the_top_left_cell_where_nothing_is_allowed() -> None:
    policy = MixturePolicy([FALSE], np.array([1.0]), ties="first")
    assert policy.choose(policy.scores(masks()), np.random.default_rng(5)) == (0, 0)


@pytest.mark.parametrize("ties", ["random", "first"])
def test_each_choice_draws_once_from_the_generator_in_either_tie_mode(ties: str) -> None:
    policy = MixturePolicy([A, B], np.array([3.0, 1.0]), ties=ties)
    for s in (policy.scores(masks()), np.array([[0.0, 0.9], [0.1, 0.2]])):
        rng, twin = np.random.default_rng(7), np.random.default_rng(7)
        policy.choose(s, rng)
        twin.integers(int((s == s.max()).sum()))
        assert rng.integers(1 << 30) == twin.integers(1 << 30)


def test_an_unknown_tie_mode_is_refused_with_the_typed_error() -> None:
    from twolip.errors import InvalidSettingsError

    with pytest.raises(InvalidSettingsError, match="ties must be one of random, first"):
        MixturePolicy([A], np.ones(1), ties="last")


def test_explain_exact_text() -> None:
    policy = MixturePolicy([B, A], np.array([1.0, 3.0]))
    assert policy.explain(NAMES) == (
        "policy: posterior mixture of 2 particles\n"
        "MAP rule: (near_goal and not blocked)\n"
        "top 2 of 2 particles:\n"
        "  1. w=0.7500  (near_goal and not blocked)\n"
        "  2. w=0.2500  (near_goal)"
    )
    assert MixturePolicy([B, A], np.array([1.0, 3.0]), use_map=True).explain(NAMES, top=1) == (
        "policy: MAP rule alone (of 2 particles)\n"
        "MAP rule: (near_goal and not blocked)\n"
        "top 1 of 2 particles:\n"
        "  1. w=0.7500  (near_goal and not blocked)"
    )


def test_bad_inputs() -> None:
    with pytest.raises(ValueError, match="at least one"):
        MixturePolicy([], np.zeros(0))
    with pytest.raises(ValueError, match="one weight per particle"):
        MixturePolicy([A], np.ones(2))
    with pytest.raises(ValueError, match="not all zero"):
        MixturePolicy([A], np.zeros(1))
    policy = MixturePolicy([A], np.ones(1))
    with pytest.raises(ValueError, match="finite"):
        policy.choose(np.array([[np.nan, 1.0]]), np.random.default_rng(0))
    with pytest.raises(ValueError, match="feature 1"):
        policy.scores(np.zeros((1, 2, 2), dtype=bool))


def test_normalized_scores_spread_each_particle_over_its_cells() -> None:
    """``act="normalized"``: w_k h_k / |A_k|, the probability the posterior's policy clicks a
    cell (A allows 2 cells, B 3)."""
    policy = MixturePolicy([A, B], np.array([3.0, 1.0]), act="normalized")
    a, b = 0.75 / 2, 0.25 / 3
    np.testing.assert_allclose(policy.scores(masks()), [[a + b, b, 0.0], [a + b, 0.0, 0.0]])
    nothing = MixturePolicy([FALSE], np.array([1.0]), act="normalized")
    assert not nothing.scores(masks()).any()
    with pytest.raises(ValueError, match="act must be one of"):
        MixturePolicy([A], np.array([1.0]), act="sampled")
