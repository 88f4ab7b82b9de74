"""Shorter rules that fit the demonstrations at least as well: clauses re-induced one by one.

A decision tree's clauses share their upper splits, chosen for all the positives at once, so a
clause for one expert move ("press the up arrow") inherits tests that only sort the whole board
("a non-wall cell of the bottom row or left column, not the other arrows"). Those tests hold on
the training layouts and fail on others. Re-inducing each clause on its own (a separate-and-
conquer rule learner seeded by the tree) names what the clause is about:

* **rewrite**: keep the positives the clause covers and exclude every negative it excludes,
  greedily adding the literal (true on all those positives) that excludes the most remaining
  negative weight, ties going to the better feature prior;
* **drop**: remove a clause whose positives other clauses already cover;
* **merge**: replace two clauses by one that covers both's positives and only negatives either
  covered;
* **split** (optional): re-induce a clause as two, one for its positives where a simple feature
  holds and one for the rest, when a tree lumped two moves together by where they sit ("the
  cell left of the right arrow" for both a left-arrow and an up-arrow press) and each move has
  a simpler clause of its own ("click = left_arrow").

Every move keeps each covered positive covered and admits no negative the rule did not, so the
A.2 likelihood and the per-state likelihood (``beta <= 1``) never fall, and a move is taken
only when it raises the rule's log prior (``-alpha`` per literal and clause plus
``feature_prior_weight`` times the literals' feature log priors, as in
:func:`twolip.policy.posterior.log_prior`). The results are candidates: the posterior scores
them with the trees' rules, and the better wins.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from twolip.errors import InvalidSettingsError
from twolip.policy.dnf import DNF, Clause, Literal
from twolip.policy.weighted_sums import SMALL, WeightClasses, class_column_sums

BoolArray = npt.NDArray[np.bool_]
FloatArray = npt.NDArray[np.float64]


@dataclass
class _Rows:
    """The examples, with the sums every re-induction starts from."""

    X: BoolArray
    y: BoolArray
    w: FloatArray
    rank: npt.NDArray[np.int64]  # each feature's place in prior order (0: best prior)
    neg_w: FloatArray  # weight of the negatives on which each feature holds
    neg_n: FloatArray  # and their number
    literal_cost: FloatArray  # alpha - feature_prior_weight * log prior, per feature
    alpha: float
    keep: frozenset[int] = frozenset()  # part columns: no move drops or mixes them
    classes: WeightClasses | None = None
    sums_of: dict[bytes, FloatArray] = field(default_factory=dict)
    """Each row set's weight and count per column: the clauses of a posterior's rules are
    re-induced from the same few row sets again and again."""

    @classmethod
    def of(
        cls,
        X: np.ndarray,
        y: np.ndarray,
        w: np.ndarray,
        log_priors: np.ndarray,
        alpha: float = 1.0,
        feature_prior_weight: float = 1.0,
        keep: Sequence[int] = (),
    ) -> _Rows:
        X = np.asarray(X, dtype=np.bool_)
        y = np.asarray(y, dtype=np.bool_)
        w = np.asarray(w, dtype=np.float64)
        lp = np.asarray(log_priors, dtype=np.float64)
        if X.ndim != 2 or y.shape != (X.shape[0],) or w.shape != y.shape:
            raise ValueError(f"X must be (n, m) with y and w of shape (n,), got {X.shape}")
        if lp.shape != (X.shape[1],):
            raise ValueError(f"one log-prior per feature expected ({X.shape[1]}), got {lp.shape}")
        rank = np.empty(len(lp), dtype=np.int64)
        rank[np.argsort(-lp, kind="stable")] = np.arange(len(lp))
        cost = alpha - feature_prior_weight * lp
        parts = frozenset(int(j) for j in keep)
        classes = WeightClasses.of(np.stack([w, np.ones(len(w))]))
        if classes is None:
            Xneg = X[~y]
            neg_w, neg_n = w[~y] @ Xneg, Xneg.sum(axis=0).astype(np.float64)
        else:
            neg_w, neg_n = column_sums(X, w, np.flatnonzero(~y), classes)
        return cls(X, y, w, rank, neg_w, neg_n, cost, float(alpha), parts, classes)

    def part(self, clause: Clause) -> frozenset[Literal]:
        """The clause's literals that name its part (see :func:`compress`, ``keep``)."""
        return frozenset(lit for lit in clause if lit[1] and lit[0] in self.keep)

    def cost(self, *clauses: Clause) -> tuple[float, int]:
        """Minus the log prior of ``clauses`` (then their length, to break exact ties)."""
        total = sum(self.alpha + sum(float(self.literal_cost[j]) for j, _ in c) for c in clauses)
        return round(total, 9), sum(len(c) for c in clauses)

    def clause_mask(self, clause: Clause) -> BoolArray:
        mask = np.ones(len(self.y), dtype=np.bool_)
        for j, p in clause:
            mask &= self.X[:, j] if p else ~self.X[:, j]
        return mask

    def sums(
        self, rows: npt.NDArray[np.int64], columns: npt.NDArray[np.int64]
    ) -> tuple[FloatArray, FloatArray]:
        """The weight and the number of ``rows`` on which each of ``columns`` holds. One
        product over whole rows, then the columns picked: gathering the rows is cheap, the
        columns not."""
        key = rows.tobytes()
        sums = self.sums_of.get(key)
        if sums is None:
            sums = np.vstack(column_sums(self.X, self.w, rows, self.classes))
            self.sums_of[key] = sums
        return sums[0, columns], sums[1, columns]


