"""Arms for ``evaluate_arms.py`` that give the default strategy the line family
(``"families.lines": true``: :func:`twolip.features.dsl.families.line_programs`, exact and even
counts of a thing along a line from the click) and set how wide clause re-induction searches
(``"compress.beam"``: :data:`twolip.policy.compress.CLAUSE_BEAM`; 1 is the greedy search).

The questions: a rule such as "the top of the tower with an odd number of blocks" needs a count
along a line, which no neighbourhood count or board-wide parity says; and its clause, "not
empty, empty above, an even number of blocks below", starts with tests that each exclude less
than a coincidence of the training boards does, so a greedy re-induction never reaches it.
"""

from __future__ import annotations

from dataclasses import replace

import twolip.policy.compress as compress
from twolip.induction import strategies

_BEAM = compress.CLAUSE_BEAM
_DEFAULT = strategies.STRATEGIES[strategies.DEFAULT_STRATEGIES[0]]


def install(lines: bool | None, beam: int | None) -> None:
    """Give the default strategy the line family or not (None: as the product does), and set
    the re-induction's beam (None: the product's)."""
    strategy = _DEFAULT
    if lines is not None:
        families = tuple(f for f in _DEFAULT.families if f != "lines")
        strategy = replace(_DEFAULT, families=(*families, "lines") if lines else families)
    strategies.STRATEGIES[_DEFAULT.name] = strategy
    compress.CLAUSE_BEAM = _BEAM if beam is None else int(beam)
