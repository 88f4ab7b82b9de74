"""The games: the Generalization Grid Games (Silver et al., 2020), exact and native, and any game
of your own.

:func:`task_names` lists every task; :func:`get_game` returns the shared, stateless game object
of one; :func:`register` (or an entry point of the group ``twolip.games``) adds a game, and
:func:`check_game` tests one against the game contract. Importing this package registers every
task with gymnasium as ``twolip/<Task>-v0`` (when gymnasium is imported, if it is not yet).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from twolip.games.registry import (
    BUILT_IN,
    ENTRY_POINT_GROUP,
    PAPER_TASKS,
    env_id,
    get_game,
    register,
    register_envs,
    resolve_task,
    task_names,
    unregister,
)
from twolip.lazy import lazy_attributes

if TYPE_CHECKING:
    from twolip.games.base import Game, parse_scale
    from twolip.games.checker import check_game, game_checks
    from twolip.games.grids import MAX_SIDE, Action, CodeGrid, TokenGrid
    from twolip.games.instances import InstanceSet, load_instances, save_instances
    from twolip.games.rollout import Rollout, rollout_codes
    from twolip.games.sprites import Sprite
    from twolip.games.symmetry import TRANSFORMS, Symmetry, mirror_lr, square_symmetries

# The rest is imported on first use, so that importing the package (and with it every
# ``twolip`` command, ``--help`` included) does not pay for the games' code.
_LAZY = {
    "Game": "twolip.games.base",
    "parse_scale": "twolip.games.base",
    "check_game": "twolip.games.checker",
    "game_checks": "twolip.games.checker",
    "MAX_SIDE": "twolip.games.grids",
    "Action": "twolip.games.grids",
    "CodeGrid": "twolip.games.grids",
    "TokenGrid": "twolip.games.grids",
    "InstanceSet": "twolip.games.instances",
    "load_instances": "twolip.games.instances",
    "save_instances": "twolip.games.instances",
    "Rollout": "twolip.games.rollout",
    "rollout_codes": "twolip.games.rollout",
    "Sprite": "twolip.games.sprites",
    "Symmetry": "twolip.games.symmetry",
    "mirror_lr": "twolip.games.symmetry",
    "square_symmetries": "twolip.games.symmetry",
    "TRANSFORMS": "twolip.games.symmetry",
}


__getattr__ = lazy_attributes("twolip.games", _LAZY, globals())

register_envs()

__all__ = [
    "BUILT_IN",
    "ENTRY_POINT_GROUP",
    "MAX_SIDE",
    "PAPER_TASKS",
    "TRANSFORMS",
    "Action",
    "CodeGrid",
    "Game",
    "InstanceSet",
    "Rollout",
    "Sprite",
    "Symmetry",
    "TokenGrid",
    "check_game",
    "env_id",
    "game_checks",
    "get_game",
    "load_instances",
    "mirror_lr",
    "parse_scale",
    "register",
    "resolve_task",
    "rollout_codes",
    "save_instances",
    "square_symmetries",
    "task_names",
    "unregister",
]
