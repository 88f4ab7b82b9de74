"""How well a feature library generalizes, measured on demonstrations held out from the fit.

The collision bound R* says whether a library *can* separate the training examples, not whether
the posterior learned on it will act well on unseen states: a library that memorizes each
demonstration separates as well as one that captures the rule. Cross-validation over whole
demonstrations tells them apart with no data beyond the demonstrations: fit the posterior on
all but a fold of demonstrations, then score, on every held-out state, the probability that
the posterior's policy (argmax of expected admissibility, ties broken uniformly) clicks the
expert's cell.

With a single demonstration there is nothing to hold out at that level; ``by_states`` then
folds over its states instead (round-robin, so every fold mixes early and late steps). States
of one episode are not independent, so this is a weaker check, but it still tells a rule that
covers the episode's other steps from features that memorize each step.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from twolip.data import ContrastiveDataset
from twolip.errors import InvalidSettingsError
from twolip.learner import PolicyLearner
from twolip.policy.dnf import RuleSet


def _round_robin(units: npt.NDArray[np.int64], folds: int) -> list[npt.NDArray[np.int64]]:
    if folds < 2:
        raise InvalidSettingsError(f"cross-validation needs at least 2 folds, got {folds}")
    k = min(folds, len(units))
    return [units[i::k] for i in range(k)]


def demonstration_folds(data: ContrastiveDataset, folds: int) -> list[npt.NDArray[np.int64]]:
    """Demonstration indices split round-robin into ``min(folds, demonstrations)`` folds."""
    return _round_robin(np.unique(data.state_demo), folds)


def state_folds(data: ContrastiveDataset, folds: int) -> list[npt.NDArray[np.int64]]:
    """State indices split round-robin into ``min(folds, states)`` folds."""
    return _round_robin(np.arange(len(data.states), dtype=np.int64), folds)


def can_hold_out(data: ContrastiveDataset, *, by_states: bool = False) -> bool:
    """Whether :func:`held_out_accuracy` has anything to hold out on ``data``."""
    if len(np.unique(data.state_demo)) >= 2:
        return True
    return by_states and len(data.states) >= 2


def held_out_accuracy(
    learner: PolicyLearner,
    data: ContrastiveDataset,
    X: npt.NDArray[np.bool_],
    log_priors: npt.NDArray[np.float64],
    *,
    folds: int = 5,
    by_states: bool = False,
) -> float | None:
    """Mean over held-out states of P(the learned policy clicks the expert's cell).

    ``X`` is the library evaluated on ``data`` (rows x features). Folds are demonstrations;
    with a single demonstration and ``by_states``, its states. Returns None when nothing can be
    held out (see :func:`can_hold_out`). On a dataset with sampled negatives the argmax runs
    over the sampled cells only.
    """
    if X.shape != (len(data), len(log_priors)):
        raise InvalidSettingsError(
            f"X must have shape ({len(data)}, {len(log_priors)}) (examples, features), "
            f"got {X.shape}"
        )
    if not can_hold_out(data, by_states=by_states):
        return None
    if len(np.unique(data.state_demo)) >= 2:
        unit_of_row, unit_folds = data.state_demo[data.state_of], demonstration_folds(data, folds)
    else:
        unit_of_row, unit_folds = data.state_of, state_folds(data, folds)
    scores: list[float] = []
    for fold in unit_folds:
        test = np.isin(unit_of_row, fold)
        posterior, _ = learner.infer(
            X[~test], data.y[~test], data.w[~test], log_priors, groups=data.state_of[~test]
        )
        admissible = RuleSet(posterior.particles).evaluate(X[test]).astype(np.float64)
        weights = np.asarray(posterior.weights, dtype=np.float64)
        states, y = data.state_of[test], data.y[test]
        for s in np.unique(states):
            mine = states == s
            allowed = admissible[mine]
            if learner.act == "normalized":  # each particle's weight spread over its cells
                allowed = allowed / np.maximum(allowed.sum(axis=0), 1.0)
            score = allowed @ weights
            top = score >= score.max() - 1e-12
            scores.append(float((y[mine] & top).sum() / top.sum()))
    return float(np.mean(scores))
