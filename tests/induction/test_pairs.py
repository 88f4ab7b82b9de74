"""Pair features: which tests a rule's clauses give, and the refit that may fold a long rule
(the pipeline keeps it only when it is shorter and predicts held-out demonstrations at least as
well, and only where it applies)."""

from __future__ import annotations

import json
import math
from dataclasses import replace
from itertools import pairwise
from typing import Any

import numpy as np
import pytest

from twolip.baselines.lpp import lpp_settings
from twolip.features.dsl.parser import parse_program
from twolip.features.dsl.syntax import AnyMirror, AnyRotation, Both
from twolip.features.library import Feature, dsl_feature
from twolip.games import get_game
from twolip.induction import pairs
from twolip.induction.pairs import pair_features, pair_programs
from twolip.pipeline import LearnSettings, learn_policy
from twolip.policy.dnf import DNF
from twolip.policy.learned import LearnedPolicy

TOKENS = ("empty", "target", "agent", "wall")
CLICK_EMPTY = "at_action_cell(cell_is_value('empty'))"
RIGHT_WALL = "at_cell_with_value('target', shifted((0, 1), cell_is_value('wall')))"
LEFT_EMPTY = "at_cell_with_value('agent', shifted((0, -1), cell_is_value('empty')))"
UP_TARGET = "at_action_cell(shifted((-1, 0), cell_is_value('target')))"
MIRRORED = "any_mirror(at_action_cell(shifted((0, 1), cell_is_value('target'))))"
SOURCE = Feature("f9", "some source feature", "source", "def f(s, a):\n    return True\n")


def _library() -> list[Feature]:
    texts = [CLICK_EMPTY, RIGHT_WALL, LEFT_EMPTY, UP_TARGET, MIRRORED]
    return [*(dsl_feature(t, -1.0, i + 1) for i, t in enumerate(texts)), SOURCE]


def test_each_two_literals_of_a_clause_give_their_mirror_and_rotation_best_prior_first() -> None:
    # click = empty and right(target) = wall and not left(agent) = empty and <mirror> and f9,
    # or not up(click) = target: a one-literal clause, and a negated literal alone, give nothing
    rule = DNF((((0, True), (1, True), (2, False), (4, True), (5, True)), ((3, False),)))
    programs = pair_programs(rule, _library(), TOKENS)
    trees = [p.tree for p in programs]
    right = parse_program(RIGHT_WALL, TOKENS).tree
    left = parse_program(LEFT_EMPTY, TOKENS).tree
    # Only right(target) = wall holds, so it comes first; the click test, the mirror
    # program and the source feature are no base programs.
    want = {
        AnyMirror(Both(right, left, negated=True)),
        AnyRotation(Both(right, left, negated=True)),
    }
    assert set(trees) == want
    assert len(programs) == 2
    priors = [p.log_prior for p in programs]
    assert priors == sorted(priors, reverse=True)
    again = parse_program(programs[0].text, TOKENS)
    assert again.tree == programs[0].tree and math.isclose(again.log_prior, programs[0].log_prior)


def test_two_holding_literals_give_both_orders_once_and_features_number_after_the_library() -> None:
    rule = DNF((((1, True), (3, True)), ((3, True), (1, True), (0, True))))
    library = _library()
    programs = pair_programs(rule, library, TOKENS)
    texts = [p.text for p in programs]
    assert len(texts) == len(set(texts)) == 4  # both(P, Q) and both(Q, P), mirrored and turned
    assert all("not" not in t for t in texts)
    features = pair_features(rule, library, TOKENS)
    assert [f.id for f in features] == ["p6", "p7", "p8", "p9"]  # after p1..p5 (f9 is not a p id)
    assert {f.origin for f in features} == {"pairs"} and [f.source for f in features] == texts
    # ids refused earlier are taken too; ids that only look numbered are not numbers
    taken = ["p40", "f70", "p\u00b2", "p" + "9" * 5000, "p007x"]
    assert [f.id for f in pair_features(rule, library, TOKENS, taken)][:2] == ["p41", "p42"]