def column_sums(
    X: BoolArray, w: FloatArray, rows: npt.NDArray[np.int64], classes: WeightClasses | None
) -> tuple[FloatArray, FloatArray]:
    """The weight and the number of ``rows`` on which each column of ``X`` holds."""
    if classes is None or len(rows) < SMALL:
        sums = np.column_stack([w[rows], np.ones(len(rows))]).T @ X[rows]
    else:
        sums = class_column_sums(X, rows, classes)
    return sums[0], sums[1]


def clause_literals(
    X: BoolArray, positives: BoolArray
) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.bool_]]:
    """The literals a clause true on every row of ``positives`` may hold, as columns and
    signs: each feature true on all those rows (sign True), then each false on all (False)."""
    if positives.any():
        XP = X[positives]
        always, never = XP.all(axis=0), ~XP.any(axis=0)
    else:
        always = never = np.ones(X.shape[1], dtype=np.bool_)
    columns = np.concatenate([np.flatnonzero(always), np.flatnonzero(never)])
    signs = np.concatenate([np.ones(always.sum(), bool), np.zeros(never.sum(), bool)])
    return columns, signs


def literal_exclusions(
    rows: _Rows,
    first: bool,
    left: BoolArray,
    allowed: BoolArray,
    columns: npt.NDArray[np.int64],
    signs: npt.NDArray[np.bool_],
) -> tuple[float, float, FloatArray, FloatArray]:
    """The weight and number of the ``left`` negatives, and for each literal (``columns``,
    ``signs``) the negative weight it would keep and how many it would exclude. For a clause's
    ``first`` literal ``left`` is every negative outside ``allowed``, read from the totals."""
    idx = np.flatnonzero(left)
    total_w, total_n = float(rows.w[idx].sum()), float(len(idx))
    if first:
        inside = np.flatnonzero(allowed & ~rows.y)
        true_w, true_n = rows.sums(inside, columns)
        true_w, true_n = rows.neg_w[columns] - true_w, rows.neg_n[columns] - true_n
    else:
        true_w, true_n = rows.sums(idx, columns)
    kept_w = np.where(signs, true_w, total_w - true_w)
    gain_n = total_n - np.where(signs, true_n, total_n - true_n)
    return total_w, total_n, kept_w, gain_n


