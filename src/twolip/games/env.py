"""The gymnasium face of the games: ``gymnasium.make("twolip/<Task>-v0", instance=i)``."""

from __future__ import annotations

from typing import Any, SupportsFloat

import gymnasium
import numpy as np
import numpy.typing as npt
from gymnasium import spaces

from twolip.errors import InvalidSettingsError
from twolip.games.base import Game
from twolip.games.grids import Action, CodeGrid

Observation = npt.NDArray[np.int64]


class GridGameEnv(gymnasium.Env[Observation, npt.NDArray[np.int64]]):
    """One Generalization Grid Game instance as a gymnasium environment.

    Grids differ in size between instances, and gymnasium spaces have fixed shapes, so **each
    env is bound to one instance** and its spaces are sized to it: make one env per instance (or
    use :mod:`twolip.games` directly, which takes grids of any size).

    - ``task`` names the game (any registered task), or ``game=`` passes a game object itself.
    - ``instance=i`` picks canonical instance ``i`` (0..19); ``grid=[[...], ...]`` takes any
      valid token grid of the task instead (checked with ``game.validate``).
    - Observation: the integer-coded grid, ``int64`` of shape (H, W), in
      ``MultiDiscrete(np.full((H, W), len(tokens)))``; code ``k`` is token ``self.tokens[k]``.
      The token grid itself is in ``info["grid"]``.
    - Action: a click ``(row, col)`` in ``MultiDiscrete([H, W])``, row 0 at the top.
    - Nothing is random: ``reset`` always restores the initial grid, whatever the seed.
    - ``terminated`` is the game's done; ``truncated`` turns true at the game's
      :attr:`~twolip.games.Game.horizon` (200 steps for the built-in games) unless it ended.
    """

    metadata: dict[str, Any] = {"render_modes": ["rgb_array"], "render_fps": 4}  # noqa: RUF012 - gymnasium types it as an instance attribute

    def __init__(
        self,
        task: str | None = None,
        instance: int | None = None,
        grid: Any = None,
        render_mode: str | None = None,
        game: Game | None = None,
    ) -> None:
        from twolip.games import get_game

        if (task is None) == (game is None):
            raise InvalidSettingsError("pass either task=... (a task name) or game=..., not both")
        self.game: Game = game if game is not None else get_game(str(task))
        task = self.game.name
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise InvalidSettingsError(
                f"render_mode must be None or one of {self.metadata['render_modes']}, "
                f"got {render_mode!r}"
            )
        self.render_mode = render_mode
        if grid is not None:
            if instance is not None:
                raise InvalidSettingsError("pass either instance=... or grid=..., not both")
            self._initial: CodeGrid = self.game.validate(grid)
            self.instance: int | None = None
        else:
            index = 0 if instance is None else instance
            canonical = self.game.canonical_codes()
            if not isinstance(index, int | np.integer) or isinstance(index, bool):
                raise InvalidSettingsError(f"instance must be an integer index, got {index!r}")
            if not 0 <= index < len(canonical):
                raise InvalidSettingsError(
                    f"{task} has canonical instances 0..{len(canonical) - 1}, got instance={index}; "
                    "pass grid=[[...], ...] for any other layout"
                )
            self._initial = canonical[int(index)]
            self.instance = int(index)
        self._initial.setflags(write=False)
        h, w = self._initial.shape
        self.tokens: tuple[str, ...] = self.game.tokens
        self.observation_space = spaces.MultiDiscrete(
            np.full((h, w), len(self.tokens), dtype=np.int64), dtype=np.int64
        )
        self.action_space = spaces.MultiDiscrete(np.array([h, w], dtype=np.int64), dtype=np.int64)
        self._codes: CodeGrid = self._initial
        self._last_action: Action | None = None
        self._steps = 0
        self._terminated = False
        self._warned = False  # about a step after termination, once per episode

    def _observe(self) -> tuple[Observation, dict[str, Any]]:
        return self._codes.astype(np.int64), {"grid": self.game.decode(self._codes)}

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[Observation, dict[str, Any]]:
        """Back to the initial grid; ``seed`` only seeds ``np_random`` (the games are not random)."""
        super().reset(seed=seed)
        self._codes = self._initial
        self._last_action = None
        self._steps = 0
        self._terminated = self._warned = False
        return self._observe()

    def step(self, action: Any) -> tuple[Observation, SupportsFloat, bool, bool, dict[str, Any]]:
        """Click ``action = (row, col)``; raises ``InvalidActionError`` for a click off the grid.

        After the episode has terminated, a click still acts on the grid as in the original, but
        pays nothing and stays terminated, with one warning (as gymnasium's own environments
        do): a loop summing rewards would otherwise count a won game again on every step."""
        act = self.game.check_action(self._codes, action)
        self._codes, reward, done = self.game.step_codes(self._codes, act)
        self._last_action = act
        self._steps += 1
        if self._terminated:
            if not self._warned:
                gymnasium.logger.warn(
                    "step() called after the episode terminated; call reset() first (this and "
                    "later steps pay 0 and stay terminated)"
                )
                self._warned = True
            reward, done = 0.0, True
        elif done:
            self._terminated = True
        obs, info = self._observe()
        truncated = not done and self._steps >= self.game.horizon
        return obs, reward, done, truncated, info

    def render(self) -> npt.NDArray[np.uint8] | None:
        """The current grid as an RGB image (``rgb_array`` mode), the last click outlined."""
        if self.render_mode != "rgb_array":
            return None
        return self.game.render(self._codes, self._last_action)
