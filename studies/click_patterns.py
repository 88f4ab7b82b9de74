"""Arms for ``evaluate_arms.py`` that take the clicked cell's patterns out of the pattern family
(``"patterns.click": false``), beside the product's family
(:func:`twolip.features.dsl.families.pattern_shapes`: the clicked cell holding one thing with a
neighbour holding another, two neighbours, three neighbours).

The question: a rule about the clicked thing and a neighbour in some orientation ("an arrow with
a gem just ahead of its tip", with the arrows renamed as the board turns) is one such pattern
closed under the game's symmetries; without them the learner writes "the click is some arrow"
and "a gem is on some side" apart, and the two come apart on new layouts.
"""

from __future__ import annotations

from collections.abc import Sequence

import twolip.features.dsl.families as families
from twolip.features.dsl.syntax import CellIsValue, Pattern

_PLAIN = families.pattern_shapes


def _without_click(things: Sequence[str]) -> list[Pattern]:
    return [
        shape
        for shape in _PLAIN(things)
        if not any(isinstance(part.local_program, CellIsValue) for part in shape.parts)
    ]


def install(with_click: bool | None) -> None:
    """Give the pattern family the clicked cell's patterns (None or True: as the product does)."""
    families.pattern_shapes = _PLAIN if with_click is None or with_click else _without_click
