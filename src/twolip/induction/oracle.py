"""The oracle DSL proposer: the first N programs of the LPP grammar, best first by prior.

For the paper's tasks the grammar's values are listed in the original LPP order
(:attr:`twolip.games.Game.dsl_values`, set by each game), so "the first 2000 programs" are the same
programs, in the same order, as the original code's.
"""

from __future__ import annotations

from twolip.errors import InvalidSettingsError
from twolip.features.dsl.grammar import enumerate_programs
from twolip.features.library import FeatureLibrary, dsl_feature
from twolip.games import Game


def oracle_library(game: Game, num_programs: int) -> FeatureLibrary:
    """The grammar's first ``num_programs`` programs over ``game``'s tokens, as features."""
    if num_programs < 1:
        raise InvalidSettingsError(f"the number of programs must be >= 1, got {num_programs}")
    programs = enumerate_programs(game.dsl_tokens, num_programs)
    return FeatureLibrary([dsl_feature(p.text, p.log_prior, i) for i, p in enumerate(programs, 1)])
