"""The LPP baseline: its settings reach the learner at every number of demonstrations, its
rules are consistent with the demonstrations, and it acts by the first best cell."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from twolip.baselines.lpp import LPP_LEARNER, lpp_programs, lpp_settings
from twolip.errors import InvalidSettingsError, ModelFileError
from twolip.games import get_game
from twolip.learner import PolicyLearner
from twolip.pipeline import learn_policy
from twolip.policy.learned import LearnedPolicy


@pytest.fixture(scope="module")
def nim_lpp() -> LearnedPolicy:
    return learn_policy("TwoPileNim", [0, 1], lpp_settings(0, 31, workers=1)).policy


def test_the_anchor_budgets() -> None:
    assert (lpp_programs("TwoPileNim"), lpp_programs("Chase")) == (31, 1000)
    assert lpp_programs("CheckmateTactic") == lpp_programs("StopTheFall") == 2000


def test_its_learner_fields_are_used_even_with_few_demonstrations(nim_lpp: LearnedPolicy) -> None:
    """Two demonstrations are few-shot for the library's defaults; the baseline keeps its own."""
    got = nim_lpp.settings
    for name, value in LPP_LEARNER.items():
        want = list(value) if isinstance(value, tuple) else value
        if name == "tree_learner":  # scikit-learn's trees, which a model records by omission
            assert value == "sklearn" and name not in got
            continue
        assert got[name] == want, name
    assert got["dataset"]["equivalent"] == "negative"
    assert got["learning"]["proposer"] == "dsl" and got["learning"]["programs"] == 31


def test_its_rules_allow_every_expert_click_of_the_demonstrations(nim_lpp: LearnedPolicy) -> None:
    """LPP keeps only rules consistent with every demonstration (its likelihood is -inf
    otherwise: here practically, with weight 0); TwoPileNim's 31 programs hold such rules, so
    every particle with weight allows the expert's click in every demonstrated state."""
    game = get_game("TwoPileNim")
    singles = [
        LearnedPolicy(
            task="TwoPileNim",
            library=nim_lpp.library,
            particles=[p],
            weights=np.ones(1),
            demonstrations=[],
            seed=0,
        )
        for p, w in zip(nim_lpp.particles, nim_lpp.weights, strict=True)
        if w > 0
    ]
    assert singles
    for i in (0, 1):
        codes = game.canonical_codes()[i]
        done = False
        steps = 0
        while not done and steps < 50:
            r, c = game.expert_codes(codes)
            for k, single in enumerate(singles):
                assert single.scores(codes)[r, c] == 1.0, (i, steps, k)
            codes, _, done = game.step_codes(codes, (r, c))
            steps += 1


def test_it_clicks_the_first_best_cell_and_top_left_where_nothing_is_allowed(
    nim_lpp: LearnedPolicy,
) -> None:
    game = get_game("TwoPileNim")
    rng = np.random.default_rng(0)
    for codes in game.canonical_codes()[10:15]:
        s = nim_lpp.scores(codes)
        first = divmod(int(np.argmax(s)), s.shape[1])
        assert nim_lpp.act(codes, rng) == first
    empty = np.zeros_like(nim_lpp.scores(game.canonical_codes()[12]))
    assert nim_lpp._ready()[1].choose(empty, rng) == (0, 0)


def test_the_tie_mode_survives_saving_and_loading(nim_lpp: LearnedPolicy, tmp_path: Path) -> None:
    path = tmp_path / "lpp.json"
    nim_lpp.save(path)
    back = LearnedPolicy.load(path)
    assert back.settings["ties"] == "first"
    game = get_game("TwoPileNim")
    for codes in game.canonical_codes()[10:20]:
        assert back.act(codes, np.random.default_rng(3)) == nim_lpp.act(
            codes, np.random.default_rng(4)
        )
    back.close()
    text = path.read_text().replace('"ties": "first"', '"ties": "sideways"')
    path.write_text(text)
    with pytest.raises(ModelFileError, match=r"settings\.ties"):
        LearnedPolicy.load(path)


