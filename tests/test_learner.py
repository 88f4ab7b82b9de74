"""End to end: demonstrations + the oracle DSL -> a posterior policy that acts, saves and loads."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from tests.conftest import fit_library
from twolip.data import build_dataset, collect_demonstrations
from twolip.errors import InvalidSettingsError, ModelFileError
from twolip.evaluation import evaluate
from twolip.features.dsl.parser import parse_program
from twolip.features.featurize import featurize
from twolip.games import get_game
from twolip.induction.oracle import oracle_library
from twolip.learner import PolicyLearner
from twolip.policy.learned import LearnedPolicy


@pytest.fixture(scope="module")
def stf_policy() -> LearnedPolicy:
    game = get_game("StopTheFall")
    demos = collect_demonstrations(game, [0, 1, 2])
    learner = fit_library(PolicyLearner(seed=3), game, demos, oracle_library(game, 2000))
    assert learner.policy_ is not None
    return learner.policy_


def test_policy_reproduces_its_demonstrations(stf_policy: LearnedPolicy) -> None:
    game = get_game("StopTheFall")
    canonical = game.canonical_codes()
    report = evaluate(
        game, stf_policy.act, [canonical[i] for i in (0, 1, 2)], [0, 1, 2], split="train"
    )
    assert report.success == 3
    assert abs(stf_policy.weights.sum() - 1) < 1e-9
    # the posterior's K = 25 rules, and as many of the backup posterior's (with the default
    # backoff), which together carry only that tiny share of the weight
    assert len(stf_policy.particles) <= 2 * 25
    assert np.sort(stf_policy.weights)[::-1][:25].sum() >= 1 - 1e-6 - 1e-12
    assert stf_policy.stats["features_kept"] <= 2000
    assert stf_policy.stats["r_star"] == 0.0


def test_learning_is_deterministic() -> None:
    game = get_game("TwoPileNim")
    demos = collect_demonstrations(game, [0, 1])
    a = fit_library(PolicyLearner(seed=1), game, demos, oracle_library(game, 100)).policy_
    b = fit_library(PolicyLearner(seed=1), game, demos, oracle_library(game, 100)).policy_
    assert a is not None and b is not None
    assert a.particles == b.particles
    assert np.array_equal(a.weights, b.weights)


def test_save_load_round_trip(stf_policy: LearnedPolicy, tmp_path: Path) -> None:
    path = tmp_path / "policy.json"
    stf_policy.save(path)
    back = LearnedPolicy.load(path)
    assert back.particles == stf_policy.particles
    assert np.allclose(back.weights, stf_policy.weights)
    assert str(back) == str(stf_policy)
    assert [f.source for f in back.library] == [f.source for f in stf_policy.library]
    text = path.read_text()
    for key in (
        "task",
        "features",
        "particles",
        "weights",
        "demonstrations",
        "seed",
        "settings",
        "versions",
    ):
        assert f'"{key}"' in text
    game = get_game("StopTheFall")
    codes = game.canonical_codes()[12]
    assert np.array_equal(back.scores(codes), stf_policy.scores(codes))


def test_explain_shows_rule_and_programs(stf_policy: LearnedPolicy) -> None:
    text = stf_policy.explain(top=3)
    assert text.splitlines()[1] == f"MAP rule: {stf_policy}"
    for i in stf_policy.map_particle.features:
        assert stf_policy.library[i].source in text


def test_map_policy_scores_are_zero_one(stf_policy: LearnedPolicy) -> None:
    game = get_game("StopTheFall")
    s = stf_policy.with_map().scores(game.canonical_codes()[0])
    assert set(np.unique(s)) <= {0.0, 1.0}


@pytest.mark.parametrize(
    ("content", "match"),
    [
        ("{", "not JSON"),
        ('{"format": "x"}', "not a twolip policy"),
        ('{"format": "twolip-policy", "task": "StopTheFall"}', "format_version"),
    ],
)
def test_bad_model_files(tmp_path: Path, content: str, match: str) -> None:
    path = tmp_path / "m.json"
    path.write_text(content)
    with pytest.raises(ModelFileError, match=match):
        LearnedPolicy.load(path)


def test_a_policy_acting_by_its_map_loads_back_acting_by_its_map(
    stf_policy: LearnedPolicy, tmp_path: Path
) -> None:
    path = tmp_path / "map.json"
    stf_policy.with_map().save(path)
    back = LearnedPolicy.load(path)
    assert back.use_map
    codes = get_game("StopTheFall").canonical_codes()[12]
    assert np.array_equal(back.scores(codes), stf_policy.with_map().scores(codes))
    stf_policy.save(path)  # the whole mixture: no use_map key, as in files made before it
    assert '"use_map"' not in path.read_text() and not LearnedPolicy.load(path).use_map


def test_explain_never_counts_particles_from_the_end(stf_policy: LearnedPolicy) -> None:
    assert "top 0 of" in stf_policy.explain(top=-1)


@pytest.fixture(scope="module")
def nim_inputs() -> tuple[Any, ...]:
    game = get_game("TwoPileNim")
    demos = collect_demonstrations(game, [0, 1])
    data = build_dataset(game, demos)
    return game, demos, data, featurize(game, data, oracle_library(game, 100))


def test_fit_refuses_a_dataset_and_featurization_that_do_not_belong_together(
    nim_inputs: tuple[Any, ...],
) -> None:
    game, demos, data, featurized = nim_inputs
    with pytest.raises(InvalidSettingsError, match=r"272 rows but the dataset has \(271,\) labels"):
        PolicyLearner().fit(game, demos, replace(data, y=data.y[:-1]), featurized)
    w = data.w.copy()
    w[3] = np.nan
    with pytest.raises(InvalidSettingsError, match="1 not finite and 0 negative of 272"):
        PolicyLearner().fit(game, demos, replace(data, w=w), featurized)
    with pytest.raises(InvalidSettingsError, match="not a ReachForTheStar state"):
        PolicyLearner().fit(get_game("ReachForTheStar"), demos, data, featurized)


def test_a_prefix_size_below_every_useful_column_still_learns(
    nim_inputs: tuple[Any, ...],
) -> None:
    game, demos, data, featurized = nim_inputs
    policy = PolicyLearner(prefix_sizes=(1,)).fit(game, demos, data, featurized).policy_
    assert policy is not None and policy.particles


def test_a_demonstration_without_states_is_no_reason_to_refuse_the_others(
    nim_inputs: tuple[Any, ...],
) -> None:
    from twolip.data import Demonstration

    game, demos, data, featurized = nim_inputs
    empty = Demonstration(instance_id=5, states=[], actions=[], success=False)
    assert PolicyLearner().fit(game, [*demos, empty], data, featurized).policy_ is not None


def _one_feature_model(stf_policy: LearnedPolicy, feature: dict[str, Any]) -> dict[str, Any]:
    """A model file of ``stf_policy``'s task whose one rule is ``feature``."""
    return {
        **stf_policy.to_json(),
        "features": [feature],
        "particles": [[[[0, True]]]],
        "weights": [1.0],
    }


