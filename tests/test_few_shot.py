"""The few-shot learner settings: when they apply, what they record, and the backup posterior."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from twolip.data import DatasetSettings, collect_demonstrations
from twolip.errors import InvalidSettingsError, ModelFileError
from twolip.evaluation import evaluate
from twolip.games import get_game
from twolip.induction.strategies import DEFAULT_STRATEGIES, MANY_DEMO_STRATEGIES, STRATEGIES
from twolip.learner import FEW_SHOT, PolicyLearner
from twolip.pipeline import LearnSettings, for_demonstrations, guided_strategies, learn_policy
from twolip.policy.dnf import DNF, FALSE, TRUE
from twolip.policy.learned import LearnedPolicy
from twolip.policy.mixture import MixturePolicy, with_backoff
from twolip.policy.trees import propose_particles, stepped_prefix_sizes


def test_few_shot_fields_apply_up_to_the_threshold_only() -> None:
    settings = LearnSettings()
    few = for_demonstrations(settings, settings.few_shot_max_demos)
    assert {k: getattr(few.learner, k) for k in FEW_SHOT} == FEW_SHOT
    many = for_demonstrations(settings, settings.few_shot_max_demos + 1)
    assert many.learner is settings.learner
    for n in (1, 2, 5):
        assert for_demonstrations(settings, n).guided_strategies == DEFAULT_STRATEGIES
    for n in (6, 10):  # the default first, the held-out demonstrations choosing
        assert for_demonstrations(settings, n).guided_strategies == MANY_DEMO_STRATEGIES
        assert MANY_DEMO_STRATEGIES[0] == DEFAULT_STRATEGIES[0]
    never = LearnSettings(
        few_shot_max_demos=0, guided_symmetries=False, guided_strategies=DEFAULT_STRATEGIES
    )
    assert for_demonstrations(never, 1) is never
    assert settings.learner.likelihood == "example"  # the settings object itself is untouched
    assert settings.guided_strategies is None


def test_the_default_strategy_starts_where_it_says_with_every_family() -> None:
    assert [STRATEGIES[n].initial for n in DEFAULT_STRATEGIES] == [1000]
    every = ("rays", "rotations", "symmetries", "patterns", "counts", "nearest", "lines")
    for n in (1, 3, 10):
        found = guided_strategies(for_demonstrations(LearnSettings(), n))[:1]
        assert [p.initial_programs for _, p in found] == [1000]  # type: ignore[attr-defined]
        assert [p.families for _, p in found] == [every]  # type: ignore[attr-defined]


def test_the_oracle_skips_re_induction_above_the_few_shot_count_only() -> None:
    oracle = LearnSettings(proposer="dsl")
    assert for_demonstrations(oracle, 10).learner.compress == 0
    assert for_demonstrations(oracle, 3).learner.compress == FEW_SHOT["compress"]
    assert for_demonstrations(LearnSettings(), 10).learner.compress == 1, "guided keeps it"
    own = LearnSettings(proposer="dsl", oracle_compress=None)
    assert for_demonstrations(own, 10).learner is own.learner
    recorded = learn_policy(
        "TwoPileNim", list(range(6)), LearnSettings(proposer="dsl", programs=31)
    )
    assert recorded.policy.settings["compress"] == 0
    assert recorded.policy.settings["learning"]["oracle_compress"] == 0
    for bad in (-1, 1.5, True):
        with pytest.raises(InvalidSettingsError, match="oracle_compress"):
            LearnSettings(oracle_compress=bad)  # type: ignore[arg-type]


def test_the_guided_proposer_learns_from_the_declared_symmetries_too() -> None:
    guided = LearnSettings()
    for n in (1, 5, 6, 10):
        assert for_demonstrations(guided, n).dataset.symmetries, n
    assert not for_demonstrations(LearnSettings(proposer="dsl"), 3).dataset.symmetries, "LPP's"
    assert not for_demonstrations(LearnSettings(guided_symmetries=False), 3).dataset.symmetries
    assert guided.dataset.symmetries is False, "the settings object itself is untouched"
    result = learn_policy("TwoPileNim", [0, 1], guided)
    assert result.policy.settings["symmetries"] is True
    assert result.policy.settings["learning"]["guided_symmetries"] is True
    steps = sum(len(d.actions) for d in result.demos)
    assert result.policy.stats["states"] == 2 * steps, "every demonstrated state twice"


def test_a_game_that_declares_no_mirror_is_learned_without_mirror_images(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    game = get_game("TwoPileNim")
    monkeypatch.setattr(type(game), "symmetries", ())
    result = learn_policy("TwoPileNim", [0, 1], LearnSettings())
    assert result.policy.settings.get("mirror", False) is False
    assert result.policy.stats["states"] == sum(len(d.actions) for d in result.demos)
    with pytest.raises(InvalidSettingsError, match="declares none; learn without mirror=True"):
        DatasetSettings(mirror=True).build(game, result.demos, seed=0)


def test_named_strategies_are_kept_at_any_number_of_demonstrations() -> None:
    named = LearnSettings(guided_strategies=("split", "screen-map"))
    for n in (1, 5, 10):
        assert for_demonstrations(named, n).guided_strategies == ("split", "screen-map")


def test_a_few_shot_model_records_the_settings_it_was_learned_with() -> None:
    result = learn_policy("TwoPileNim", [0, 1], LearnSettings())
    recorded = result.policy.settings
    assert {k: recorded[k] for k in FEW_SHOT} == FEW_SHOT
    assert recorded["learning"]["few_shot_max_demos"] == 5
    assert recorded["learning"]["guided_strategies"] == list(DEFAULT_STRATEGIES)
    assert [t["strategy"] for t in result.policy.stats["strategies"]] == list(DEFAULT_STRATEGIES)


def test_backoff_keeps_the_main_posterior_in_charge() -> None:
    main, backup = [DNF((((0, True),),)), FALSE], [TRUE, FALSE]
    rules, w = with_backoff(main, np.array([0.7, 0.3]), backup, np.array([0.9, 0.1]), 1e-6)
    assert rules == [main[0], FALSE, TRUE]
    np.testing.assert_allclose(w, [0.7 * (1 - 1e-6), 0.3 * (1 - 1e-6) + 0.1e-6, 0.9e-6])
    assert w.sum() == pytest.approx(1.0)


def test_backoff_acts_only_where_the_main_posterior_abstains() -> None:
    main, backup = [DNF((((0, True),),))], [DNF((((1, True),),))]  # f0 / f1
    rules, w = with_backoff(main, np.array([1.0]), backup, np.array([1.0]), 1e-6)
    policy = MixturePolicy(rules, w, act="normalized")
    rng = np.random.default_rng(0)
    F = np.zeros((2, 1, 3), dtype=bool)
    F[0, 0, 0] = True  # the main rule admits cell 0
    F[1, 0, 2] = True  # the backup prefers cell 2
    assert policy.act(F, rng) == (0, 0)
    F[0] = False  # now the main rule admits nothing: the backup decides
    assert policy.act(F, rng) == (0, 2)


@pytest.mark.parametrize("task", ["StopTheFall", "Chase"])
def test_the_backup_sharing_the_main_trees_is_the_backup_learned_apart(task: str) -> None:
    """At the class defaults the backup reuses the main posterior's tree candidates; the
    mixture is exactly the one of two separate ``infer`` calls (the backup without the token
    rule), rules and weights alike."""
    from dataclasses import replace

    from twolip.data import build_dataset
    from twolip.features.featurize import featurize
    from twolip.induction.oracle import oracle_library

    game = get_game(task)
    demos = collect_demonstrations(game, [0, 1, 2])
    data = build_dataset(game, demos)
    f = featurize(game, data, oracle_library(game, 300), workers=1)
    priors = np.array([x.log_prior for x in f.library])
    learner = PolicyLearner()
    parts = learner.partitions(f.library, game.tokens)
    assert parts, "the token rule is part of what is checked"
    rules, weights, n = learner.acting_rules(
        f.X, data.y, data.w, priors, groups=data.state_of, partitions=parts
    )
    main, n_main = learner.infer(
        f.X, data.y, data.w, priors, groups=data.state_of, partitions=parts
    )
    apart = replace(learner, balance="balanced", cut_depth=8, backoff=0.0)
    backup, _ = apart.infer(f.X, data.y, data.w, priors, groups=data.state_of)
    want, want_w = with_backoff(
        main.particles, np.asarray(main.weights), backup.particles, backup.weights, 1e-6
    )
    assert n == n_main
    assert rules == want
    np.testing.assert_array_equal(weights, want_w)


def test_a_learned_backoff_policy_does_not_abstain_on_its_demonstrations() -> None:
    game = get_game("TwoPileNim")
    demos = collect_demonstrations(game, [0, 1])
    settings = LearnSettings(few_shot_max_demos=0)
    settings.learner = PolicyLearner(backoff=1e-6)
    policy = learn_policy("TwoPileNim", [0, 1], settings).policy
    states = [s for d in demos for s in d.states]
    report = evaluate(
        game, policy.act, states, list(range(len(states))), split="x", abstains=policy.abstains
    )
    assert sum(e.abstained for e in report.episodes) == 0


def test_stepped_prefixes_are_the_reference_schedule_plus_the_whole_library() -> None:
    assert stepped_prefix_sizes(25, 10) == [1, 11, 21, 25]
    assert stepped_prefix_sizes(21, 10) == [1, 11, 21]
    assert stepped_prefix_sizes(0, 10) == []
    with pytest.raises(ValueError, match="prefix step"):
        stepped_prefix_sizes(5, 0)


def test_tree_weightings_propose_the_union_for_both() -> None:
    rng = np.random.default_rng(0)
    X = rng.random((300, 6)) < 0.3
    y = (X[:, 0] & X[:, 1]) | (X[:, 2] & (rng.random(300) < 0.5))
    w = np.ones(len(y))
    order = list(range(6))
    bal = set(propose_particles(X, y, w, order, balance="balanced"))
    plain = set(propose_particles(X, y, w, order, balance="plain"))
    both = set(propose_particles(X, y, w, order, balance="both"))
    assert both == bal | plain
    assert bal != plain
    with pytest.raises(ValueError, match="balance must be one of"):
        propose_particles(X, y, w, order, balance="weighted")


def test_a_model_names_how_it_acts_and_a_bad_mode_is_refused_on_load(tmp_path: Path) -> None:
    policy = learn_policy("TwoPileNim", [0, 1], LearnSettings()).policy
    path = tmp_path / "m.json"
    policy.save(path)
    again = LearnedPolicy.load(path)
    assert again.settings["act"] == "normalized"
    data = json.loads(path.read_text())
    data["settings"]["act"] = "xyz"
    path.write_text(json.dumps(data))
    with pytest.raises(ModelFileError, match=r"settings\.act"):
        LearnedPolicy.load(path)


def test_guided_proposers_come_from_resolved_settings_only() -> None:
    few = guided_strategies(for_demonstrations(LearnSettings(), 3))
    assert [name for name, _ in few] == list(DEFAULT_STRATEGIES)
    with pytest.raises(ValueError, match="for_demonstrations"):
        guided_strategies(LearnSettings())
