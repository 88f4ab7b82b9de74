"""Policies as disjunctions of conjunctions of feature literals (Section 3.2).

A :class:`DNF` is kept in a canonical form so that two syntactically equal rules compare and hash
equal whatever order a tree produced them in: literals are deduplicated and sorted inside each
clause, clauses that contain both a feature and its negation are dropped (they never hold),
and the remaining clauses are deduplicated and sorted. No further logical simplification is
done, so :meth:`DNF.complexity` still measures the rule the learner proposed.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from functools import cached_property
from itertools import chain
from typing import Any

import numpy as np
import numpy.typing as npt

from twolip.errors import ModelFileError

Literal = tuple[int, bool]
"""``(feature index, polarity)``: polarity True means the feature must hold, False negated."""
Clause = tuple[Literal, ...]
BoolArray = npt.NDArray[np.bool_]


def _checked_literal(lit: Any) -> Literal:
    ok = (
        isinstance(lit, tuple)
        and len(lit) == 2
        and isinstance(lit[0], int | np.integer)
        and not isinstance(lit[0], bool | np.bool_)
        and lit[0] >= 0
        and isinstance(lit[1], bool | np.bool_)
    )
    if not ok:
        raise ValueError(f"a literal must be (feature index >= 0, bool polarity), got {lit!r}")
    return int(lit[0]), bool(lit[1])


def _canonical(clauses: Sequence[Sequence[Literal]]) -> tuple[Clause, ...]:
    out: set[Clause] = set()
    for clause in clauses:
        try:
            lits = set(clause)
        except TypeError:  # an unhashable literal such as a list
            lits = {_checked_literal(lit) for lit in clause}
        # Plain (int, bool) tuples pass at once; anything else takes the slow, checked path.
        if not all(type(lit) is tuple and len(lit) == 2 for lit in lits) or not all(
            type(j) is int and type(p) is bool and j >= 0 for j, p in lits
        ):
            lits = {_checked_literal(lit) for lit in lits}
        if len({j for j, _ in lits}) != len(lits):
            continue  # holds a feature and its negation: never true
        out.add(tuple(sorted(lits)))
    return tuple(sorted(out))


@dataclass(frozen=True)
class DNF:
    """``OR`` over clauses of ``AND`` over literals; no clauses is False, an empty clause True."""

    clauses: tuple[Clause, ...]

    def __post_init__(self) -> None:
        object.__setattr__(self, "clauses", _canonical(self.clauses))

    @classmethod
    def _unchecked(cls, clauses: Sequence[Sequence[Literal]]) -> DNF:
        """Skip validation for callers whose clauses are plain ``(int, bool)`` literals, one per
        feature per clause, and pairwise different (root paths of a tree)."""
        rule = object.__new__(cls)
        object.__setattr__(rule, "clauses", tuple(sorted(tuple(sorted(c)) for c in clauses)))
        return rule

    def __hash__(self) -> int:
        # Rules from unpruned trees can hold 10^5 literals; hash them once.
        h: int | None = self.__dict__.get("_hash")
        if h is None:
            h = self.__dict__["_hash"] = hash(self.clauses)
        return h

    # ------------------------------------------------------------------ structure
    @cached_property
    def literal_array(self) -> npt.NDArray[np.intp]:
        """Every literal occurrence as a row ``(feature, polarity 0/1)``, clause after clause."""
        flat = chain.from_iterable(chain.from_iterable(self.clauses))
        return np.fromiter(flat, dtype=np.intp, count=2 * self.num_literals).reshape(-1, 2)

    @cached_property
    def features(self) -> tuple[int, ...]:
        """Sorted feature indices the rule reads."""
        return tuple(np.unique(self.literal_array[:, 0]).tolist())

    @cached_property
    def num_literals(self) -> int:
        """Literal occurrences, counted once per clause they appear in."""
        return sum(len(c) for c in self.clauses)

    @property
    def num_clauses(self) -> int:
        return len(self.clauses)

    @property
    def max_clause_len(self) -> int:
        return max((len(c) for c in self.clauses), default=0)

    def complexity(self) -> float:
        """``num_literals + num_clauses``: each extra reason and each extra condition costs 1.

        False costs 0, True (one empty clause) costs 1, ``f0 and not f3`` costs 3.
        """
        return float(self.num_literals + self.num_clauses)

    # ------------------------------------------------------------------ evaluation
    def _check_width(self, m: int) -> None:
        if self.clauses and self.features and self.features[-1] >= m:
            raise ValueError(
                f"the rule reads feature {self.features[-1]} but only {m} features were given"
            )

    def evaluate(self, X: np.ndarray) -> BoolArray:
        """Truth value on every row of a Boolean ``(n, m)`` matrix, shape ``(n,)``."""
        return evaluate_many([self], X)[:, 0]

    def evaluate_masks(self, F: np.ndarray) -> BoolArray:
        """Truth value on every cell of one state's feature masks ``F`` ``(m, H, W)`` -> ``(H, W)``.

        Only the rows of ``F`` for :attr:`features` are read.
        """
        F = np.asarray(F)
        if F.ndim != 3:
            raise ValueError(f"feature masks must have shape (m, H, W), got {F.shape}")
        cells = evaluate_feature_major([self], F.reshape(F.shape[0], F.shape[1] * F.shape[2]))
        return cells[0].reshape(F.shape[1:])

    # ------------------------------------------------------------------ transforms
    def remap(self, mapping: Sequence[int] | npt.NDArray[np.integer[Any]]) -> DNF:
        """The same rule with feature ``i`` renamed ``mapping[i]``."""
        if self.features and self.features[-1] >= len(mapping):
            raise ValueError(
                f"mapping has {len(mapping)} entries but the rule reads feature {self.features[-1]}"
            )
        return DNF(tuple(tuple((int(mapping[j]), p) for j, p in c) for c in self.clauses))

    def to_str(self, names: Sequence[str], *, one_clause_per_line: bool = False) -> str:
        """Readable logic such as ``(f1 and not f2) or (f3)``; ``False``, ``True`` for constants.
        ``one_clause_per_line`` puts each clause on a line of its own, the later ones led by
        ``or``."""
        if not self.clauses:
            return "False"
        if self.clauses == ((),):
            return "True"
        self._check_width(len(names))
        parts = []
        for clause in self.clauses:
            lits = [names[j] if p else f"not {names[j]}" for j, p in clause]
            parts.append("(" + (" and ".join(lits) if lits else "True") + ")")
        return ("\nor " if one_clause_per_line else " or ").join(parts)

    def to_json(self) -> list[list[list[Any]]]:
        """``[[[index, polarity], ...], ...]``: one list of literal pairs per clause."""
        return [[[j, p] for j, p in clause] for clause in self.clauses]

    @classmethod
    def from_json(cls, data: Any) -> DNF:
        """Inverse of :meth:`to_json`; raises :class:`ModelFileError` on anything malformed."""
        if not isinstance(data, list):
            raise ModelFileError(
                f"a rule must be a list of clauses, got {type(data).__name__}; "
                "write it as [[[index, true|false], ...], ...]"
            )
        clauses: list[Clause] = []
        for ci, clause in enumerate(data):
            if not isinstance(clause, list):
                raise ModelFileError(
                    f"clause {ci} must be a list of [index, polarity] pairs, "
                    f"got {type(clause).__name__}"
                )
            lits: list[Literal] = []
            for li, lit in enumerate(clause):
                ok = (
                    isinstance(lit, list)
                    and len(lit) == 2
                    and isinstance(lit[0], int)
                    and not isinstance(lit[0], bool)
                    and lit[0] >= 0
                    and isinstance(lit[1], bool)
                )
                if not ok:
                    raise ModelFileError(
                        f"literal {li} of clause {ci} must be [feature index >= 0, true|false], "
                        f"got {lit!r}"
                    )
                lits.append((lit[0], lit[1]))
            clauses.append(tuple(lits))
        return cls(tuple(clauses))


TRUE = DNF(((),))
FALSE = DNF(())


_CHUNK_BYTES = 1 << 25
"""Bound on the temporary one numpy call of :class:`RuleSet` gathers."""

_Plan = list[tuple[npt.NDArray[np.intp], npt.NDArray[np.intp] | None]]


def _plan(lengths: npt.NDArray[np.intp], members: npt.NDArray[np.intp]) -> _Plan:
    """Groups of equal length as ``(group ids, member matrix)``; ``None`` for empty groups.

    ``members`` lists every group's members one group after the other.
    """
    starts = np.concatenate([[0], np.cumsum(lengths)[:-1]]).astype(np.intp)
    plan: _Plan = []
    for length in np.unique(lengths):
        ids = np.flatnonzero(lengths == length)
        idx = members[starts[ids, None] + np.arange(length)] if length else None
        plan.append((ids, idx))
    return plan


def _run(
    plan: _Plan, table: npt.NDArray[np.uint8], out: npt.NDArray[np.uint8], op: np.ufunc
) -> None:
    """``out[g] = op.reduce(table[members of g])``, many groups per numpy call."""
    for ids, idx in plan:
        if idx is None:
            out[ids] = op.identity & 0xFF  # AND of nothing is all True, OR of nothing False
            continue
        step = max(1, _CHUNK_BYTES // (idx.shape[1] * max(1, table.shape[1])))
        for s0 in range(0, len(ids), step):
            out[ids[s0 : s0 + step]] = op.reduce(table[idx[s0 : s0 + step]], axis=1)


class RuleSet:
    """Several rules compiled once for fast repeated evaluation (scoring, acting).

    Each used feature row is bit-packed together with its negation; a clause is the bitwise
    AND of its literal rows and a rule the bitwise OR of its clause rows, computed for all
    clauses (rules) of one length per numpy call. Clauses shared between rules are computed
    once, which matters for trees grown on nested feature prefixes.
    """

    def __init__(self, dnfs: Sequence[DNF]) -> None:
        self.rules = list(dnfs)
        clause_index: dict[Clause, int] = {}
        rule_members: list[int] = []
        for d in self.rules:
            rule_members.extend(clause_index.setdefault(c, len(clause_index)) for c in d.clauses)
        clauses = list(clause_index)
        lengths = np.fromiter(map(len, clauses), dtype=np.intp, count=len(clauses))
        flat = np.fromiter(
            chain.from_iterable(chain.from_iterable(clauses)),
            dtype=np.intp,
            count=2 * int(lengths.sum()),
        ).reshape(-1, 2)
        self.used: npt.NDArray[np.intp] = np.unique(flat[:, 0])
        u = len(self.used)
        literal_rows = np.searchsorted(self.used, flat[:, 0]) + u * (1 - flat[:, 1])
        self._n_clauses = len(clauses)
        self._clause_plan = _plan(lengths, literal_rows.astype(np.intp))
        n_clauses = np.fromiter((d.num_clauses for d in self.rules), dtype=np.intp)
        self._rule_plan = _plan(n_clauses, np.array(rule_members, dtype=np.intp))

    def evaluate_feature_major(
        self, F: np.ndarray, features: Sequence[int] | None = None
    ) -> BoolArray:
        """Every rule on every column of a feature-major ``(m, n)`` matrix: ``(K, n)`` bool.

        With ``features`` (sorted), row ``i`` of ``F`` holds feature ``features[i]``, so a
        caller can pass just the rows the rules read.
        """
        F = np.asarray(F)
        if F.ndim != 2:
            raise ValueError(f"feature-major matrix must be 2-D (features, items), got {F.shape}")
        m, n = F.shape
        if features is None:
            if len(self.used) and self.used[-1] >= m:
                raise ValueError(
                    f"a rule reads feature {self.used[-1]} but only {m} features were given"
                )
            rows = self.used
        else:
            have = np.asarray(features, dtype=np.intp)
            if len(have) != m:
                raise ValueError(f"{len(have)} feature ids given for {m} rows")
            rows = np.searchsorted(have, self.used)
            if len(self.used) and (
                m == 0 or not np.array_equal(have[np.minimum(rows, m - 1)], self.used)
            ):
                raise ValueError("the rows given do not include every feature the rules read")
        packed = np.packbits(np.asarray(F[rows], dtype=np.bool_), axis=1)
        nb = packed.shape[1]
        literals = np.concatenate([packed, ~packed])  # rows of (j, True), then of (j, False)
        masks = np.empty((self._n_clauses, nb), dtype=np.uint8)
        _run(self._clause_plan, literals, masks, np.bitwise_and)
        out = np.empty((len(self.rules), nb), dtype=np.uint8)
        _run(self._rule_plan, masks, out, np.bitwise_or)
        return np.unpackbits(out, axis=1, count=n).view(np.bool_)

    def evaluate(self, X: np.ndarray, features: Sequence[int] | None = None) -> BoolArray:
        """Every rule on every row of ``X`` ``(n, m)``: ``(n, K)`` bool (``features``: as above,
        for the columns of ``X``)."""
        X = np.asarray(X)
        if X.ndim != 2:
            raise ValueError(f"X must be a 2-D (examples, features) matrix, got shape {X.shape}")
        return self.evaluate_feature_major(X.T, features).T


def evaluate_feature_major(dnfs: Sequence[DNF], F: np.ndarray) -> BoolArray:
    """Every rule on every column of a feature-major ``(m, n)`` matrix, shape ``(K, n)``."""
    return RuleSet(dnfs).evaluate_feature_major(F)


def evaluate_many(dnfs: Sequence[DNF], X: np.ndarray) -> BoolArray:
    """Predictions of every rule on every row of ``X`` ``(n, m)``, shape ``(n, K)``."""
    return RuleSet(dnfs).evaluate(X)
