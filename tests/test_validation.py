"""Held-out accuracy of a library: 1 for a rule that generalizes, chance for memorizing."""

from __future__ import annotations

import numpy as np
import pytest

from twolip.data import ContrastiveDataset
from twolip.learner import PolicyLearner
from twolip.validation import demonstration_folds, held_out_accuracy, state_folds

CELLS = 6


def _dataset(num_demos: int, states_per_demo: int, seed: int = 0) -> ContrastiveDataset:
    """Every state is a 1 x CELLS strip with one expert cell; every cell is an example."""
    rng = np.random.default_rng(seed)
    n_states = num_demos * states_per_demo
    experts = rng.integers(CELLS, size=n_states)
    cells = np.array([[0, c] for _ in range(n_states) for c in range(CELLS)], dtype=np.int64)
    state_of = np.repeat(np.arange(n_states), CELLS)
    y = cells[:, 1] == experts[state_of]
    return ContrastiveDataset(
        states=[np.zeros((1, CELLS), dtype=np.int8) for _ in range(n_states)],
        state_demo=np.repeat(np.arange(num_demos), states_per_demo),
        state_of=state_of,
        cells=cells,
        y=y,
        w=np.ones(len(y)),
    )


def test_a_feature_that_is_the_rule_scores_one() -> None:
    data = _dataset(4, 3)
    X = data.y[:, None].copy()
    assert held_out_accuracy(PolicyLearner(), data, X, np.array([-1.0])) == 1.0


def test_a_constant_feature_scores_chance() -> None:
    data = _dataset(4, 3)
    X = np.ones((len(data), 1), dtype=bool)
    score = held_out_accuracy(PolicyLearner(), data, X, np.array([-1.0]))
    assert score == pytest.approx(1.0 / CELLS)


def test_a_feature_that_memorizes_each_demonstration_scores_chance() -> None:
    """One feature per demonstration, true at its expert cells only: it separates the training
    data perfectly but says nothing about a demonstration it was not fitted on."""
    data = _dataset(4, 3, seed=1)
    demo_of_row = data.state_demo[data.state_of]
    X = np.stack([data.y & (demo_of_row == d) for d in range(4)], axis=1)
    score = held_out_accuracy(PolicyLearner(), data, X, np.full(4, -1.0))
    assert score == pytest.approx(1.0 / CELLS)
    both = np.concatenate([X, data.y[:, None]], axis=1)
    assert held_out_accuracy(PolicyLearner(), data, both, np.full(5, -1.0)) == 1.0


def test_needs_two_demonstrations_and_a_matching_matrix() -> None:
    one = _dataset(1, 4)
    assert held_out_accuracy(PolicyLearner(), one, one.y[:, None], np.array([-1.0])) is None
    data = _dataset(3, 2)
    with pytest.raises(ValueError, match="shape"):
        held_out_accuracy(PolicyLearner(), data, data.y[:, None], np.array([-1.0, -2.0]))


def test_folds_cover_every_demonstration_once() -> None:
    data = _dataset(7, 1)
    folds = demonstration_folds(data, 3)
    assert len(folds) == 3
    assert sorted(np.concatenate(folds).tolist()) == list(range(7))
    assert len(demonstration_folds(_dataset(2, 1), 5)) == 2
    with pytest.raises(ValueError, match="at least 2 folds"):
        demonstration_folds(data, 1)


def test_one_demonstration_can_hold_out_its_states() -> None:
    """By states, a feature that is the rule still scores 1, a constant chance, and a feature
    per state that memorizes it says nothing about the other states."""
    one = _dataset(1, 6, seed=2)
    rule = one.y[:, None].copy()
    assert held_out_accuracy(PolicyLearner(), one, rule, np.array([-1.0]), by_states=True) == 1.0
    const = np.ones((len(one), 1), dtype=bool)
    score = held_out_accuracy(PolicyLearner(), one, const, np.array([-1.0]), by_states=True)
    assert score == pytest.approx(1.0 / CELLS)
    memo = np.stack([one.y & (one.state_of == s) for s in range(6)], axis=1)
    score = held_out_accuracy(PolicyLearner(), one, memo, np.full(6, -1.0), by_states=True)
    assert score == pytest.approx(1.0 / CELLS)
    single = _dataset(1, 1)
    assert (
        held_out_accuracy(
            PolicyLearner(), single, single.y[:, None], np.array([-1.0]), by_states=True
        )
        is None
    )


def test_state_folds_cover_every_state_once() -> None:
    data = _dataset(1, 7)
    folds = state_folds(data, 3)
    assert len(folds) == 3
    assert sorted(np.concatenate(folds).tolist()) == list(range(7))
    assert folds[0].tolist() == [0, 3, 6]
    with pytest.raises(ValueError, match="at least 2 folds"):
        state_folds(data, 1)


