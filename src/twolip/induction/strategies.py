"""The guided search strategies, a registry: ``twolip learn`` runs each named one and keeps the
library that best predicts held-out demonstrations (see :mod:`twolip.induction.portfolio`)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from twolip.errors import InvalidSettingsError


@dataclass(frozen=True)
class Strategy:
    """How a guided proposer repairs: programs added per round, and how many of the
    posterior's best rules lend their programs to the screening (0: greedy splitting alone)."""

    name: str
    per_round: int
    screen_particles: int
    about: str


STRATEGIES: dict[str, Strategy] = {
    s.name: s
    for s in (
        Strategy("split", 4, 0, "greedy bucket splitting alone"),
        Strategy("screen-map", 2, 1, "splitting plus the programs of the posterior's best rule"),
        Strategy("screen-top3", 4, 3, "splitting plus the programs of the best three rules"),
    )
}


def check_strategies(names: Sequence[str]) -> tuple[str, ...]:
    """``names`` as a tuple if it is a non-empty list of :data:`STRATEGIES`; else
    :class:`~twolip.errors.InvalidSettingsError`."""
    unknown = [n for n in names if n not in STRATEGIES]
    if unknown or not names:
        raise InvalidSettingsError(
            f"guided strategies must be a non-empty list of {', '.join(STRATEGIES)}; "
            f"got {', '.join(names) or 'none'}"
        )
    return tuple(names)
