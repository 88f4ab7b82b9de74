"""Arms for ``evaluate_arms.py`` that add counts of the four side neighbours to the count
family (``"families.beside": true``: ``beside(v, k)``, exactly k, 0-4, of the cells that share
a side with the click hold v; the product's family counts all eight neighbours,
:func:`twolip.features.dsl.families.count_programs`).

The question: "a crate with exactly one crate beside it" counts the cells that share a side,
which no count of all eight neighbours says where pieces touch at their corners (the pattern
family says it in three tests: a crate beside, not two at a corner, not two across).
"""

from __future__ import annotations

from collections.abc import Sequence

from twolip.features.dsl import families
from twolip.features.dsl.parser import program_from_tree
from twolip.features.dsl.syntax import AtActionCell, CountAround, GroupElement, Program

_PRODUCT = families._BUILDERS["counts"]


def _with_beside(tokens: Sequence[str], group: Sequence[GroupElement]) -> list[Program]:
    beside = [
        program_from_tree(AtActionCell(CountAround(v, k, beside=True)), tokens)
        for v in tokens
        for k in range(5)
    ]
    out = [*_PRODUCT(tokens, group), *beside]
    order = sorted(range(len(out)), key=lambda i: (-out[i].log_prior, i))
    return [out[i] for i in order]


def install(beside: bool | None) -> None:
    """Add the side counts to the count family or not (None: as the product does, not)."""
    families._BUILDERS["counts"] = _with_beside if beside else _PRODUCT
