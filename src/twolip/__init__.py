"""twolip: few-shot imitation learning by programmatic feature induction (TwoLIP).

Level 1 ("what to represent") builds a library of Boolean state-action features; level 2
("how to act") runs Bayesian inference over decision-tree policies built from them. Everything
runs on the Generalization Grid Games in :mod:`twolip.games`, and on any game registered there.

    >>> import twolip
    >>> policy = twolip.learn("StopTheFall", demos=[0, 1, 2])
    >>> print(policy.rule)

Importing ``twolip`` registers every game with gymnasium (at once if gymnasium is imported,
else as soon as it is, so that commands that do not use it do not pay for its import), so
``import twolip`` then ``gymnasium.make("twolip/StopTheFall-v0")`` works (as does
``twolip.make_env("StopTheFall")``), and ``gymnasium.make("twolip.games:twolip/StopTheFall-v0")``
with no import at all. The rest of the package is imported on first use.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import twolip.games  # noqa: F401  (registers the gymnasium environments)
from twolip.lazy import lazy_attributes

__version__ = "0.1.0"

if TYPE_CHECKING:
    from twolip.api import Policy, learn, make_env
    from twolip.estimator import TwoLIPImitator
    from twolip.games import Game, get_game, register, task_names

_LAZY = {
    "learn": "twolip.api",
    "Policy": "twolip.api",
    "make_env": "twolip.api",
    "TwoLIPImitator": "twolip.estimator",
    "Game": "twolip.games",
    "get_game": "twolip.games",
    "register": "twolip.games",
    "task_names": "twolip.games",
}


__getattr__ = lazy_attributes("twolip", _LAZY, globals())

__all__ = [
    "Game",
    "Policy",
    "TwoLIPImitator",
    "__version__",
    "games",
    "get_game",
    "learn",
    "make_env",
    "register",
    "task_names",
]