PAIRED = ("split", "screen-map", "screen-map-wide")
"""Strategies whose TwoPileNim rules at 10 demonstrations are made of base programs, which the
pair refit pairs (the default's are shorter and use symmetric programs, which it does not)."""


def _settings(**fields: Any) -> LearnSettings:
    return LearnSettings(workers=1, few_shot_max_demos=0, guided_strategies=PAIRED, **fields)


def test_a_rule_above_the_limit_is_refit_with_its_pairs_and_kept_when_shorter() -> None:
    settings = LearnSettings(workers=1, pair_features_above=0, guided_strategies=PAIRED)
    base = learn_policy("TwoPileNim", list(range(10)), replace(settings, pair_features_above=None))
    result = learn_policy("TwoPileNim", list(range(10)), settings)
    got = result.policy
    assert "pairs" not in base.policy.stats
    pairs = got.stats["pairs"]
    assert pairs["literals_before"] == base.policy.map_particle.num_literals
    assert pairs["offered"] >= pairs["added"] >= 1 and pairs["kept"] is True
    assert pairs["literals_after"] == got.map_particle.num_literals < pairs["literals_before"]
    assert pairs["held_out_after"] >= pairs["held_out_before"]
    used = {got.library[j].origin for j in got.map_particle.features}
    assert "pairs" in used  # the shorter rule reads a pair feature
    assert got.settings["learning"]["pair_features_above"] == 0
    added = {f.id for f in got.library if f.origin == "pairs"}
    assert added <= {v.feature_id for v in result.verdicts}  # the report lists them
    assert len({v.feature_id for v in result.verdicts}) == len(result.verdicts)
    back = LearnedPolicy.from_json(json.loads(json.dumps(got.to_json())))
    codes = get_game("TwoPileNim").canonical_codes()[10:]
    for c in codes:
        assert np.array_equal(back.scores(c), got.scores(c))
    for p in (base.policy, got, back):
        p.close()


@pytest.mark.parametrize(
    "fields",
    [
        {"pair_features_above": 10**6},  # a rule within the limit
        {"pair_features_above": 0, "few_shot_max_demos": 5},  # few demonstrations
    ],
)
def test_no_refit_where_the_setting_does_not_apply(fields: dict[str, Any]) -> None:
    settings = LearnSettings(
        workers=1, guided_strategies=PAIRED, **{"few_shot_max_demos": 0, **fields}
    )
    policy = learn_policy("TwoPileNim", [0, 1, 2], settings).policy
    assert "pairs" not in policy.stats
    policy.close()


def test_a_refit_that_is_not_shorter_is_dropped(monkeypatch: pytest.MonkeyPatch) -> None:
    """A feature that survives filtering yet folds nothing: the first fit is the policy, and the
    learner is left as the first fit left it."""
    import twolip.induction.pairs as pairs

    def offer_nothing_useful(rule: DNF, library: Any, *rest: Any) -> list[Feature]:
        return [dsl_feature("at_action_cell(shifted((3, 0), cell_is_value(None)))", -60.0, 999)]

    monkeypatch.setattr(pairs, "pair_features", offer_nothing_useful)
    base = learn_policy("TwoPileNim", [0, 1, 2], _settings(pair_features_above=None)).policy
    settings = _settings(pair_features_above=0)
    got = learn_policy("TwoPileNim", [0, 1, 2], settings).policy
    assert settings.learner.policy_ is got
    assert settings.learner.featurized_ is not None
    assert list(settings.learner.featurized_.library) == list(got.library)  # not the refit's
    info = got.stats["pairs"]
    assert info["added"] == 1 and info["kept"] is False
    assert info["literals_after"] == info["literals_before"] == got.map_particle.num_literals
    (tried,) = info["rounds"]
    assert tried["literals_after"] >= tried["literals_before"]  # the refit ran, no shorter
    assert str(got) == str(base) and list(got.library) == list(base.library)
    assert np.array_equal(got.weights, base.weights)
    for p in (base, got):
        p.close()


