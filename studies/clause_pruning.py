"""Arms for ``evaluate_arms.py`` that re-induce clauses with or without dropping the literals
a greedy clause no longer needs (``"compress.prune": false`` turns it off;
:func:`twolip.policy.compress.induce_clause`).

The question: a greedy re-induction adds first the literal that excludes the most negative
weight, often a coincidence of the training boards, and the literals after it may exclude
those negatives too; the clause then keeps the coincidence although a shorter, likelier clause
holds without it.
"""

from __future__ import annotations

import twolip.policy.compress as compress
from twolip.policy.dnf import Clause, Literal

_PRUNED = compress._without_redundant


def _as_found(rows: compress._Rows, lits: list[Literal], must: compress.BoolArray) -> Clause:
    return tuple(sorted(lits))


def install(prune: bool | None) -> None:
    """Drop redundant literals after each greedy re-induction or not (None: as the product)."""
    compress._without_redundant = _PRUNED if prune is None or prune else _as_found
