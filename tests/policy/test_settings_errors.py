"""Level-2 settings a user can get wrong are refused with the typed error (exit status 2)."""

from __future__ import annotations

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
        ({"compress_tolerance": 1.5}, "compress_tolerance must be in"),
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