def test_each_fold_is_scored_by_the_policy_fit_would_act_by(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """The held-out check asks the learner for the rules it acts by (the token-grown rule on
    the given partitions, the backup posterior), not for its bare posterior."""
    data = _dataset(3, 2, seed=3)
    X = np.stack([data.y, np.ones(len(data), dtype=bool)], axis=1)
    seen: list[tuple[int, ...]] = []
    real = PolicyLearner.acting_rules

    def spy(self: PolicyLearner, *args: object, **kw: object) -> object:
        seen.append(tuple(kw["partitions"]))  # type: ignore[arg-type]
        return real(self, *args, **kw)  # type: ignore[arg-type]

    monkeypatch.setattr(PolicyLearner, "acting_rules", spy)
    learner = PolicyLearner(backoff=1e-6, token_trees=True)
    assert held_out_accuracy(learner, data, X, np.full(2, -1.0), partitions=[1]) == 1.0
    assert seen == [(1,)] * 3


def test_acting_rules_mix_in_the_backup_posterior() -> None:
    data = _dataset(3, 2, seed=4)
    X = np.stack([data.y, np.ones(len(data), dtype=bool)], axis=1)
    priors = np.full(2, -1.0)
    plain = PolicyLearner(cut_depth=0, balance="plain")
    rules, _, _ = plain.acting_rules(X, data.y, data.w, priors, groups=data.state_of)
    posterior, _ = plain.infer(X, data.y, data.w, priors, groups=data.state_of)
    assert rules == list(posterior.particles)
    backed = PolicyLearner(cut_depth=0, balance="plain", backoff=0.25)
    mixed, mixed_w, _ = backed.acting_rules(X, data.y, data.w, priors, groups=data.state_of)
    assert mixed_w.sum() == pytest.approx(1.0)
    assert set(rules) <= set(mixed)


def test_rollouts_count_the_held_out_instances_a_fold_policy_solves() -> None:
    """Each fold's success is what ``fit`` on the other demonstrations, played on the held-out
    demonstration's instance by the evaluation, gives; a library too poor to act scores 0."""
    from twolip.data import build_dataset, collect_demonstrations
    from twolip.evaluation import evaluate
    from twolip.features.featurize import featurize
    from twolip.games import get_game
    from twolip.induction.oracle import oracle_library
    from twolip.validation import Rollouts, held_out_check

    game = get_game("TwoPileNim")
    ids = [0, 1, 2]
    demos = collect_demonstrations(game, ids)
    data = build_dataset(game, demos)
    learner = PolicyLearner(tree_seeds=(0,))
    got = {}
    for n in (31, 3):
        f = featurize(game, data, oracle_library(game, n), workers=1)
        priors = np.array([x.log_prior for x in f.library])
        got[n] = held_out_check(learner, data, f.X, priors, rollouts=Rollouts(game, f.library))
    solved = 0
    for k in range(len(ids)):
        rest = [d for j, d in enumerate(demos) if j != k]
        sub = build_dataset(game, rest)
        fitted = learner.fit(
            game, rest, sub, featurize(game, sub, oracle_library(game, 31), workers=1)
        )
        assert fitted.policy_ is not None
        report = evaluate(game, fitted.policy_.act, [demos[k].states[0]], [k], split="x")
        solved += report.success
        fitted.policy_.close()
    assert got[31] is not None and got[31].success == pytest.approx(solved / 3)
    assert got[3] is not None and got[3].success == 0.0
    assert solved > 0
    plain = held_out_check(learner, data, data.y[:, None], np.array([-1.0]))
    assert plain is not None and plain.success is None


def test_a_mirror_image_is_held_out_with_its_demonstration() -> None:
    """A library memorizing each demonstration (and its mirror image) says nothing about a
    demonstration it was not fitted on, mirrored data or not: the folds keep the two together,
    in demonstration folds and in the state folds of a single demonstration."""
    from twolip.data import DatasetSettings, collect_demonstrations
    from twolip.games import get_game
    from twolip.validation import can_hold_out, original_states

    game = get_game("StopTheFall")
    demos = collect_demonstrations(game, [3, 5, 7])
    k = len(demos)
    data = DatasetSettings(mirror=True).build(game, demos, seed=0)
    assert sorted(np.concatenate(demonstration_folds(data, 5)).tolist()) == [0, 1, 2]
    origin = data.state_demo[data.state_of] % k
    X = np.stack([data.y & (origin == d) for d in range(k)], axis=1)
    assert held_out_accuracy(PolicyLearner(), data, X, np.full(k, -1.0)) < 0.2

    one = DatasetSettings(mirror=True).build(game, demos[:1], seed=0)
    assert not can_hold_out(one)  # its mirror image is not a second demonstration
    originals = original_states(one)
    steps = len(demos[0].states)
    assert steps >= 2
    assert originals.tolist() == [*range(steps), *range(steps)]
    assert len(state_folds(one, 5)) == min(5, steps)
    X1 = np.stack([one.y & (originals[one.state_of] == s) for s in range(steps)], axis=1)
    score = held_out_accuracy(PolicyLearner(), one, X1, np.full(steps, -1.0), by_states=True)
    assert score is not None and score < 0.5