def induce_clause(
    rows: _Rows,
    positives: BoolArray,
    allowed: BoolArray,
    max_len: int,
    tolerance: float = 0.0,
) -> Clause | None:
    """A short conjunction true on every row of ``positives`` and false on every negative outside
    ``allowed``, or None when the greedy search needs more than ``max_len`` literals (or no
    literal true on all the positives separates what is left).

    Each step adds the literal that excludes the most remaining negative weight; among the
    literals within ``tolerance`` (relative) of the best, the best prior wins, then the one
    that excludes more rows.
    """
    X = rows.X
    cand_j, cand_p = clause_literals(X, positives)
    left = ~rows.y & ~allowed  # negatives the clause must still exclude
    if not left.any():
        return ()
    lits: list[Literal] = []
    while True:
        if len(cand_j) == 0 or len(lits) >= max_len:
            return None
        total_w, _, kept_w, gain_n = literal_exclusions(
            rows, not lits, left, allowed, cand_j, cand_p
        )
        if gain_n.max() < 0.5:
            return None
        score = total_w - kept_w
        top = float(score[gain_n > 0].max())
        near = (score >= top - tolerance * abs(top) - 1e-12 * (1.0 + abs(top))) & (gain_n > 0)
        pick = np.flatnonzero(near)
        best = int(pick[np.lexsort((-gain_n[pick], rows.rank[cand_j[pick]]))[0]])
        j, p = int(cand_j[best]), bool(cand_p[best])
        lits.append((j, p))
        left &= X[:, j] if p else ~X[:, j]
        if not left.any():
            return _without_redundant(rows, lits, ~rows.y & ~allowed)
        keep = np.ones(len(cand_j), dtype=np.bool_)
        keep[best] = False
        cand_j, cand_p = cand_j[keep], cand_p[keep]


def _without_redundant(rows: _Rows, lits: list[Literal], must: BoolArray) -> Clause:
    """``lits`` less each literal the others make redundant (they exclude every negative in
    ``must`` without it), the costliest tried first: a greedy step can be made redundant by
    the steps after it."""
    kept = list(lits)
    for lit in sorted(lits, key=lambda one: (-float(rows.literal_cost[one[0]]), one)):
        rest = [m for m in kept if m != lit]
        if rest and not (must & rows.clause_mask(tuple(rest))).any():
            kept = rest
    return tuple(sorted(kept))


def _drop_covered(rows: _Rows, clauses: list[Clause], masks: list[BoolArray]) -> None:
    """Remove, smallest first, each clause whose covered positives the others cover."""
    order = sorted(range(len(clauses)), key=lambda k: int((masks[k] & rows.y).sum()))
    alive = set(range(len(clauses)))
    for k in order:
        others = [masks[i] for i in alive if i != k]
        covered = np.logical_or.reduce(others) if others else np.zeros_like(rows.y)
        if not (masks[k] & rows.y & ~covered).any():
            alive.discard(k)
    keep = sorted(alive)
    clauses[:] = [clauses[k] for k in keep]
    masks[:] = [masks[k] for k in keep]


def _split_clauses(
    rows: _Rows,
    clauses: list[Clause],
    masks: list[BoolArray],
    split: int,
    tolerance: float,
    tried: dict[tuple[Clause, ...], Clause | None],
) -> None:
    """Replace each clause by the best two-clause split of its positives that lowers the cost."""
    by_prior = np.argsort(rows.rank)
    for k in range(len(clauses)):
        old, pos = clauses[k], masks[k] & rows.y
        allowed = masks[k] & ~rows.y
        XP = rows.X[pos]
        varies: BoolArray = np.asarray(XP.any(axis=0) & ~XP.all(axis=0))
        best: tuple[tuple[float, int], Clause, Clause] | None = None
        for j in [int(f) for f in by_prior if varies[f]][:split]:
            part = pos & rows.X[:, j]
            halves = []
            for side in (part, pos & ~part):
                key = (old, ((j, side is part),), ())  # three parts: no rewrite or merge key
                if key not in tried:
                    tried[key] = induce_clause(rows, side, allowed, len(old) + 1, tolerance)
                halves.append(tried[key])
            one, two = halves
            if one is None or two is None:
                continue
            cost = rows.cost(one, two)
            if cost < rows.cost(old) and (best is None or cost < best[0]):
                best = (cost, one, two)
        if best is not None:
            clauses[k], masks[k] = best[1], rows.clause_mask(best[1])
            clauses.append(best[2])
            masks.append(rows.clause_mask(best[2]))


