"""The Generalization Grid Games (Silver et al., 2020), exact and native.

``TASKS`` names every task; :func:`get_game` returns the shared, stateless game object of one.
Importing this package registers every task with gymnasium as ``twolip/<Task>-v0``.
"""

from __future__ import annotations

import importlib
from functools import cache

from twolip.errors import UnknownTaskError
from twolip.games.base import Game, parse_scale
from twolip.games.grids import MAX_SIDE, Action, CodeGrid, TokenGrid
from twolip.games.instances import InstanceSet, load_instances, save_instances
from twolip.games.rollout import Rollout, rollout_codes

_IMPLEMENTATIONS: dict[str, str] = {
    "TwoPileNim": "twolip.games.twopilenim:TwoPileNim",
    "CheckmateTactic": "twolip.games.checkmatetactic:CheckmateTactic",
    "StopTheFall": "twolip.games.stopthefall:StopTheFall",
    "ReachForTheStar": "twolip.games.reachforthestar:ReachForTheStar",
    "Chase": "twolip.games.chase:Chase",
    "ReachTheCorner": "twolip.games.reachthecorner:ReachTheCorner",
}

TASKS: tuple[str, ...] = tuple(_IMPLEMENTATIONS)
"""Every registered task; the first five are the paper's, ReachTheCorner is its transfer task."""

PAPER_TASKS: tuple[str, ...] = TASKS[:5]


@cache
def get_game(name: str) -> Game:
    """The game object of task ``name`` (one shared instance per task)."""
    try:
        target = _IMPLEMENTATIONS[name]
    except KeyError:
        raise UnknownTaskError(name, TASKS) from None
    module_name, cls_name = target.split(":")
    cls = getattr(importlib.import_module(module_name), cls_name)
    game: Game = cls()
    return game


def _register_envs() -> None:
    import gymnasium

    for task in TASKS:
        env_id = f"twolip/{task}-v0"
        if env_id not in gymnasium.registry:
            gymnasium.register(
                id=env_id,
                entry_point="twolip.games.env:GridGameEnv",
                max_episode_steps=200,
                kwargs={"task": task},
            )


_register_envs()

__all__ = [
    "MAX_SIDE",
    "PAPER_TASKS",
    "TASKS",
    "Action",
    "CodeGrid",
    "Game",
    "InstanceSet",
    "Rollout",
    "TokenGrid",
    "get_game",
    "load_instances",
    "parse_scale",
    "rollout_codes",
    "save_instances",
]
