"""Likelihood, prior and particle posterior."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from twolip.errors import InvalidSettingsError, TwolipError
from twolip.policy.dnf import DNF, FALSE, TRUE
from twolip.policy.posterior import (
    PosteriorSettings,
    infer_posterior,
    likelihood_bound,
    log_likelihood,
    log_prior,
)
from twolip.policy.trees import propose_particles

RULE = DNF((((0, True), (3, False)),))


def naive_log_likelihood(
    d: DNF, X: np.ndarray, y: np.ndarray, w: np.ndarray, efn: float, efp: float
) -> float:
    prob = {(True, True): 1 - efn, (True, False): efn, (False, True): efp, (False, False): 1 - efp}
    total = 0.0
    for row, label, weight in zip(X.tolist(), y.tolist(), w.tolist(), strict=True):
        h = any(all(row[j] == p for j, p in c) for c in d.clauses)
        total += weight * math.log(prob[(bool(label), h)])
    return total


def test_log_likelihood_matches_naive_loop() -> None:
    rng = np.random.default_rng(0)
    for _ in range(20):
        X = rng.random((60, 5)) < 0.5
        X = X[rng.integers(0, 60, 80)]
        y = rng.random(80) < 0.4
        w = rng.uniform(0, 2, 80)
        particles = [
            DNF(
                tuple(
                    tuple(
                        (int(rng.integers(5)), bool(rng.integers(2)))
                        for _ in range(rng.integers(0, 3))
                    )
                    for _ in range(rng.integers(0, 3))
                )
            )
            for _ in range(8)
        ]
        efn, efp = rng.uniform(0.001, 0.3, 2)
        got = log_likelihood(particles, X, y, w, efn, efp)
        want = [naive_log_likelihood(p, X, y, w, efn, efp) for p in particles]
        np.testing.assert_allclose(got, want, rtol=1e-10, atol=1e-9)


def test_log_likelihood_edge_cases() -> None:
    X = np.zeros((0, 2), dtype=bool)
    one = DNF((((1, True),),))
    assert log_likelihood([one], X, X[:, 0], np.zeros(0), 0.1, 0.1).tolist() == [0.0]
    X = np.ones((3, 2), dtype=bool)
    y = np.array([1, 1, 0], dtype=bool)
    got = log_likelihood([TRUE, FALSE], X, y, np.ones(3), 0.1, 0.2)
    np.testing.assert_allclose(
        got, [2 * math.log(0.9) + math.log(0.2), 2 * math.log(0.1) + math.log(0.8)]
    )
    with pytest.raises(ValueError, match="feature 3"):
        log_likelihood([RULE], X, y, np.ones(3), 0.1, 0.1)


def test_log_prior() -> None:
    lp = np.array([-1.0, -2.0, -3.0, -4.0])
    s = PosteriorSettings(alpha=0.5, feature_prior_weight=2.0)
    d = DNF((((0, True), (3, False)), ((0, True), (1, True))))
    # complexity = 4 literals + 2 clauses; literal occurrences: f0 twice, f1, f3
    assert log_prior(d, lp, s) == pytest.approx(-0.5 * 6 + 2.0 * (-1 - 1 - 2 - 4))
    assert log_prior(FALSE, lp, s) == 0.0
    assert log_prior(TRUE, lp, s) == -0.5


def synthetic(rng: np.random.Generator, n: int = 600, m: int = 10) -> tuple:
    X = rng.random((n, m)) < 0.4
    y = X[:, 0] & ~X[:, 3]
    return X, y


def test_posterior_finds_the_true_rule() -> None:
    rng = np.random.default_rng(1)
    X, y = synthetic(rng)
    w = np.ones(len(y))
    priors = np.full(X.shape[1], -1.0)
    candidates = propose_particles(X, y, w, list(range(X.shape[1])))
    post = infer_posterior(candidates, X, y, w, priors, PosteriorSettings(num_particles=5))
    assert post.map_particle() == RULE
    assert post.weights.sum() == pytest.approx(1.0)
    assert np.all(np.diff(post.log_posteriors) <= 0)
    assert np.all(np.diff(post.weights) <= 1e-15)
    assert len(post.particles) == min(5, len(set(candidates)))
    np.testing.assert_allclose(post.log_posteriors, post.log_likelihoods + post.log_priors)


def test_posterior_prefers_the_simple_rule_under_label_noise() -> None:
    rng = np.random.default_rng(2)
    X, y = synthetic(rng, n=800)
    y = y ^ (rng.random(len(y)) < 0.03)
    w = np.ones(len(y))
    order = [4, 5, 6, 7, 8, 9, 1, 2, 0, 3]  # f0 and f3 only enter with the full set
    untruncated = propose_particles(X, y, w, order, cut_depth=0)
    assert RULE not in untruncated  # unpruned trees also isolate the flipped labels
    candidates = propose_particles(X, y, w, order)
    post = infer_posterior(candidates, X, y, w, np.full(10, -1.0), PosteriorSettings())
    assert post.map_particle() == RULE


def test_weights_are_stable_for_huge_scores() -> None:
    rng = np.random.default_rng(3)
    X, y = synthetic(rng, n=20000)
    w = np.full(len(y), 100.0)
    post = infer_posterior([RULE, TRUE, FALSE], X, y, w, np.zeros(10), PosteriorSettings())
    assert post.log_posteriors[-1] < -1e5  # exp() of this underflows without the max shift
    assert post.weights.tolist() == [1.0, 0.0, 0.0]
    assert post.map_particle() == RULE


def test_a_prior_that_overflows_every_rule_is_refused_not_nan_weights() -> None:
    """alpha * complexity overflows to inf for every rule: exp(-inf - -inf) would be NaN."""
    rng = np.random.default_rng(3)
    X, y = synthetic(rng, n=200)
    rules = [RULE, DNF((((0, True),),))]  # no TRUE or FALSE: complexity 0 keeps a finite prior
    with pytest.raises(InvalidSettingsError, match=r"alpha=1e\+308.*overflows for every particle"):
        infer_posterior(rules, X, y, np.ones(len(y)), np.zeros(10), PosteriorSettings(alpha=1e308))
    post = infer_posterior(
        [*rules, TRUE], X, y, np.ones(len(y)), np.zeros(10), PosteriorSettings(alpha=1e308)
    )
    assert post.weights.tolist() == [1.0, 0.0, 0.0] and post.map_particle() == TRUE


def test_ties_are_resolved_deterministically() -> None:
    rng = np.random.default_rng(4)
    X = rng.random((100, 4)) < 0.5
    X[:, 2] = X[:, 1]  # f1 and f2 are indistinguishable on the data
    y = X[:, 1].copy()
    a, b = DNF((((1, True),),)), DNF((((2, True),),))
    long = DNF((((1, True), (0, True)), ((1, True), (0, False))))  # same predictions, longer
    s = PosteriorSettings(alpha=0.0, feature_prior_weight=0.0)  # only the likelihood counts
    for cands in ([a, b, long], [long, b, a], [b, long, a, b]):
        post = infer_posterior(cands, X, y, np.ones(100), np.zeros(4), s)
        assert post.particles == [a, b, long]
        assert post.weights.tolist() == pytest.approx([1 / 3] * 3)
    assert infer_posterior([b, long, a], X, y, np.ones(100), np.zeros(4), s).map_particle() == a


def test_settings_and_input_errors() -> None:
    for bad in (
        {"eps_fn": 0.0},
        {"eps_fp": 0.5},
        {"alpha": -1.0},
        {"alpha": math.inf},
        {"num_particles": 0},
        {"feature_prior_weight": -0.1},
    ):
        with pytest.raises(InvalidSettingsError):
            PosteriorSettings(**bad)
    assert issubclass(InvalidSettingsError, TwolipError)
    X = np.zeros((2, 1), dtype=bool)
    y = np.array([True, False])
    with pytest.raises(ValueError, match="no candidate"):
        infer_posterior([], X, y, np.ones(2), np.zeros(1), PosteriorSettings())
    with pytest.raises(ValueError, match="log-priors"):
        infer_posterior([TRUE], X, y, np.ones(2), np.array([np.nan]), PosteriorSettings())
    with pytest.raises(ValueError, match="shape"):
        infer_posterior([TRUE], X, y[:1], np.ones(2), np.zeros(1), PosteriorSettings())


def test_likelihood_bound_is_the_best_any_rule_reaches() -> None:
    rng = np.random.default_rng(5)
    for _ in range(20):
        X = rng.random((25, 3)) < 0.5
        y = rng.random(25) < 0.5
        w = rng.uniform(0.1, 2.0, 25)
        efn, efp = rng.uniform(0.01, 0.3, 2)
        distinct = sorted(set(map(tuple, X.tolist())))
        rules = []
        for labels in itertools.product((False, True), repeat=len(distinct)):
            minterms = [
                tuple((j, bool(v)) for j, v in enumerate(x))
                for x, lab in zip(distinct, labels, strict=True)
                if lab
            ]
            rules.append(DNF(tuple(minterms)))
        best = log_likelihood(rules, X, y, w, efn, efp).max()
        assert likelihood_bound(X, y, w, efn, efp) == pytest.approx(best, rel=1e-12)


def exhaustive(
    cands: list[DNF],
    X: np.ndarray,
    y: np.ndarray,
    w: np.ndarray,
    lfp: np.ndarray,
    s: PosteriorSettings,
) -> list[DNF]:
    unique = list(dict.fromkeys(cands))
    lpost = log_likelihood(unique, X, y, w, s.eps_fn, s.eps_fp) + np.array(
        [log_prior(p, lfp, s) for p in unique]
    )
    order = sorted(
        range(len(unique)), key=lambda i: (-lpost[i], unique[i].complexity(), unique[i].clauses)
    )
    return [unique[i] for i in order[: s.num_particles]]


def test_early_stopping_gives_the_exhaustive_answer(monkeypatch: pytest.MonkeyPatch) -> None:
    import twolip.policy.posterior as posterior_module

    rng = np.random.default_rng(6)
    X = rng.random((300, 30)) < 0.5
    y = (X[:, 0] & ~X[:, 3]) ^ (rng.random(300) < 0.05)
    w = np.ones(300)
    order = rng.permutation(30).tolist()
    cands = propose_particles(X, y, w, order, prefix_sizes=range(1, 31), seeds=(0, 1))
    lfp = -rng.uniform(0.5, 2.0, 30)
    scored: list[int] = []

    def counting(particles: list[DNF], *args: object) -> np.ndarray:
        scored.append(len(particles))
        return log_likelihood(particles, *args)  # type: ignore[arg-type]

    monkeypatch.setattr(posterior_module, "log_likelihood", counting)
    for s in (PosteriorSettings(), PosteriorSettings(num_particles=3, alpha=0.2)):
        scored.clear()
        got = infer_posterior(cands, X, y, w, lfp, s).particles
        assert got == exhaustive(cands, X, y, w, lfp, s)
        assert sum(scored) < len(set(cands)), "expected the bound to skip some candidates"
