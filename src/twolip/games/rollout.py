"""Running a policy on a game: the loop every demonstration, evaluation and benchmark shares."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Protocol

from twolip.games.grids import Action, CodeGrid

DEFAULT_HORIZON = 200
"""Steps an episode may take before it counts as lost (demonstrations, evaluation, generation)."""


class Steppable(Protocol):
    """What a rollout needs of a game (every :class:`~twolip.games.base.Game` is one)."""

    def check_action(self, codes: CodeGrid, action: Any) -> Action: ...

    def step_codes(self, codes: CodeGrid, action: Action) -> tuple[CodeGrid, float, bool]: ...


@dataclass
class Rollout:
    """One episode: ``states[t]`` is the grid before ``actions[t]``; ``states[-1]`` is the last."""

    states: list[CodeGrid] = field(default_factory=list)
    actions: list[Action] = field(default_factory=list)
    rewards: list[float] = field(default_factory=list)
    dones: list[bool] = field(default_factory=list)

    @property
    def success(self) -> bool:
        """Won: some step paid a positive reward (in TwoPileNim the opponent can end it at 0)."""
        return any(r > 0 for r in self.rewards)

    @property
    def num_steps(self) -> int:
        return len(self.actions)


def rollout_codes(
    game: Steppable,
    codes: CodeGrid,
    policy: Callable[[CodeGrid], Action],
    horizon: int = DEFAULT_HORIZON,
) -> Rollout:
    """Run ``policy`` from ``codes`` until the game is done or ``horizon`` steps have passed."""
    out = Rollout(states=[codes])
    state = codes
    for _ in range(horizon):
        action = game.check_action(state, policy(state))
        state, reward, done = game.step_codes(state, action)
        out.actions.append(action)
        out.rewards.append(reward)
        out.dones.append(done)
        out.states.append(state)
        if done:
            break
    return out
