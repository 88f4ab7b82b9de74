"""Arms for ``evaluate_arms.py`` that give the default strategy the line family
(``"families.lines": true``: :func:`twolip.features.dsl.families.line_programs`, exact and even
counts of a thing along a line from the click) and search wider when re-inducing clauses
(``"compress.beam": B``, B partial clauses kept per step; 1 is the product's greedy search,
:func:`twolip.policy.compress.induce_clause`).

The questions: a rule such as "the top of the tower with an odd number of blocks" needs a count
along a line, which no neighbourhood count or board-wide parity says; and its clause, "not
empty, empty above, an even number of blocks below", starts with tests that each exclude less
than a coincidence of the training boards does, so a greedy re-induction may not reach it.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import numpy.typing as npt

import twolip.policy.compress as compress
from twolip.induction import strategies
from twolip.policy.dnf import Clause, Literal

_GREEDY = compress.induce_clause
_DEFAULT = strategies.STRATEGIES[strategies.DEFAULT_STRATEGIES[0]]
BoolArray = npt.NDArray[np.bool_]


def install(lines: bool | None, beam: int | None) -> None:
    """Give the default strategy the line family or not (None: as the product does), and make
    clause re-induction a beam search of ``beam`` (None or 1: the product's greedy search)."""
    strategy = _DEFAULT
    if lines is not None:
        families = tuple(f for f in _DEFAULT.families if f != "lines")
        strategy = replace(_DEFAULT, families=(*families, "lines") if lines else families)
    strategies.STRATEGIES[_DEFAULT.name] = strategy
    width = 1 if beam is None else int(beam)
    if width <= 1:
        compress.induce_clause = _GREEDY
        return

    def induce(
        rows: compress._Rows,
        positives: BoolArray,
        allowed: BoolArray,
        max_len: int,
        tolerance: float = 0.0,
    ) -> Clause | None:
        return beam_clause(rows, positives, allowed, max_len, tolerance, width)

    compress.induce_clause = induce


def beam_clause(
    rows: compress._Rows,
    positives: BoolArray,
    allowed: BoolArray,
    max_len: int,
    tolerance: float,
    width: int,
) -> Clause | None:
    """The cheapest clause found by a beam of ``width`` partial clauses, true on every row of
    ``positives`` and false on every negative outside ``allowed`` (None: none within
    ``max_len`` literals). Each step extends every partial clause by its best literals (the
    greedy order: the near-best by exclusion, better prior first) and keeps the ``width`` that
    leave the least negative weight; the greedy search's own path is always kept, so the
    result is never costlier than the greedy clause."""
    cand_j, cand_p = compress.clause_literals(rows.X, positives)
    start = ~rows.y & ~allowed
    if not start.any():
        return ()
    best: Clause | None = None
    best_cost: tuple[float, int] | None = None
    beam: list[tuple[Clause, BoolArray]] = [((), start)]
    seen: set[Clause] = set()
    for depth in range(max_len):
        grown: list[tuple[tuple[bool, float, int, int], Clause, bool]] = []
        for b, (lits, left) in enumerate(beam):
            found = _extensions(rows, lits, left, allowed, cand_j, cand_p, tolerance, width)
            for place, (kept, literal, done) in enumerate(found):
                clause = tuple(sorted((*lits, literal)))
                if clause in seen:
                    continue
                seen.add(clause)
                if best_cost is not None and rows.cost(clause) >= best_cost:
                    continue  # no literal has a positive log prior: it cannot get cheaper
                grown.append(((b + place > 0, kept, place, b), clause, done))
        grown.sort(key=lambda item: item[0])
        beam = []
        for _, clause, done in grown[:width]:
            if done:
                cost = rows.cost(clause)
                if best_cost is None or cost < best_cost:
                    best, best_cost = clause, cost
            elif depth + 1 < max_len:
                beam.append((clause, start & rows.clause_mask(clause)))
        if not beam:
            break
    return best


def _extensions(
    rows: compress._Rows,
    lits: Clause,
    left: BoolArray,
    allowed: BoolArray,
    cand_j: npt.NDArray[np.int64],
    cand_p: npt.NDArray[np.bool_],
    tolerance: float,
    width: int,
) -> list[tuple[float, Literal, bool]]:
    used = {j for j, _ in lits}
    fresh = np.array([int(j) not in used for j in cand_j], dtype=np.bool_)
    cand_j, cand_p = cand_j[fresh], cand_p[fresh]
    if len(cand_j) == 0:
        return []
    total_w, total_n, kept_w, gain_n = compress.literal_exclusions(
        rows, not lits, left, allowed, cand_j, cand_p
    )
    useful = gain_n > 0.5
    if not useful.any():
        return []
    score = total_w - kept_w
    top = float(score[useful].max())
    near = (score >= top - tolerance * abs(top) - 1e-12 * (1.0 + abs(top))) & useful
    score = np.where(near, top, score)
    order = np.lexsort((-gain_n, rows.rank[cand_j], -score, ~useful))[
        : min(width, int(useful.sum()))
    ]
    return [
        (
            total_w - float(score[k]),
            (int(cand_j[k]), bool(cand_p[k])),
            bool(gain_n[k] >= total_n - 0.5),
        )
        for k in order
    ]