def compress_rule(
    rule: DNF,
    rows: _Rows,
    *,
    merge: bool = True,
    split: int = 0,
    tolerance: float = 0.0,
    max_pairs: int = 400,
    cache: dict[tuple[Clause, ...], Clause | None] | None = None,
) -> DNF:
    """``rule`` after rewriting, dropping and (with ``merge``) merging its clauses. ``cache``
    keeps each re-induction by the clauses it came from (the same for every rule on these
    rows), so the near-copies among a posterior's particles cost little. Merges try at most
    ``max_pairs`` pairs per round; ``split`` is how many features, best prior first, each
    clause may be split by (0: no splits)."""
    tried = {} if cache is None else cache
    clauses = list(rule.clauses)
    masks = [rows.clause_mask(c) for c in clauses]
    for k, old in enumerate(clauses):
        pos = masks[k] & rows.y
        if not pos.any():
            continue  # dropped below
        if (old,) not in tried:
            tried[(old,)] = induce_clause(rows, pos, masks[k] & ~rows.y, len(old), tolerance)
        new = tried[(old,)]
        if new is not None and rows.part(old):
            new = tuple(sorted({*new, *rows.part(old)}))  # still true on every positive
        if new is not None and rows.cost(new) < rows.cost(old):
            clauses[k], masks[k] = new, rows.clause_mask(new)
    _drop_covered(rows, clauses, masks)
    if split > 0:
        _split_clauses(rows, clauses, masks, split, tolerance, tried)
    while merge and len(clauses) > 1:
        best: tuple[float, int, int, Clause] | None = None
        pairs = [(a, b) for a in range(len(clauses)) for b in range(a + 1, len(clauses))]
        for a, b in pairs[:max_pairs]:
            if rows.part(clauses[a]) != rows.part(clauses[b]):
                continue  # clauses of two parts stay apart
            budget = len(clauses[a]) + len(clauses[b]) - 1
            key = (clauses[a], clauses[b])
            if key not in tried:
                both = masks[a] | masks[b]
                tried[key] = induce_clause(rows, both & rows.y, both & ~rows.y, budget, tolerance)
            new = tried[key]
            if new is not None:
                before, after = rows.cost(clauses[a], clauses[b]), rows.cost(new)
                saved = before[0] - after[0]
                if after < before and (best is None or saved > best[0]):
                    best = (saved, a, b, new)
        if best is None:
            break
        _, a, b, new = best
        clauses = [c for k, c in enumerate(clauses) if k not in (a, b)] + [new]
        masks = [m for k, m in enumerate(masks) if k not in (a, b)] + [rows.clause_mask(new)]
        _drop_covered(rows, clauses, masks)
    return DNF(tuple(clauses))


def compress(
    rules: Sequence[DNF],
    X: np.ndarray,
    y: np.ndarray,
    w: np.ndarray,
    log_priors: np.ndarray,
    *,
    alpha: float = 1.0,
    feature_prior_weight: float = 1.0,
    merge: bool = True,
    split: int = 0,
    tolerance: float = 0.0,
    keep: Sequence[int] = (),
) -> list[DNF]:
    """Each of ``rules`` compressed on the examples ``(X, y, w)`` (see the module docstring).

    ``log_priors`` (one per column of ``X``), ``alpha`` and ``feature_prior_weight`` make the
    prior a move must raise; the priors also break ties between equally good literals.
    ``keep`` names part columns (such as "the clicked cell holds token t"): a rewritten clause
    that holds one keeps it, and clauses of different parts are never merged; a merged or split
    clause is re-induced from its positives alone and may drop it (keeping it there was measured
    and lost: ``studies/results/fewshot/compress_part_*``).
    """
    if isinstance(split, bool) or not isinstance(split, int) or split < 0:
        raise InvalidSettingsError(f"compress_split must be an integer >= 0, got {split!r}")
    if not 0.0 <= tolerance < 1.0:
        raise InvalidSettingsError(f"compress_tolerance must be in [0, 1), got {tolerance!r}")
    rows = _Rows.of(X, y, w, log_priors, alpha, feature_prior_weight, keep)
    cache: dict[tuple[Clause, ...], Clause | None] = {}
    return [
        compress_rule(rule, rows, merge=merge, split=split, tolerance=tolerance, cache=cache)
        for rule in rules
    ]
