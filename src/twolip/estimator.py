"""A scikit-learn style estimator over :func:`twolip.learn`, for code that composes models
through ``fit``/``get_params``/``set_params``/``clone`` (grid searches, pipelines, reports).

Parameters are plain constructor arguments stored as given (no work in ``__init__``); ``fit``
takes demonstrations and sets ``policy_``; ``str()`` of a fitted estimator is its rule.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from sklearn.base import BaseEstimator

from twolip.api import Demos, Method, Policy, learn
from twolip.errors import InvalidSettingsError


class TwoLIPImitator(BaseEstimator):
    """Learn a rule policy of one task from demonstrations.

    ``fit(demos)`` takes what :func:`twolip.learn` takes as ``demos``: a count of canonical
    training instances, their ids, recorded demonstrations or an episode file. ``predict``
    gives the click for each grid; ``score`` the share of the given instances the policy
    solves (or of the canonical test instances when none are given).
    """

    def __init__(
        self,
        task: str = "StopTheFall",
        method: Method = "guided",
        num_particles: int = 25,
        rounds: int = 8,
        programs: int = 2000,
        seed: int = 0,
    ) -> None:
        self.task = task
        self.method = method
        self.num_particles = num_particles
        self.rounds = rounds
        self.programs = programs
        self.seed = seed

    def fit(self, X: Demos, y: Any = None) -> TwoLIPImitator:
        """Learn from the demonstrations ``X`` (``y`` is ignored: the expert's clicks are
        in the demonstrations)."""
        from twolip.learner import PolicyLearner
        from twolip.pipeline import LearnSettings

        settings = None
        if self.method != "lpp":  # the LPP baseline fixes its own settings
            learner = PolicyLearner(num_particles=self.num_particles, seed=self.seed)
            settings = LearnSettings(
                proposer=self.method, rounds=self.rounds, programs=self.programs, learner=learner
            )
        self.policy_ = learn(self.task, X, method=self.method, seed=self.seed, settings=settings)
        return self

    def _fitted(self) -> Policy:
        policy: Policy | None = getattr(self, "policy_", None)
        if policy is None:
            raise InvalidSettingsError(
                "this TwoLIPImitator is not fitted yet: call fit(demonstrations) first"
            )
        return policy

    def predict(self, X: Sequence[Any]) -> np.ndarray:
        """The policy's click ``(row, col)`` in each grid of ``X``, as an ``(n, 2)`` array."""
        policy = self._fitted()
        return np.array([policy.act(grid, seed=self.seed) for grid in X], dtype=np.int64)

    def score(self, X: Sequence[Any] | None = None, y: Any = None) -> float:
        """The share of the instances ``X`` (grids) the policy solves within the game's
        horizon; with no ``X``, of the canonical test instances 10-19."""
        policy = self._fitted()
        if X is None:
            return policy.evaluate("test").rate
        return policy.evaluate_on(X, seed=self.seed).rate

    def __str__(self) -> str:
        policy: Policy | None = getattr(self, "policy_", None)
        return policy.rule if policy is not None else repr(self)
