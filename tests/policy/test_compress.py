"""Clause re-induction: shorter rules that keep every covered positive and admit no new negative."""

from __future__ import annotations

import numpy as np
import pytest

from twolip.learner import PolicyLearner
from twolip.policy.compress import _Rows, compress, induce_clause
from twolip.policy.dnf import DNF
from twolip.policy.posterior import log_likelihood, state_log_likelihood
from twolip.policy.trees import propose_particles


def _random_problem(seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    X = rng.random((300, 12)) < 0.4
    y = (X[:, 0] & ~X[:, 1]) | (X[:, 2] & X[:, 3] & X[:, 4])
    y ^= rng.random(len(y)) < 0.05  # label noise: trees isolate it with long clauses
    return X, y, rng.uniform(0.5, 2.0, len(y))


@pytest.mark.parametrize("seed", range(6))
def test_compressed_rules_keep_positives_admit_no_new_negative_and_are_not_longer(
    seed: int,
) -> None:
    X, y, w = _random_problem(seed)
    lp = -np.arange(12, dtype=np.float64)
    rules = propose_particles(X, y, w, list(range(12)), cut_depth=0, balance="plain")
    out = compress(rules, X, y, w, lp)
    assert len(out) == len(rules)
    shorter = 0
    for old, new in zip(rules, out, strict=True):
        before, after = old.evaluate(X), new.evaluate(X)
        assert not (before & y & ~after).any(), "a covered positive was lost"
        assert not (after & ~y & ~before).any(), "a new negative was admitted"
        assert new.num_literals <= old.num_literals
        shorter += new.num_literals < old.num_literals
        # Hence neither likelihood falls (the state one with beta = 1).
        ll = log_likelihood([old, new], X, y, w, 1e-4, 1e-2)
        assert ll[1] >= ll[0] - 1e-9
        groups = np.arange(len(y)) // 10
        sl = state_log_likelihood([old, new], X, y, w, groups, 1e-6, 1.0)
        assert sl[1] >= sl[0] - 1e-9
    assert shorter > 0, "no unpruned tree rule got shorter on noisy data"


def test_induce_clause_by_brute_force_on_small_problems() -> None:
    """The clause holds on every required positive and excludes every disallowed negative; when
    it fails, no conjunction of the allowed literals (true on the positives) could succeed."""
    rng = np.random.default_rng(7)
    for _ in range(40):
        X = rng.random((25, 5)) < 0.5
        y = rng.random(25) < 0.3
        rows = _Rows.of(X, y, np.ones(25), np.zeros(5))
        pos = y & (rng.random(25) < 0.6)
        allowed = ~y & (rng.random(25) < 0.2)
        clause = induce_clause(rows, pos, allowed, max_len=5)
        if clause is None:
            # The most specific conjunction true on all positives must still admit a negative.
            XP = X[pos]
            lits = [(j, True) for j in range(5) if XP.all(axis=0)[j]] + [
                (j, False) for j in range(5) if not XP.any(axis=0)[j]
            ]
            full = rows.clause_mask(tuple(lits))
            assert (full & ~y & ~allowed).any()
            continue
        mask = rows.clause_mask(clause)
        assert mask[pos].all()
        assert not (mask & ~y & ~allowed).any()


def test_equally_good_literals_go_to_the_better_prior() -> None:
    """Feature 1 is the clicked token, feature 0 a position that coincides with it on the
    demonstrations: the re-induced clause names the token, which has the better prior."""
    X = np.array([[1, 1, 0], [1, 1, 1], [0, 0, 1], [0, 0, 0], [0, 0, 1]], dtype=bool)
    y = np.array([True, True, False, False, False])
    lp = np.array([-5.0, -1.0, -1.0])
    tree_rule = DNF((((0, True), (2, False)), ((0, True), (2, True))))
    (got,) = compress([tree_rule], X, y, np.ones(5), lp)
    assert got == DNF((((1, True),),))
    (worse,) = compress([tree_rule], X, y, np.ones(5), np.array([-1.0, -5.0, -1.0]))
    assert worse == DNF((((0, True),),))


def test_merge_joins_clauses_into_one_that_admits_only_what_they_admitted() -> None:
    """Each clause admits one negative the other does not; alone each needs two literals, and
    together one literal covers both positives and only those two negatives."""
    X = np.array([[1, 1, 0, 1], [1, 0, 1, 1], [1, 1, 1, 0], [1, 0, 0, 0], [0, 1, 1, 1]], dtype=bool)
    y = np.array([True, True, False, False, False])
    a, b = ((0, True), (1, True)), ((0, True), (2, True))
    rule = DNF((a, b))  # admits rows 0-2
    lp = np.array([-1.0, -1.0, -1.0, -2.0])
    assert compress([rule], X, y, np.ones(5), lp, merge=False)[0].num_literals == 4
    (got,) = compress([rule], X, y, np.ones(5), lp)
    assert got.num_clauses == 1 and got.num_literals < 4
    after = got.evaluate(X)
    assert after[:2].all() and not (after & ~y & ~rule.evaluate(X)).any()


def test_clauses_covering_no_positive_or_covered_positives_are_dropped() -> None:
    X = np.array([[1, 0], [0, 1], [1, 1], [0, 0]], dtype=bool)
    y = np.array([True, False, True, False])
    rule = DNF((((0, True),), ((0, True), (1, True)), ((1, True), (0, False))))
    (got,) = compress([rule], X, y, np.ones(4), np.zeros(2))
    assert got == DNF((((0, True),),))


def test_split_names_each_move_by_its_own_token() -> None:
    """A tree clause presses two different cells through one position anchor (feature 2: "the
    cell left of the right arrow", which is the left arrow in one layout and the up arrow in
    another); splitting by the clicked token (features 0 and 1, better priors) gives a clause
    per move: more literals, but a cheaper prior."""
    # columns: click = left arrow, click = up arrow, the anchor, the rabbit is cornered
    X = np.array([[1, 0, 1, 1], [0, 1, 1, 1], [1, 0, 1, 0], [0, 1, 1, 0], [0, 0, 0, 1]], dtype=bool)
    y = np.array([True, True, False, False, False])
    lp = np.array([-1.0, -1.0, -8.0, -1.0])
    tree_rule = DNF((((2, True), (3, True)),))
    (kept,) = compress([tree_rule], X, y, np.ones(5), lp)
    assert kept == tree_rule  # without splits no clause is cheaper
    (got,) = compress([tree_rule], X, y, np.ones(5), lp, split=2)
    assert got == DNF((((0, True), (3, True)), ((1, True), (3, True))))
    assert np.array_equal(got.evaluate(X), tree_rule.evaluate(X))


def test_compress_checks_its_inputs() -> None:
    X = np.zeros((3, 2), dtype=bool)
    with pytest.raises(ValueError, match="one log-prior per feature"):
        compress([DNF(((),))], X, np.zeros(3, bool), np.ones(3), np.zeros(3))
    with pytest.raises(ValueError, match="shape"):
        compress([DNF(((),))], X, np.zeros(2, bool), np.ones(3), np.zeros(2))


def test_learner_adds_compressed_rules_and_records_the_setting() -> None:
    X, y, w = _random_problem(3)
    lp = -np.linspace(1.0, 3.0, 12)
    plain = PolicyLearner(cut_depth=0, balance="plain")
    base, n_base = plain.infer(X, y, w, lp)
    learner = PolicyLearner(cut_depth=0, balance="plain", compress=5, compress_split=3)
    post, n = learner.infer(X, y, w, lp)
    assert n > n_base  # shorter rules joined the candidates
    # Each re-induced rule fits at least as well and has a higher prior than its source, so
    # the best posterior cannot fall (the MAP may be another particle's re-induced form).
    assert post.log_posteriors[0] > base.log_posteriors[0]
    assert learner.settings()["compress"] == 5
    assert learner.settings()["compress_split"] == 3


def test_parts_are_kept_and_never_merged() -> None:
    """Two moves with the same state condition: merged, one anchor literal covers both; with
    the click-token columns kept apart each clause keeps naming what it clicks."""
    # columns: click = up, click = down, the anchor (holds on both arrows), state
    X = np.array([[1, 0, 1, 1], [0, 1, 1, 1], [1, 0, 1, 0], [0, 1, 1, 0], [0, 0, 0, 1]], dtype=bool)
    y = np.array([True, True, False, False, False])
    rule = DNF((((0, True), (3, True)), ((1, True), (3, True))))
    lp = np.array([-1.0, -1.0, -1.0, -1.0])
    (merged,) = compress([rule], X, y, np.ones(5), lp)
    assert merged == DNF((((2, True), (3, True)),))
    (kept,) = compress([rule], X, y, np.ones(5), lp, keep=[0, 1])
    assert kept == rule


def test_partitioned_rule_grows_one_part_per_clicked_token() -> None:
    from twolip.policy.trees import partitioned_rule

    rng = np.random.default_rng(3)
    n = 400
    token = rng.integers(0, 3, n)
    X = np.zeros((n, 7), dtype=bool)
    X[np.arange(n), token] = True  # columns 0-2: the clicked token, exactly one per row
    X[:, 3:] = rng.random((n, 4)) < 0.5
    y = ((token == 0) & X[:, 3]) | ((token == 1) & ~X[:, 4])
    picked: list[int] = []

    def pick(rules: list[DNF], rows: np.ndarray) -> DNF:
        picked.append(int(rows.sum()))
        scores = log_likelihood(rules, X[rows], y[rows], np.ones(int(rows.sum())), 1e-3, 1e-2)
        return rules[int(np.argmax(scores))]

    got = partitioned_rule(X, y, np.ones(n), list(range(7)), [0, 1, 2], pick, cut_depth=0)
    assert got is not None
    assert got == DNF((((0, True), (3, True)), ((1, True), (4, False))))
    assert sorted(picked) == sorted([int((token == 0).sum()), int((token == 1).sum())])
    assert partitioned_rule(X, np.zeros(n, bool), np.ones(n), list(range(7)), [0], pick) is None


def test_click_token_columns_finds_the_what_is_clicked_programs() -> None:
    from types import SimpleNamespace

    from twolip.features.library import click_token_columns

    lib = [
        SimpleNamespace(kind="dsl", source="at_action_cell(cell_is_value('wall'))"),
        SimpleNamespace(kind="dsl", source="at_action_cell(shifted((0, 1), cell_is_value('x')))"),
        SimpleNamespace(kind="source", source="at_action_cell(cell_is_value('x'))"),
        SimpleNamespace(kind="dsl", source=" at_action_cell(cell_is_value('empty')) "),
        SimpleNamespace(kind="dsl", source="at_action_cell(cell_is_value('wall'))"),  # a copy
    ]
    tokens = ["wall", "x", "empty"]
    assert click_token_columns(lib, tokens) == [0, 3]  # type: ignore[arg-type]


def test_learner_offers_the_token_grown_rule_when_asked() -> None:
    rng = np.random.default_rng(5)
    n = 300
    token = rng.integers(0, 2, n)
    X = np.zeros((n, 6), dtype=bool)
    X[np.arange(n), token] = True
    X[:, 2:] = rng.random((n, 4)) < 0.5
    y = ((token == 0) & X[:, 2]) | ((token == 1) & X[:, 3] & X[:, 4])
    lp = -np.linspace(1.0, 2.0, 6)
    base = PolicyLearner(cut_depth=0, balance="plain")
    _, n_plain = base.infer(X, y, np.ones(n), lp, partitions=[0, 1])  # off: partitions unused
    learner = PolicyLearner(cut_depth=0, balance="plain", token_trees=True)
    post, n_tok = learner.infer(X, y, np.ones(n), lp, partitions=[0, 1])
    assert n_tok >= n_plain
    assert learner.settings()["token_trees"] is True
    best = post.map_particle()
    assert np.array_equal(best.evaluate(X), y), "the exact rule is found"