def test_a_shorter_refit_that_predicts_held_out_demonstrations_worse_is_dropped(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    import twolip.validation as validation

    real = validation.held_out_accuracy
    first_width: list[int] = []

    def worse_with_more_columns(learner: Any, data: Any, X: Any, *args: Any, **kw: Any) -> Any:
        first_width.append(first_width[0] if first_width else X.shape[1])
        score = real(learner, data, X, *args, **kw)
        return score - 0.5 if X.shape[1] > first_width[0] else score

    monkeypatch.setattr(validation, "held_out_accuracy", worse_with_more_columns)
    settings = LearnSettings(workers=1, pair_features_above=0, guided_strategies=PAIRED)
    got = learn_policy("TwoPileNim", list(range(10)), settings).policy
    base = learn_policy("TwoPileNim", list(range(10)), replace(settings, pair_features_above=None))
    info = got.stats["pairs"]
    (tried,) = info["rounds"]
    assert tried["literals_after"] < tried["literals_before"]  # shorter, yet:
    assert tried["held_out_after"] < tried["held_out_before"] and info["kept"] is False
    # the summary describes the policy kept: the first fit
    assert info["literals_after"] == info["literals_before"] == got.map_particle.num_literals
    assert info["held_out_after"] == info["held_out_before"] == tried["held_out_before"]
    assert str(got) == str(base.policy) and list(got.library) == list(base.policy.library)
    for p in (got, base.policy):
        p.close()


def test_a_library_reused_without_repair_is_not_refit() -> None:
    first = learn_policy("TwoPileNim", list(range(10)), LearnSettings(workers=1)).policy
    settings = LearnSettings(workers=1, repair=False, pair_features_above=0)
    again = learn_policy("TwoPileNim", list(range(10)), settings, library=first.library).policy
    assert "pairs" not in again.stats
    for p in (first, again):
        p.close()


def test_the_lpp_baseline_is_never_refit() -> None:
    """``lpp_settings`` learn at every number of demonstrations with the class learner
    (``few_shot_max_demos=0``): the LPP code's rules stay as its learning leaves them."""
    settings = lpp_settings(0, 50, workers=1)
    assert settings.pair_features_above is None
    policy = learn_policy("TwoPileNim", list(range(10)), settings).policy
    assert "pairs" not in policy.stats
    policy.close()


def test_the_oracle_dsl_is_refit_and_a_kept_rule_above_the_limit_again(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """The oracle DSL's rule is refit as the guided one is; a kept refit still longer than the
    limit is refit on the pairs of its own rule, each round from where the last one left, until
    a refit is not kept, the rule is within the limit or ``PAIR_ROUNDS`` ran."""
    oracle = LearnSettings(workers=1, proposer="dsl", programs=60, pair_features_above=0)
    base = learn_policy("TwoPileNim", list(range(10)), replace(oracle, pair_features_above=None))
    first = base.policy.map_particle.num_literals
    monkeypatch.setattr(pairs, "PAIR_ROUNDS", 1)
    one = learn_policy("TwoPileNim", list(range(10)), oracle)
    info = one.policy.stats["pairs"]
    (only,) = info["rounds"]
    assert only["kept"] is True and only["literals_before"] == first > only["literals_after"]
    assert info["literals_after"] == one.policy.map_particle.num_literals == only["literals_after"]

    monkeypatch.setattr(pairs, "PAIR_ROUNDS", 4)
    many = learn_policy("TwoPileNim", list(range(10)), oracle)
    rounds = many.policy.stats["pairs"]["rounds"]
    assert rounds[0] == only and 2 <= len(rounds) <= 4
    for last, this in pairwise(rounds):
        assert last["kept"] and this["literals_before"] == last["literals_after"]
    summary = many.policy.stats["pairs"]
    assert many.policy.map_particle.num_literals == summary["literals_after"]
    kept = [r for r in rounds if r["kept"]]
    assert summary["held_out_after"] == kept[-1]["held_out_after"]  # the library kept
    assert summary["literals_after"] == kept[-1]["literals_after"]

    stop = replace(oracle, pair_features_above=only["literals_after"])
    within = learn_policy("TwoPileNim", list(range(10)), stop).policy
    assert within.stats["pairs"]["rounds"] == [only]  # within the limit after one refit
    for p in (base.policy, one.policy, many.policy, within):
        p.close()


def test_the_default_refits_the_oracles_long_chase_rule_within_the_limit() -> None:
    """The oracle's Chase rule from demonstrations 0-9 on LPP's 1000 programs (51 literals)
    comes within 20 by one kept refit; its pair features are listed among the verdicts, once
    each, and the kept ones are in the library and the rule."""
    settings = LearnSettings(workers=1, proposer="dsl", programs=1000)
    result = learn_policy("Chase", list(range(10)), settings)
    policy = result.policy
    info = policy.stats["pairs"]
    (first,) = info["rounds"]
    assert first["kept"]
    assert first["literals_before"] > 20 >= first["literals_after"]
    assert info["literals_after"] == policy.map_particle.num_literals == first["literals_after"]
    assert info["held_out_after"] == first["held_out_after"]
    assert info["offered"] == first["offered"] and info["added"] == first["added"]
    ids = [v.feature_id for v in result.verdicts]
    assert len(ids) == len(set(ids)) == info["offered"]  # no id given twice
    kept = {f.id for f in policy.library if f.origin == "pairs"}
    assert kept == {v.feature_id for v in result.verdicts if v.kept} and len(kept) == info["added"]
    assert any(policy.library[j].origin == "pairs" for j in policy.map_particle.features)
    policy.close()


def test_a_second_round_works_on_the_first_refits_library() -> None:
    """Below a stricter limit the refit rule (18 literals) is refit again, from the first
    round's rule; the second's pairs predict no better, so it is dropped and its features are
    not listed, but both rounds are recorded with what they offered."""
    settings = LearnSettings(workers=1, proposer="dsl", programs=1000, pair_features_above=10)
    result = learn_policy("Chase", list(range(10)), settings)
    info = result.policy.stats["pairs"]
    first, second = info["rounds"]
    assert first["kept"] and second["literals_before"] == first["literals_after"] > 10
    assert not second["kept"] and second["offered"] > 0
    assert info["offered"] == first["offered"] + second["offered"]
    ids = [v.feature_id for v in result.verdicts]
    assert len(ids) == len(set(ids)) == first["offered"]
    result.policy.close()


def test_a_rejected_second_round_leaves_the_first_refit(monkeypatch: pytest.MonkeyPatch) -> None:
    """A second refit that predicts held-out demonstrations worse is dropped, and the policy
    is the first refit's (not the fit before it)."""
    import twolip.induction.pairs as pairs

    real = pairs.library_accuracy
    widths: list[int] = []

    def worse_after_the_first_refit(
        learner: Any, data: Any, library: Any, X: Any, *a: Any, **k: Any
    ) -> Any:
        widths.append(X.shape[1])
        score = real(learner, data, library, X, *a, **k)
        return (
            None
            if score is None
            else score - (0.5 if len(widths) > 2 and X.shape[1] > widths[1] else 0.0)
        )

    monkeypatch.setattr(pairs, "library_accuracy", worse_after_the_first_refit)
    settings = LearnSettings(workers=1, proposer="dsl", programs=1000, pair_features_above=10)
    result = learn_policy("Chase", list(range(10)), settings)
    policy = result.policy
    info = policy.stats["pairs"]
    first, second = info["rounds"]
    assert first["kept"] and not second["kept"]
    assert policy.map_particle.num_literals == first["literals_after"] == info["literals_after"]
    assert info["held_out_after"] == first["held_out_after"]
    kept = {f.id for f in policy.library if f.origin == "pairs"}
    assert len(kept) == first["added"]  # the first refit's library, not the second's
    assert len(result.verdicts) == first["offered"]  # the dropped round's are not listed
    policy.close()
