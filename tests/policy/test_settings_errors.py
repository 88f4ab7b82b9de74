"""Level-2 settings a user can get wrong are refused with the typed error (exit status 2)."""

from __future__ import annotations

import re

import numpy as np
import pytest

from twolip.errors import InvalidSettingsError
from twolip.policy.dnf import DNF
from twolip.policy.mixture import MixturePolicy
from twolip.policy.trees import propose_particles


def _data() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    X = np.array([[1, 0], [0, 1], [1, 1], [0, 0]], dtype=bool)
    y = np.array([1, 0, 1, 0], dtype=bool)
    return X, y, np.ones(4)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"balance": "sideways"}, "balance must be one of"),
        ({"cut_depth": -1}, "cut_depth must be >= 0"),
        ({"prefix_step": 0}, "prefix step must be >= 1"),
        ({"prefix_sizes": (5,)}, "prefix sizes must lie in"),
        ({"prefix_sizes": (1,), "prefix_step": 1}, "not both"),
    ],
)
def test_tree_settings_are_refused_with_the_typed_error(
    kwargs: dict[str, object], message: str
) -> None:
    X, y, w = _data()
    with pytest.raises(InvalidSettingsError, match=message):
        propose_particles(X, y, w, [0, 1], **kwargs)  # type: ignore[arg-type]


def test_an_unknown_act_mode_is_refused_with_the_typed_error() -> None:
    with pytest.raises(InvalidSettingsError, match="act must be one of admissibility, normalized"):
        MixturePolicy([DNF((((0, True),),))], np.ones(1), act="greedy")


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"compress": -1}, "compress must be an integer >= 0"),
        ({"compress": True}, "compress must be an integer >= 0"),
        ({"simplify": -2}, "simplify must be an integer >= 0"),
        ({"compress_split": -1}, "compress_split must be an integer >= 0"),
        ({"compress_tolerance": 1.5}, "compress_tolerance must be a finite number in"),
    ],
)
def test_reinduction_settings_are_refused_with_the_typed_error(
    kwargs: dict[str, object], message: str
) -> None:
    from twolip.learner import PolicyLearner

    X, y, w = _data()
    learner = PolicyLearner(**kwargs)  # type: ignore[arg-type]
    with pytest.raises(InvalidSettingsError, match=message):
        learner.infer(X, y, w, np.zeros(2))


BAD_LEARNER_SETTINGS = [
    ("num_particles", 2.5),
    ("num_particles", "5"),
    ("num_particles", 0),
    ("eps_fn", "0.01"),
    ("eps_fp", float("nan")),
    ("alpha", None),
    ("feature_prior_weight", -1.0),
    ("beta", float("inf")),
    ("likelihood", "Example"),
    ("act", "bogus"),
    ("ties", "last"),
    ("balance", "Balanced"),
    ("require_consistent", 1),
    ("token_trees", "yes"),
    ("tree_seeds", ()),
    ("tree_seeds", (-1,)),
    ("tree_seeds", 3),
    ("prefix_sizes", ()),
    ("prefix_sizes", (0, 3)),
    ("prefix_step", 2.5),
    ("max_depth", 0),
    ("max_depth", 2.5),
    ("cut_depth", 2.5),
    ("backoff", 2.0),
    ("backoff", -0.5),
    ("backoff", 1.0),
    ("backoff", float("nan")),
    ("compress_tolerance", 1.0),  # compress_rules needs [0, 1): refused here, not mid-fit
    ("seed", -1),
    ("seed", 1.5),
]


@pytest.mark.parametrize(("name", "value"), BAD_LEARNER_SETTINGS)
def test_every_learner_setting_is_checked_before_learning(name: str, value: object) -> None:
    """A bad value is refused by name before any tree is fit, not deep in numpy or scikit-
    learn, and never learns a policy that cannot act or load (a backoff of 2 would give
    negative particle weights)."""
    from twolip.learner import PolicyLearner

    X, y, w = _data()
    learner = PolicyLearner(**{name: value})  # type: ignore[arg-type]
    with pytest.raises(
        InvalidSettingsError, match=f"^{name} must be .*, got {re.escape(repr(value))}$"
    ):
        learner.check_settings()
    with pytest.raises(InvalidSettingsError, match=f"^{name} must be"):
        learner.infer(X, y, w, np.zeros(2))


def test_every_default_learner_setting_and_the_named_presets_pass_the_check() -> None:
    from twolip.baselines.lpp import LPP_LEARNER
    from twolip.learner import FEW_SHOT, PolicyLearner

    for preset in ({}, FEW_SHOT, LPP_LEARNER):
        assert PolicyLearner(**preset).check_settings().settings()


def test_prefix_sizes_below_a_token_partitions_first_useful_column_still_learn() -> None:
    """Within one clicked token's rows the first prior-order columns can all be constant; the
    partition then offers the always/never rules instead of no candidate at all."""
    X = np.array([[1, 1, 0], [1, 1, 1], [0, 1, 0], [0, 1, 1]], dtype=bool)
    y = np.array([1, 0, 0, 1], dtype=bool)
    out = propose_particles(X[:2], y[:2], np.ones(2), [1, 0, 2], prefix_sizes=(1,))
    assert out == [DNF(()), DNF(((),))]  # FALSE, TRUE