def test_a_source_feature_the_static_check_refuses_is_refused_on_load(
    stf_policy: LearnedPolicy,
) -> None:
    """Else it would read False on every state, its rule never acting, without a warning."""
    evil = {"id": "s1", "name": "always", "kind": "source", "log_prior": -1.0}
    evil["source"] = "def f(s, a):\n    import os\n    return True\n"
    with pytest.raises(ModelFileError, match=r"features\[0\]\.source.*'s1'.*import"):
        LearnedPolicy.from_json(_one_feature_model(stf_policy, evil))
    fine = {**evil, "source": "def f(s, a):\n    return True\n"}
    assert LearnedPolicy.from_json(_one_feature_model(stf_policy, fine)).library[0].id == "s1"


def test_a_program_without_a_kind_is_checked_on_load_as_the_library_reads_it(
    stf_policy: LearnedPolicy,
) -> None:
    program = {"id": "x", "name": "x", "source": "at_action_cell(cell_is_value('dragon'))"}
    with pytest.raises(ModelFileError, match=r"features\[0\]\.source: expected a DSL program"):
        LearnedPolicy.from_json(_one_feature_model(stf_policy, program))


def test_a_null_program_prior_is_filled_on_load_and_explained(stf_policy: LearnedPolicy) -> None:
    text = "at_action_cell(cell_is_value('empty'))"
    program = {"id": "x", "name": text, "kind": "dsl", "source": text, "log_prior": None}
    policy = LearnedPolicy.from_json(_one_feature_model(stf_policy, program))
    prior = parse_program(text, get_game("StopTheFall").tokens).log_prior
    assert policy.library[0].log_prior == prior
    assert f"log prior {prior:.2f}" in policy.explain()
