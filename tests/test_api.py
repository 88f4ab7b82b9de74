"""The Python front door: ``twolip.learn``, :class:`twolip.Policy`, ``twolip.make_env`` and the
scikit-learn style estimator."""

from __future__ import annotations

import numpy as np
import pytest
from sklearn.base import clone

import twolip
from twolip.data import choose_demonstrations
from twolip.episodes import expert_episodes, save_episodes
from twolip.errors import InvalidSettingsError, UnknownTaskError
from twolip.games import get_game
from twolip.pipeline import LearnSettings

TASK = "CheckmateTactic"


@pytest.fixture(scope="module")
def policy() -> twolip.Policy:
    return twolip.learn(TASK, demos=[0, 1])


def test_learn_gives_a_policy_whose_rule_reads_one_clause_per_line(policy: twolip.Policy) -> None:
    assert policy.task == TASK
    assert policy.learned.demonstrations == [0, 1]
    clauses = policy.rule.splitlines()
    assert len(clauses) == len(policy.learned.map_particle.clauses)
    assert all(line.startswith("or (") for line in clauses[1:])
    assert str(policy) == policy.rule
    assert " ".join(clauses) == str(policy.learned)  # the model's one-line rule, same clauses


def test_evaluate_the_canonical_and_generated_splits(policy: twolip.Policy) -> None:
    test = policy.evaluate("test")
    assert (test.total, test.split) == (10, "test (canonical 10-19)")
    assert test.rate == 1.0
    assert policy.evaluate("train").total == 10
    assert policy.evaluate(4).total == 4
    for bad in ("valid", 0, -3, True, 2.5):
        with pytest.raises(InvalidSettingsError):
            policy.evaluate(bad)  # type: ignore[arg-type]


def test_act_takes_tokens_or_codes(policy: twolip.Policy) -> None:
    game = get_game(TASK)
    grid = game.canonical_instances()[12]
    action = policy.act(grid)
    assert action == policy.act(game.encode(grid))
    assert 0 <= action[0] < grid.shape[0] and 0 <= action[1] < grid.shape[1]


def test_save_and_load_keep_the_rule(policy: twolip.Policy, tmp_path) -> None:
    path = policy.save(tmp_path / "model.json")
    again = twolip.Policy.load(path)
    assert again.rule == policy.rule
    assert again.learned.to_json() == policy.learned.to_json()


def test_a_count_of_demonstrations_is_drawn_with_the_seed() -> None:
    drawn = twolip.learn(TASK, demos=2, seed=5)
    assert drawn.learned.demonstrations == choose_demonstrations(2, 5)
    assert drawn.learned.seed == 5


def test_recorded_demonstrations_from_a_file(tmp_path) -> None:
    game = get_game(TASK)
    path = tmp_path / "episodes.json"
    demos, metadata = expert_episodes(game, [3, 4])
    save_episodes(path, TASK, demos, metadata)
    learned = twolip.learn(TASK.lower(), demos=path)
    assert learned.learned.demonstrations == [3, 4]
    assert learned.learned.episodes is not None


@pytest.mark.parametrize(
    ("kwargs", "error"),
    [
        ({"demos": []}, InvalidSettingsError),
        ({"demos": ["0", "1"]}, InvalidSettingsError),
        ({"demos": True}, InvalidSettingsError),
        ({"demos": 11}, InvalidSettingsError),
        ({"method": "magic"}, InvalidSettingsError),
        ({"method": "llm"}, InvalidSettingsError),
    ],
)
def test_bad_arguments_are_refused_before_learning(kwargs, error) -> None:
    with pytest.raises(error):
        twolip.learn(TASK, **kwargs)


def test_unknown_task_names_the_nearest() -> None:
    with pytest.raises(UnknownTaskError, match="CheckmateTactic"):
        twolip.learn("CheckmateTactik")


def test_make_env_reads_names_in_any_case() -> None:
    env = twolip.make_env("checkmatetactic", instance=2)
    obs, _ = env.reset(seed=0)
    assert obs.shape == get_game(TASK).canonical_codes()[2].shape
    env.close()


def test_the_estimator_is_cloneable_and_fits() -> None:
    est = twolip.TwoLIPImitator(task=TASK, num_particles=10, seed=1)
    assert est.get_params()["num_particles"] == 10
    copy = clone(est).set_params(num_particles=5)
    assert copy.get_params()["num_particles"] == 5
    assert not hasattr(copy, "policy_")  # nothing happens in the constructor
    with pytest.raises(InvalidSettingsError, match="not fitted"):
        copy.predict([])
    copy.fit([0, 1])
    grids = get_game(TASK).canonical_instances()[10:13]
    clicks = copy.predict(grids)
    assert clicks.shape == (3, 2)
    assert clicks.dtype == np.int64
    assert copy.score() == 1.0
    assert copy.score(grids) == 1.0
    assert str(copy) == copy.policy_.rule
    with pytest.raises(InvalidSettingsError):
        twolip.TwoLIPImitator(task=TASK, num_particles=-1).fit([0])


def test_the_front_door_learns_the_model_twolip_learn_writes(
    policy: twolip.Policy, tmp_path
) -> None:
    """Same task, demonstrations, method and seed: the same model file, byte for byte, but
    for the command's own record of how it was called."""
    import json

    from twolip.cli import main

    out = tmp_path / "cli.json"
    assert main(["learn", TASK, "--demos", "0,1", "--out", str(out), "-q"]) == 0
    cli = json.loads(out.read_text())
    cli["stats"].pop("learned_by")
    assert cli == json.loads(policy.learned.to_text())


def test_the_llm_method_asks_the_configured_endpoint(tmp_path, monkeypatch) -> None:
    from tests.llm_server import FakeOpenAIServer
    from tests.test_llm_plumbing_e2e import library_reply
    from twolip.llm.config import LLMConfig

    monkeypatch.setenv("OPENAI_API_KEY", "local")
    with FakeOpenAIServer(default=None) as server:
        server.script([{"content": library_reply("TwoPileNim")}])
        config = LLMConfig(
            base_url=server.base_url, cache_path=tmp_path / "cache.sqlite", max_retries=0
        )
        learned = twolip.learn(
            "TwoPileNim",
            demos=[0, 1],
            method="llm",
            llm=config,
            settings=LearnSettings(proposer="llm", rounds=0),
        )
    assert learned.learned.stats["llm_usage"]["requests"] >= 1
    assert learned.learned.stats["feature_source"].startswith("llm")


def test_evaluate_on_grids_of_your_own(policy: twolip.Policy) -> None:
    game = get_game(TASK)
    grids = game.canonical_instances()[10:20]
    own = policy.evaluate_on(grids)
    assert (own.total, own.split) == (10, "given")
    assert own.success == policy.evaluate("test").success
    assert policy.evaluate_on([game.encode(g) for g in grids]).success == own.success
