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

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from twolip.data import ContrastiveDataset
from twolip.errors import InvalidSettingsError
from twolip.evaluation import evaluate
from twolip.features.library import Feature, FeatureLibrary
from twolip.games import Game
from twolip.learner import PolicyLearner
from twolip.policy.dnf import DNF, RuleSet
from twolip.policy.learned import LearnedPolicy


def _round_robin(units: npt.NDArray[np.int64], folds: int) -> list[npt.NDArray[np.int64]]:
    if folds < 2:
        raise InvalidSettingsError(f"cross-validation needs at least 2 folds, got {folds}")
    k = min(folds, len(units))
    return [units[i::k] for i in range(k)]


def demonstration_folds(data: ContrastiveDataset, folds: int) -> list[npt.NDArray[np.int64]]:
    """Demonstration indices split round-robin into ``min(folds, demonstrations)`` folds; a
    mirror image goes with its original (:attr:`ContrastiveDataset.state_origin`)."""
    return _round_robin(np.unique(data.state_origin), folds)


def state_folds(data: ContrastiveDataset, folds: int) -> list[npt.NDArray[np.int64]]:
    """State indices split round-robin into ``min(folds, states)`` folds; a mirror image's
    state goes with the state it mirrors (see :func:`original_states`)."""
    return _round_robin(np.unique(original_states(data)), folds)


def original_states(data: ContrastiveDataset) -> npt.NDArray[np.int64]:
    """Each state's original: itself, or for a state of a mirror image, the state of the
    original demonstration at the same step (a mirror image keeps its original's steps)."""
    demo = data.state_demo
    first = np.zeros(int(demo.max()) + 1, dtype=np.int64)
    first[demo[::-1]] = np.arange(len(demo) - 1, -1, -1, dtype=np.int64)  # each demo's first
    step = np.arange(len(demo), dtype=np.int64) - first[demo]
    return first[data.state_origin] + step


def can_hold_out(data: ContrastiveDataset, *, by_states: bool = False) -> bool:
    """Whether :func:`held_out_accuracy` has anything to hold out on ``data``."""
    if len(np.unique(data.state_origin)) >= 2:
        return True
    return by_states and len(np.unique(original_states(data))) >= 2


@dataclass(frozen=True)
class HeldOutScore:
    """What the held-out check measured: the mean over held-out states of P(the policy clicks
    the expert's cell), and, when asked, the share of held-out demonstrations whose instance
    the fold's policy solves when rolled out from its first state."""

    accuracy: float
    success: float | None = None

    def key(self) -> tuple[float, float]:
        """Ordering for choosing among libraries: solved instances first, then accuracy."""
        return (-1.0 if self.success is None else self.success, self.accuracy)

    @property
    def perfect(self) -> bool:
        return self.accuracy >= 1.0 and self.success in (None, 1.0)


@dataclass(frozen=True)
class Rollouts:
    """What rolling fold policies out needs: the game and the library ``X`` evaluates, and
    the step limit of an episode (None: the game's)."""

    game: Game
    library: FeatureLibrary
    horizon: int | None = None


def held_out_accuracy(
    learner: PolicyLearner,
    data: ContrastiveDataset,
    X: npt.NDArray[np.bool_],
    log_priors: npt.NDArray[np.float64],
    *,
    folds: int = 5,
    by_states: bool = False,
    partitions: Sequence[int] = (),
) -> float | None:
    """Mean over held-out states of P(the learned policy clicks the expert's cell); see
    :func:`held_out_check`."""
    got = held_out_check(
        learner, data, X, log_priors, folds=folds, by_states=by_states, partitions=partitions
    )
    return None if got is None else got.accuracy


def library_accuracy(
    learner: PolicyLearner,
    data: ContrastiveDataset,
    library: Sequence[Feature],
    X: npt.NDArray[np.bool_],
    tokens: Sequence[str],
    *,
    folds: int = 5,
    by_states: bool = False,
) -> float | None:
    """:func:`held_out_accuracy` of a feature ``library`` (its columns ``X``) as the library
    checks score one: the learner's first tree seed, the library's log priors and its
    click-token columns (``tokens``: the game's)."""
    priors = np.array([f.log_prior for f in library], dtype=np.float64)
    return held_out_accuracy(
        learner.single_seed(),
        data,
        X,
        priors,
        folds=folds,
        by_states=by_states,
        partitions=learner.partitions(library, tokens),
    )


