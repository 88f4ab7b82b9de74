"""Rolling a policy out on held-out instances and counting successes."""

from __future__ import annotations

import logging
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from twolip.bounds import check as check_bound
from twolip.errors import InvalidSettingsError, TwolipError
from twolip.games import Action, CodeGrid, Game, Rollout
from twolip.safe_io import terminal_safe
from twolip.settings_checks import check_integer

ActFn = Callable[[CodeGrid, np.random.Generator], Action | None]
"""A policy: the click for a state, or None for a wasted step (a baseline whose code raised or
named no valid cell): the step counts toward the horizon and the state does not change."""
FailureProbe = Callable[[], tuple[int, str | None]]
"""Failed feature evaluations so far and the first failure (see ``LearnedPolicy``)."""

log = logging.getLogger(__name__)


@dataclass
class EpisodeResult:
    instance: int
    success: bool
    steps: int
    error: str | None = None
    """Why the episode stopped early, if the game refused a state the policy reached."""
    dead_end: bool = False
    """Stopped before the horizon because the game can no longer be won."""
    wasted: int = 0
    """Steps where the policy named no valid click (counted in ``steps``)."""
    abstained: int = 0
    """States in which the policy admitted no cell at all (it then clicks at random)."""
    feature_failures: int = 0
    """Feature evaluations that failed or timed out during the episode (each read as False)."""


@dataclass
class EvaluationReport:
    task: str
    split: str
    episodes: list[EpisodeResult]
    rollouts: list[Rollout] = field(default_factory=list, repr=False)
    abstention_measured: bool = False
    """Whether ``evaluate`` was given ``abstains``; if not, the JSON's abstention is null (a 0
    would claim the policy never abstained)."""

    @property
    def success(self) -> int:
        return sum(e.success for e in self.episodes)

    @property
    def total(self) -> int:
        return len(self.episodes)

    @property
    def rate(self) -> float:
        return self.success / self.total if self.total else 0.0

    @property
    def abstain_rate(self) -> float:
        """Share of all visited states in which the policy admitted no cell."""
        steps = sum(e.steps - e.wasted for e in self.episodes)
        return sum(e.abstained for e in self.episodes) / steps if steps else 0.0

    def to_json(self) -> dict[str, Any]:
        return {
            "task": self.task,
            "split": self.split,
            "success": self.success,
            "total": self.total,
            "rate": self.rate,
            "abstain_rate": self.abstain_rate if self.abstention_measured else None,
            "instances": [
                {
                    "instance": e.instance,
                    "success": e.success,
                    "steps": e.steps,
                    "error": e.error,
                    "dead_end": e.dead_end,
                    "wasted": e.wasted,
                    "abstained": e.abstained if self.abstention_measured else None,
                    "feature_failures": e.feature_failures,
                }
                for e in self.episodes
            ],
        }


AbstainsFn = Callable[[CodeGrid], bool]
"""Whether a policy admits no cell at all in a state (it then acts at random)."""


def run_episode(
    game: Game,
    codes: CodeGrid,
    act: ActFn,
    rng: np.random.Generator,
    horizon: int,
    abstains: AbstainsFn | None = None,
) -> tuple[Rollout, str | None, int, int]:
    """One episode of ``act``: the rollout, why the game refused a state (ending the episode as
    a failure) or None, the number of wasted steps (``act`` returned None), and the number of
    states in which ``abstains`` said the policy admitted nothing (0 without ``abstains``).

    An episode also ends early, as a failure, in a state the game proves can never be won
    (StopTheFall after a bad landing): the remaining steps could not change the outcome.
    """
    ro = Rollout(states=[codes])
    state = codes
    wasted = abstained = 0
    for _ in range(horizon):
        if abstains is not None and abstains(state):
            abstained += 1
        choice = act(state, rng)
        if choice is None:
            wasted += 1
            continue
        try:
            action = game.check_action(state, choice)
            state, reward, done = game.step_codes(state, action)
        except TwolipError as exc:
            return ro, str(exc), wasted, abstained
        ro.actions.append(action)
        ro.rewards.append(reward)
        ro.dones.append(done)
        ro.states.append(state)
        if done or game.is_dead_end_codes(state):
            break
    return ro, None, wasted, abstained


def evaluate(
    game: Game,
    act: ActFn,
    instances: Sequence[CodeGrid],
    ids: Sequence[int],
    *,
    split: str,
    horizon: int | None = None,
    seed: int = 0,
    keep_rollouts: bool = False,
    progress: Callable[[int], None] | None = None,
    abstains: AbstainsFn | None = None,
    failures: FailureProbe | None = None,
) -> EvaluationReport:
    """Success of ``act`` on each instance; episode ``i`` breaks ties with rng ``(seed, id)``.

    With ``abstains``, each episode also counts the states where the policy admitted nothing.
    ``failures`` (e.g. :meth:`LearnedPolicy.feature_failures`) counts feature evaluations that
    failed; each episode records its share, and episodes with any are logged as a warning.
    """
    check_bound("seed", seed)
    horizon = game.horizon if horizon is None else horizon
    check_integer("horizon", horizon, 1, meaning=" (steps per episode)")
    if len(ids) != len(instances):
        raise InvalidSettingsError(f"got {len(instances)} instances but {len(ids)} ids")
    for inst_id in ids:  # each episode's tie-breaking stream is seeded by (seed, id)
        check_integer("instance id", inst_id, 0)
    report = EvaluationReport(game.name, split, [], abstention_measured=abstains is not None)
    for inst_id, codes in zip(ids, instances, strict=True):
        rng = np.random.default_rng([seed, inst_id])
        before = failures()[0] if failures is not None else 0
        ro, error, wasted, abstained = run_episode(game, codes, act, rng, horizon, abstains)
        steps = ro.num_steps + wasted
        dead = not ro.success and error is None and steps < horizon
        episode = EpisodeResult(inst_id, ro.success, steps, error, dead, wasted, abstained)
        if failures is not None:
            episode.feature_failures = failures()[0] - before
        report.episodes.append(episode)
        if keep_rollouts:
            report.rollouts.append(ro)
        if progress is not None:
            progress(1)
    hit = [e for e in report.episodes if e.feature_failures]
    if hit and failures is not None:
        log.warning(
            "%s: %d feature evaluation(s) failed or timed out and were read as False, in %d of "
            "%d episodes (instances %s; first failure: %s)",
            split,
            sum(e.feature_failures for e in hit),
            len(hit),
            len(report.episodes),
            ", ".join(str(e.instance) for e in hit[:10]) + (" ..." if len(hit) > 10 else ""),
            terminal_safe(str(failures()[1]))[:300],
        )
    return report
