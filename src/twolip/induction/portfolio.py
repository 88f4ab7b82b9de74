"""Choosing among repair strategies by held-out demonstrations.

Every strategy runs the same collision-guided loop (:func:`~twolip.induction.loop.induce_library`)
and drives R* down; they differ in which programs they reach for, and so in how well the
posterior learned on their library generalizes. Which one suits a task is not known in advance
(greedy splitting alone wins on some games, screening by the posterior on others), so each
library is scored by :func:`~twolip.validation.held_out_accuracy` (k-fold over the
demonstrations) and the best one is kept; ties go to the earlier strategy, so once one scores a
perfect 1.0 the later ones are not run. With a single demonstration, ``by_states`` holds out
its states instead; without it nothing can be held out and only the first strategy runs. A
single proposer (the LLM's) gets the same check over its rounds instead (:func:`check_rounds`).
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from twolip.data import ContrastiveDataset
from twolip.errors import InvalidSettingsError
from twolip.features.collisions import find_collisions
from twolip.features.library import FeatureLibrary
from twolip.games import Game
from twolip.induction.loop import InducedLibrary, Proposer, Refusal, induce_library
from twolip.learner import PolicyLearner
from twolip.validation import (
    HeldOutScore,
    Rollouts,
    can_hold_out,
    held_out_check,
    library_accuracy,
)

log = logging.getLogger(__name__)


@dataclass
class StrategyTrial:
    """One strategy's library and its held-out score, stored with the model."""

    strategy: str
    features: int
    r_star: float
    rounds: int
    held_out_accuracy: float | None
    seconds: float
    held_out_success: float | None = None
    """Share of held-out demonstrations solved by rollout (with ``rollouts``; else None)."""

    def to_json(self) -> dict[str, Any]:
        return asdict(self)


@dataclass
class ValidatedLibrary:
    chosen: str
    induced: InducedLibrary
    trials: list[StrategyTrial] = field(default_factory=list)
    skipped: list[str] = field(default_factory=list)
    """Strategies not run: an earlier one scored a perfect 1.0 held out, or (only the first
    runs) nothing could be held out to choose between them; ``skip_reason`` says which."""
    skip_reason: str = ""


def induce_validated(
    game: Game,
    data: ContrastiveDataset,
    strategies: Sequence[tuple[str, Proposer]],
    learner: PolicyLearner,
    *,
    folds: int = 5,
    by_states: bool = False,
    rollouts: bool = False,
    initial: FeatureLibrary | None = None,
    progress: Callable[[str], None] | None = None,
    **loop: Any,
) -> ValidatedLibrary:
    """Run :func:`induce_library` with each ``(name, proposer)`` and keep the best library.

    ``loop`` holds :func:`induce_library`'s keyword arguments (rounds, budgets, workers).
    With ``rollouts`` a library is scored first by how many held-out demonstrations' instances
    its fold policies solve, then by accuracy (:class:`~twolip.validation.HeldOutScore`).
    """
    if not strategies:
        raise InvalidSettingsError("induce_validated needs at least one (name, proposer) strategy")
    say = progress or log.info
    checkable = can_hold_out(data, by_states=by_states)
    runs = strategies if checkable else strategies[:1]
    best: ValidatedLibrary | None = None
    best_score: HeldOutScore | None = None
    trials: list[StrategyTrial] = []
    for name, proposer in runs:
        t0 = time.perf_counter()
        induced = induce_library(game, data, proposer, initial=initial, progress=say, **loop)
        priors = np.array([f.log_prior for f in induced.library], dtype=np.float64)
        score = (
            held_out_check(
                learner.single_seed(),
                data,
                induced.X,
                priors,
                folds=folds,
                by_states=by_states,
                partitions=learner.partitions(induced.library, game.tokens),
                rollouts=Rollouts(game, induced.library) if rollouts else None,
            )
            if checkable and len(runs) > 1
            else None
        )
        trial = StrategyTrial(
            strategy=name,
            features=len(induced.library),
            r_star=induced.collisions.r_star,
            rounds=len(induced.rounds),
            held_out_accuracy=None if score is None else score.accuracy,
            seconds=round(time.perf_counter() - t0, 3),
            held_out_success=None if score is None else score.success,
        )
        trials.append(trial)
        shown = "n/a" if score is None else f"{score.accuracy:.3f}"
        if score is not None and score.success is not None:
            shown += f", held-out instances solved {score.success:.3f}"
        say(f"strategy {name}: {trial.features} features, held-out accuracy {shown}")
        if best is None or (
            score is not None and (best_score is None or score.key() > best_score.key())
        ):
            best, best_score = ValidatedLibrary(name, induced), score
        if best_score is not None and best_score.perfect:
            break  # a perfect held-out score: no later strategy can beat it (ties go earlier)
    assert best is not None
    best.trials = trials
    best.skipped = [name for name, _ in strategies[len(trials) :]]
    best.skip_reason = (
        "an earlier one scored 1.0"
        if checkable
        else "nothing to hold out to choose by (a single demonstration, and a single state or no "
        "hold_out_states)"
    )
    if best.skipped:
        say(f"strategies not run ({best.skip_reason}): {', '.join(best.skipped)}")
    return best


