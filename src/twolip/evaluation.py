"""Rolling a policy out on held-out instances and counting successes."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from twolip.errors import TwolipError
from twolip.games import Action, CodeGrid, Game, Rollout
from twolip.games.rollout import DEFAULT_HORIZON

ActFn = Callable[[CodeGrid, np.random.Generator], Action]


@dataclass
class EpisodeResult:
    instance: int
    success: bool
    steps: int
    error: str | None = None
    """Why the episode stopped early, if the game refused a state the policy reached."""
    dead_end: bool = False
    """Stopped before the horizon because the game can no longer be won."""


@dataclass
class EvaluationReport:
    task: str
    split: str
    episodes: list[EpisodeResult]
    rollouts: list[Rollout] = field(default_factory=list, repr=False)

    @property
    def success(self) -> int:
        return sum(e.success for e in self.episodes)

    @property
    def total(self) -> int:
        return len(self.episodes)

    @property
    def rate(self) -> float:
        return self.success / self.total if self.total else 0.0

    def to_json(self) -> dict[str, Any]:
        return {
            "task": self.task,
            "split": self.split,
            "success": self.success,
            "total": self.total,
            "rate": self.rate,
            "instances": [
                {
                    "instance": e.instance,
                    "success": e.success,
                    "steps": e.steps,
                    "error": e.error,
                    "dead_end": e.dead_end,
                }
                for e in self.episodes
            ],
        }


def run_episode(
    game: Game, codes: CodeGrid, act: ActFn, rng: np.random.Generator, horizon: int
) -> tuple[Rollout, str | None]:
    """One episode of ``act``; a state the game refuses ends it as a failure, with the reason.

    An episode also ends early, as a failure, in a state the game proves can never be won
    (StopTheFall after a bad landing): the remaining steps could not change the outcome.
    """
    ro = Rollout(states=[codes])
    state = codes
    for _ in range(horizon):
        try:
            action = game.check_action(state, act(state, rng))
            state, reward, done = game.step_codes(state, action)
        except TwolipError as exc:
            return ro, str(exc)
        ro.actions.append(action)
        ro.rewards.append(reward)
        ro.dones.append(done)
        ro.states.append(state)
        if done or game.is_dead_end_codes(state):
            break
    return ro, None


def evaluate(
    game: Game,
    act: ActFn,
    instances: Sequence[CodeGrid],
    ids: Sequence[int],
    *,
    split: str,
    horizon: int = DEFAULT_HORIZON,
    seed: int = 0,
    keep_rollouts: bool = False,
    progress: Callable[[int], None] | None = None,
) -> EvaluationReport:
    """Success of ``act`` on each instance; episode ``i`` breaks ties with rng ``(seed, id)``."""
    report = EvaluationReport(task=game.name, split=split, episodes=[])
    for inst_id, codes in zip(ids, instances, strict=True):
        rng = np.random.default_rng([seed, inst_id])
        ro, error = run_episode(game, codes, act, rng, horizon)
        dead = not ro.success and error is None and ro.num_steps < horizon
        report.episodes.append(EpisodeResult(inst_id, ro.success, ro.num_steps, error, dead))
        if keep_rollouts:
            report.rollouts.append(ro)
        if progress is not None:
            progress(1)
    return report
