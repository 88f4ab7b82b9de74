"""The per-state policy likelihood, checked against plain loops and exhaustive rule search."""

from __future__ import annotations

import math

import numpy as np
import pytest

from twolip.policy.dnf import DNF, FALSE, TRUE
from twolip.policy.posterior import (
    InvalidSettingsError,
    PosteriorSettings,
    infer_posterior,
    state_likelihood_bound,
    state_log_likelihood,
)
from twolip.policy.rows import aggregate_state_rows


def naive_state_ll(
    allowed: np.ndarray, y: np.ndarray, w: np.ndarray, groups: np.ndarray, eps: float, beta: float
) -> float:
    """Sum over states of the weighted log-probability of the expert's click, one row at a time."""
    total = 0.0
    for s in sorted(set(groups.tolist())):
        rows = [i for i in range(len(y)) if groups[i] == s]
        tp = sum(1 for i in rows if y[i] and allowed[i])
        na = sum(1 for i in rows if allowed[i])
        weight = sum(w[i] for i in rows if y[i])
        if tp > 0:
            ll = math.log(1 - eps) + math.log(tp) - beta * math.log(max(na, 1))
        else:
            ll = math.log(eps) - math.log(max(1, len(rows) - na))
        total += weight * ll
    return total


def holds(d: DNF, row: np.ndarray) -> bool:
    return any(all(row[j] == p for j, p in c) for c in d.clauses)


def random_problem(rng: np.random.Generator, n_states: int = 6, m: int = 3):
    rows, labels, groups = [], [], []
    for s in range(n_states):
        cells = int(rng.integers(2, 9))
        X = rng.random((cells, m)) < 0.5
        y = np.zeros(cells, dtype=bool)
        y[rng.integers(cells, size=int(rng.integers(1, 3)))] = True
        rows.append(X)
        labels.append(y)
        groups.append(np.full(cells, s))
    return np.concatenate(rows), np.concatenate(labels), np.concatenate(groups)


def random_rules(rng: np.random.Generator, m: int, k: int) -> list[DNF]:
    return [
        DNF(
            tuple(
                tuple(
                    (int(rng.integers(m)), bool(rng.integers(2))) for _ in range(rng.integers(0, 3))
                )
                for _ in range(rng.integers(0, 3))
            )
        )
        for _ in range(k)
    ] + [TRUE, FALSE]


@pytest.mark.parametrize("beta", [0.5, 1.0, 2.0])
def test_state_likelihood_matches_naive_loop(beta: float) -> None:
    rng = np.random.default_rng(1)
    for _ in range(15):
        X, y, g = random_problem(rng)
        w = rng.uniform(0.2, 2.0, len(y))
        eps = float(rng.uniform(1e-6, 0.2))
        rules = random_rules(rng, X.shape[1], 8)
        got = state_log_likelihood(rules, X, y, w, g, eps, beta)
        want = [
            naive_state_ll(np.array([holds(r, x) for x in X]), y, w, g, eps, beta) for r in rules
        ]
        np.testing.assert_allclose(got, want, rtol=1e-10, atol=1e-9)


def test_state_rows_aggregated_score_the_same() -> None:
    rng = np.random.default_rng(2)
    X, y, g = random_problem(rng, n_states=8, m=2)  # few columns: many repeated rows
    w = np.ones(len(y))
    rules = random_rules(rng, 2, 10)
    Xs, ys, ws, gs, cs = aggregate_state_rows(X, y, w, g)
    assert len(ys) < len(y)
    np.testing.assert_allclose(
        state_log_likelihood(rules, Xs, ys, ws, gs, 1e-3, 1.5, cs),
        state_log_likelihood(rules, X, y, w, g, 1e-3, 1.5),
        rtol=1e-12,
    )


@pytest.mark.parametrize("beta", [0.0, 0.5, 1.0, 3.0])
def test_state_bound_is_at_least_every_rule(beta: float) -> None:
    """Exhaustive: every Boolean function of 3 features (256 truth tables) stays under the bound."""
    rng = np.random.default_rng(3)
    for _ in range(10):
        X, y, g = random_problem(rng, n_states=5, m=3)
        w = rng.uniform(0.5, 1.5, len(y))
        eps = 1e-4
        bound = state_likelihood_bound(X, y, w, g, eps, beta)
        codes = X @ np.array([1, 2, 4])
        best = max(
            naive_state_ll(
                np.array([(table >> int(c)) & 1 for c in codes], bool), y, w, g, eps, beta
            )
            for table in range(256)
        )
        assert best <= bound + 1e-9


def test_state_likelihood_punishes_abstaining() -> None:
    """A rule that allows nothing where the expert acted loses to one that allows the click among
    a few cells, although it is simpler: the abstention the example likelihood tolerates."""
    X = np.array([[1, 0], [0, 1], [0, 1], [0, 0]] * 3, dtype=bool)
    y = np.array([1, 0, 0, 0] * 3, dtype=bool)
    g = np.repeat(np.arange(3), 4)
    w = np.ones(len(y))
    rules = [FALSE, DNF((((0, True),),))]
    ll = state_log_likelihood(rules, X, y, w, g, 1e-6, 1.0)
    assert ll[1] == pytest.approx(3 * math.log1p(-1e-6))
    assert ll[0] == pytest.approx(3 * (math.log(1e-6) - math.log(4)))
    post = infer_posterior(
        rules, X, y, w, np.zeros(2), PosteriorSettings(likelihood="state", eps_fn=1e-6), groups=g
    )
    assert post.map_particle() == rules[1]


def test_state_likelihood_settings_are_checked() -> None:
    with pytest.raises(InvalidSettingsError, match="likelihood must be one of"):
        PosteriorSettings(likelihood="per-cell")  # type: ignore[arg-type]
    with pytest.raises(InvalidSettingsError, match="beta"):
        PosteriorSettings(beta=-1.0)
    X = np.ones((2, 1), dtype=bool)
    with pytest.raises(ValueError, match="groups="):
        infer_posterior(
            [TRUE],
            X,
            np.array([1, 0], bool),
            np.ones(2),
            np.zeros(1),
            PosteriorSettings(likelihood="state"),
        )


def test_infer_posterior_state_equals_exhaustive_ranking() -> None:
    """Pruning by the bound keeps exactly the top rules that scoring every candidate would."""
    rng = np.random.default_rng(4)
    X, y, g = random_problem(rng, n_states=10, m=4)
    w = np.ones(len(y))
    cands = list(dict.fromkeys(random_rules(rng, 4, 200)))
    settings = PosteriorSettings(likelihood="state", eps_fn=1e-4, beta=1.0, num_particles=5)
    lfp = rng.uniform(-3, -1, 4)
    post = infer_posterior(cands, X, y, w, lfp, settings, groups=g)
    ll = state_log_likelihood(cands, X, y, w, g, 1e-4, 1.0)
    from twolip.policy.posterior import log_prior

    lp = np.array([log_prior(c, lfp, settings) for c in cands])
    full = sorted(
        range(len(cands)), key=lambda i: (-(ll[i] + lp[i]), cands[i].complexity(), cands[i].clauses)
    )
    assert post.particles == [cands[i] for i in full[:5]]