@dataclass
class RoundCheck:
    """The library as it stood after one round, scored on held-out demonstrations."""

    after_round: int
    features: int
    held_out_accuracy: float

    def to_json(self) -> dict[str, Any]:
        return asdict(self)


def check_rounds(
    induced: InducedLibrary,
    data: ContrastiveDataset,
    learner: PolicyLearner,
    *,
    folds: int = 5,
    by_states: bool = False,
    tokens: Sequence[str] = (),
    progress: Callable[[str], None] | None = None,
) -> tuple[InducedLibrary, list[RoundCheck]]:
    """The held-out check for a single proposer (the LLM's): score the library after every
    round that added features, as :func:`induce_validated` scores strategies, and keep the best
    (ties: the earlier, smaller one). The repair rule only asks whether R* fell; this asks
    whether what was added still predicts demonstrations it was not fitted on. ``tokens``
    (the game's) find the click-token columns the learner's token-grown rule needs."""
    say = progress or (lambda _m: None)
    accepting = [r for r in induced.rounds if r.accepted]
    if not accepting or not can_hold_out(data, by_states=by_states):
        return induced, []
    size = len(induced.library) - sum(len(r.accepted) for r in accepting)
    candidates = [(0, size)]
    for r in accepting:
        size += len(r.accepted)
        candidates.append((r.round, size))
    checks: list[RoundCheck] = []
    for after, n in candidates:
        score = library_accuracy(
            learner,
            data,
            list(induced.library)[:n],
            induced.X[:, :n],
            tokens,
            folds=folds,
            by_states=by_states,
        )
        checks.append(RoundCheck(after, n, float(score if score is not None else 0.0)))
    best = max(checks, key=lambda c: (c.held_out_accuracy, -c.features))
    shown = ", ".join(f"round {c.after_round}: {c.held_out_accuracy:.3f}" for c in checks)
    say(f"held-out check of the library after each round: {shown}")
    if best.features == len(induced.library):
        return induced, checks
    stage = "held-out check"
    why = (
        f"dropped: the library after round {best.after_round} predicts held-out demonstrations "
        f"at least as well ({best.held_out_accuracy:.3f})"
    )
    dropped = [
        Refusal(stage, f.id, f.name, "held-out check", why)
        for f in list(induced.library)[best.features :]
    ]
    say(
        f"held-out check: kept the library after round {best.after_round} ({best.features} features)"
    )
    X = induced.X[:, : best.features]
    kept = InducedLibrary(
        library=FeatureLibrary(list(induced.library)[: best.features]),
        X=X,
        verdicts=induced.verdicts,
        collisions=find_collisions(X, data.y),
        rounds=induced.rounds,
        stopped_because=f"{induced.stopped_because}; held-out check kept the library after "
        f"round {best.after_round}",
        refusals=[*induced.refusals, *dropped],
    )
    return kept, checks