def held_out_check(
    learner: PolicyLearner,
    data: ContrastiveDataset,
    X: npt.NDArray[np.bool_],
    log_priors: npt.NDArray[np.float64],
    *,
    folds: int = 5,
    by_states: bool = False,
    partitions: Sequence[int] = (),
    rollouts: Rollouts | None = None,
) -> HeldOutScore | None:
    """Fit on all but a fold, score the fold; over every fold.

    ``X`` is the library evaluated on ``data`` (rows x features). Folds are demonstrations;
    with a single demonstration and ``by_states``, its states. Returns None when nothing can be
    held out (see :func:`can_hold_out`). On a dataset with sampled negatives the argmax runs
    over the sampled cells only. Each fold's policy is the one ``fit`` would give
    (:meth:`~twolip.learner.PolicyLearner.acting_rules`: the token-grown rule on
    ``partitions``, the library's click-token columns, and the backup posterior). With
    ``rollouts`` (and demonstration folds) each held-out demonstration's instance is also
    played from its first state, as the evaluation plays a test instance: a policy can click
    the expert's cell in most states and still never finish.
    """
    if X.shape != (len(data), len(log_priors)):
        raise InvalidSettingsError(
            f"X must have shape ({len(data)}, {len(log_priors)}) (examples, features), "
            f"got {X.shape}"
        )
    if not can_hold_out(data, by_states=by_states):
        return None
    by_demos = len(np.unique(data.state_origin)) >= 2
    if by_demos:
        unit_of_row, unit_folds = data.state_origin[data.state_of], demonstration_folds(data, folds)
    else:
        unit_of_row, unit_folds = original_states(data)[data.state_of], state_folds(data, folds)
    scores: list[float] = []
    solved: list[bool] = []
    for fold in unit_folds:
        test = np.isin(unit_of_row, fold)
        particles, weights, _ = learner.acting_rules(
            X[~test],
            data.y[~test],
            data.w[~test],
            log_priors,
            groups=data.state_of[~test],
            partitions=partitions,
        )
        admissible = RuleSet(particles).evaluate(X[test]).astype(np.float64)
        states, y = data.state_of[test], data.y[test]
        for s in np.unique(states):
            mine = states == s
            allowed = admissible[mine]
            if learner.act == "normalized":  # each particle's weight spread over its cells
                allowed = allowed / np.maximum(allowed.sum(axis=0), 1.0)
            score = allowed @ weights
            top = score >= score.max() - 1e-12
            scores.append(float((y[mine] & top).sum() / top.sum()))
        if rollouts is not None and by_demos:
            solved += _solved(learner, rollouts, particles, weights, data, fold)
    return HeldOutScore(float(np.mean(scores)), float(np.mean(solved)) if solved else None)


def _solved(
    learner: PolicyLearner,
    rollouts: Rollouts,
    particles: list[DNF],
    weights: npt.NDArray[np.float64],
    data: ContrastiveDataset,
    demos: npt.NDArray[np.int64],
) -> list[bool]:
    """Whether the fold's policy solves each held-out demonstration's instance."""
    policy = LearnedPolicy(
        task=rollouts.game.name,
        library=rollouts.library,
        particles=particles,
        weights=weights,
        demonstrations=[],
        seed=learner.seed,
        settings={"act": learner.act, "ties": learner.ties},
    )
    starts = [data.states[int(np.flatnonzero(data.state_demo == d)[0])] for d in demos]  # originals
    try:
        report = evaluate(
            rollouts.game,
            policy.act,
            starts,
            [int(d) for d in demos],
            split="held-out",
            horizon=rollouts.horizon,
            seed=learner.seed,
        )
    finally:
        policy.close()
    return [e.success for e in report.episodes]
