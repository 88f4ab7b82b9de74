"""Greedy rule simplification: neighbours, ascent, and its use in the learner."""

from __future__ import annotations

import numpy as np

from twolip.learner import PolicyLearner
from twolip.policy.dnf import DNF, FALSE
from twolip.policy.posterior import PosteriorSettings, log_likelihood, log_prior
from twolip.policy.simplify import deletions, simplify


def test_deletions_are_every_rule_one_piece_shorter() -> None:
    rule = DNF((((0, True), (1, False)), ((2, True),)))
    got = set(deletions(rule))
    want = {
        DNF((((2, True),),)),  # first clause dropped
        DNF((((1, False),), ((2, True),))),
        DNF((((0, True),), ((2, True),))),
        DNF((((0, True), (1, False)),)),  # second clause dropped
        DNF((((0, True), (1, False)), ())),  # its only literal dropped: the clause is True
    }
    assert got == want
    assert deletions(FALSE) == []


def test_simplify_ends_where_no_deletion_helps_and_never_scores_lower() -> None:
    rng = np.random.default_rng(0)
    X = rng.random((200, 6)) < 0.5
    y = X[:, 0] & ~X[:, 1]  # the true rule has two literals
    w = np.ones(len(y))
    lfp = np.full(6, -2.0)
    settings = PosteriorSettings(eps_fn=1e-3, eps_fp=1e-2)

    def score(rules: list[DNF]) -> np.ndarray:
        prior = np.array([log_prior(r, lfp, settings) for r in rules])
        return log_likelihood(rules, X, y, w, 1e-3, 1e-2) + prior

    noisy = DNF(
        (((0, True), (1, False), (2, True)), ((0, True), (1, False), (2, False), (3, True)))
    )
    (short,) = simplify([noisy], score)
    assert score([short])[0] >= score([noisy])[0]
    assert all(score([d])[0] <= score([short])[0] + 1e-9 for d in deletions(short))
    assert short == DNF((((0, True), (1, False)),))


def test_learner_with_simplify_keeps_a_rule_at_least_as_good() -> None:
    rng = np.random.default_rng(1)
    X = rng.random((300, 8)) < 0.5
    y = (X[:, 0] & X[:, 1]) | (rng.random(300) < 0.02)  # a little label noise
    w = np.ones(len(y))
    lfp = np.linspace(-2.0, -4.0, 8)
    plain, _ = PolicyLearner().infer(X, y, w, lfp)
    simpler, _ = PolicyLearner(simplify=5).infer(X, y, w, lfp)
    assert simpler.log_posteriors[0] >= plain.log_posteriors[0] - 1e-9
    assert simpler.particles[0].num_literals <= plain.particles[0].num_literals