def test_random_ties_are_left_out_of_the_settings_and_unknown_ones_refused() -> None:
    assert "ties" not in PolicyLearner().settings()
    assert PolicyLearner(ties="first").settings()["ties"] == "first"
    X = np.array([[1, 0], [0, 1]], dtype=bool)
    with pytest.raises(InvalidSettingsError, match="ties must be one of random, first"):
        PolicyLearner(ties="last").infer(X, np.array([True, False]), np.ones(2), np.zeros(2))


ANCHOR = Path(__file__).resolve().parents[3] / "shared" / "anchors" / "lpp_fewshot.md"


@pytest.mark.skipif(
    not ANCHOR.exists(), reason="the LPP anchor (../shared/anchors) is not beside this checkout"
)
def test_the_anchor_file_is_read_whole_and_its_draws_are_the_protocols() -> None:
    from twolip.baselines.lpp import read_anchor
    from twolip.data import choose_demonstrations

    draws = read_anchor(ANCHOR)
    assert len(draws) == 60
    assert {(d.task, d.num_demos) for d in draws} == {
        (t, n) for t in ("TwoPileNim", "CheckmateTactic", "StopTheFall", "Chase") for n in (2, 3, 5)
    }
    for d in draws:
        assert list(d.demonstrations) == choose_demonstrations(d.num_demos, d.seed)
        assert d.programs == lpp_programs(d.task)
        assert 0 <= d.successes <= 10 and d.learn_seconds >= 0


@pytest.mark.parametrize(
    ("text", "match"),
    [
        (None, "cannot read the LPP anchor"),
        ("| a | b |\nno rows here\n", "found none"),
        (b"\xff\xfe| x |", "cannot read the LPP anchor .*expected a UTF-8 Markdown table"),
    ],
)
def test_a_missing_or_empty_anchor_file_is_a_clear_error(
    tmp_path: Path, text: str | bytes | None, match: str
) -> None:
    from twolip.baselines.lpp import read_anchor
    from twolip.errors import TwolipError

    path = tmp_path / "anchor.md"
    if isinstance(text, bytes):  # not UTF-8
        path.write_bytes(text)
    elif text is not None:
        path.write_text(text)
    with pytest.raises(TwolipError, match=match):
        read_anchor(path)


def test_consistent_rules_keep_exactly_the_rules_allowing_every_positive() -> None:
    from twolip.policy.dnf import DNF, FALSE
    from twolip.policy.posterior import consistent_rules

    positives = np.array([[1, 0, 1], [1, 1, 0]], dtype=bool)
    a = DNF((((0, True),),))  # allows both
    b = DNF((((1, True),),))  # misses the first
    c = DNF((((2, True),), ((1, True),)))  # allows both
    rules, w = consistent_rules([a, b, c], np.array([0.5, 0.3, 0.2]), positives)
    assert rules == [a, c]
    np.testing.assert_allclose(w, [0.5 / 0.7, 0.2 / 0.7])
    for rule in rules:  # brute force: every positive row allowed
        assert all(rule.evaluate(positives[i : i + 1])[0] for i in range(len(positives)))
    assert consistent_rules([b], np.ones(1), positives) == ([FALSE], np.ones(1))


def test_with_no_consistent_rule_it_has_no_policy_as_lpp() -> None:
    """ReachForTheStar from demonstrations 0-4: the LPP anchor's issue notes LPP finds no rule
    consistent with every demonstration; the baseline then allows no cell anywhere."""
    from twolip.policy.dnf import FALSE

    policy = learn_policy(
        "ReachForTheStar", [0, 1, 2, 3, 4], lpp_settings(0, 2000, workers=1)
    ).policy
    assert policy.particles == [FALSE]
    codes = get_game("ReachForTheStar").canonical_codes()[12]
    assert not policy.scores(codes).any()
    assert policy.act(codes, np.random.default_rng(0)) == (0, 0)
    policy.close()
