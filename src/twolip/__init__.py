"""twolip: few-shot imitation learning by programmatic feature induction (TwoLIP).

Level 1 ("what to represent") builds a library of Boolean state-action features; level 2
("how to act") runs Bayesian inference over decision-tree policies built from them. Everything
runs on the Generalization Grid Games in :mod:`twolip.games`.

Importing ``twolip`` registers every game with gymnasium, so ``import twolip`` then
``gymnasium.make("twolip/StopTheFall-v0")`` works, as does
``gymnasium.make("twolip.games:twolip/StopTheFall-v0")`` with no import at all.
"""

__version__ = "0.1.0"

import twolip.games  # noqa: F401  (registers the gymnasium environments)

__all__ = ["__version__"]
