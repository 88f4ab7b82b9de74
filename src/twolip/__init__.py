"""twolip: few-shot imitation learning by programmatic feature induction (TwoLIP).

Level 1 ("what to represent") builds a library of Boolean state-action features; level 2
("how to act") runs Bayesian inference over decision-tree policies built from them. Everything
runs on the Generalization Grid Games in :mod:`twolip.games`.
"""

__version__ = "0.1.0"

__all__ = ["__version__"]
