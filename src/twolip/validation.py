"""How well a feature library generalizes, measured on demonstrations held out from the fit.

The collision bound R* says whether a library *can* separate the training examples, not whether
the posterior learned on it will act well on unseen states: a library that memorizes each
demonstration separates as well as one that captures the rule. Cross-validation over whole
demonstrations tells them apart with no data beyond the demonstrations: fit the posterior on
all but a fold of demonstrations, then score, on every held-out state, the probability that
the posterior's policy (argmax of expected admissibility, ties broken uniformly) clicks the
expert's cell.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from twolip.data import ContrastiveDataset
from twolip.errors import InvalidSettingsError
from twolip.learner import PolicyLearner
from twolip.policy.dnf import RuleSet


def demonstration_folds(data: ContrastiveDataset, folds: int) -> list[npt.NDArray[np.int64]]:
    """Demonstration indices split round-robin into ``min(folds, demonstrations)`` folds."""
    if folds < 2:
        raise InvalidSettingsError(f"cross-validation needs at least 2 folds, got {folds}")
    demos = np.unique(data.state_demo)
    k = min(folds, len(demos))
    return [demos[i::k] for i in range(k)]


def held_out_accuracy(
    learner: PolicyLearner,
    data: ContrastiveDataset,
    X: npt.NDArray[np.bool_],
    log_priors: npt.NDArray[np.float64],
    *,
    folds: int = 5,
) -> float | None:
    """Mean over held-out states of P(the learned policy clicks the expert's cell).

    ``X`` is the library evaluated on ``data`` (rows x features). Returns None when the data
    come from fewer than two demonstrations (nothing can be held out). On a dataset with
    sampled negatives the argmax runs over the sampled cells only.
    """
    if X.shape != (len(data), len(log_priors)):
        raise InvalidSettingsError(
            f"X must have shape ({len(data)}, {len(log_priors)}) (examples, features), "
            f"got {X.shape}"
        )
    if len(np.unique(data.state_demo)) < 2:
        return None
    demo_of_row = data.state_demo[data.state_of]
    scores: list[float] = []
    for fold in demonstration_folds(data, folds):
        test = np.isin(demo_of_row, fold)
        posterior, _ = learner.infer(X[~test], data.y[~test], data.w[~test], log_priors)
        admissible = RuleSet(posterior.particles).evaluate(X[test]).astype(np.float64)
        score = admissible @ np.asarray(posterior.weights, dtype=np.float64)
        states, y = data.state_of[test], data.y[test]
        for s in np.unique(states):
            mine = states == s
            top = score[mine] >= score[mine].max() - 1e-12
            scores.append(float((y[mine] & top).sum() / top.sum()))
    return float(np.mean(scores))
