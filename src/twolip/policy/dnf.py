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
        # Trees give plain (int, bool) tuples; anything else takes the slow, checked path.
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

    def __hash__(self) -> int:
        # Rules from unpruned trees can hold 10^5 literals; hash them once.
        h: int | None = self.__dict__.get("_hash")
        if h is None:
            h = self.__dict__["_hash"] = hash(self.clauses)
        return h

    # ------------------------------------------------------------------ structure
    @cached_property
    def features(self) -> tuple[int, ...]:
        """Sorted feature indices the rule reads."""
        return tuple(sorted({j for clause in self.clauses for j, _ in clause}))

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

    def to_str(self, names: Sequence[str]) -> str:
        """Readable logic, e.g. ``(f1 and not f2) or (f3)``; ``False`` and ``True`` for constants."""
        if not self.clauses:
            return "False"
        if self.clauses == ((),):
            return "True"
        self._check_width(len(names))
        parts = []
        for clause in self.clauses:
            lits = [names[j] if p else f"not {names[j]}" for j, p in clause]
            parts.append("(" + (" and ".join(lits) if lits else "True") + ")")
        return " or ".join(parts)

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
"""Bound on the temporary gathered at once by :func:`evaluate_feature_major`."""


def evaluate_feature_major(dnfs: Sequence[DNF], F: np.ndarray) -> BoolArray:
    """Predictions of every rule on every column of a feature-major ``(m, n)`` matrix: ``(K, n)``.

    Each used feature row is bit-packed once together with its negation; a clause is then the
    bitwise AND of its literal rows and a rule the bitwise OR of its clause rows, both done for
    many clauses (rules) per numpy call. Clauses shared between rules are computed once.
    """
    F = np.asarray(F)
    if F.ndim != 2:
        raise ValueError(f"feature-major matrix must be 2-D (features, items), got {F.shape}")
    m, n = F.shape
    for d in dnfs:
        d._check_width(m)
    used = sorted({j for d in dnfs for j in d.features})
    local = {j: i for i, j in enumerate(used)}
    u = len(used)
    packed = np.packbits(np.asarray(F[used], dtype=np.bool_).reshape(u, n), axis=1)
    nb = packed.shape[1]
    ones = np.full((1, nb), 0xFF, dtype=np.uint8)
    rows = np.concatenate([packed, ~packed, ones])  # rows of (j, True), of (j, False), all-True

    clause_index: dict[Clause, int] = {}
    for d in dnfs:
        for c in d.clauses:
            clause_index.setdefault(c, len(clause_index))
    literal_rows = [[local[j] if p else u + local[j] for j, p in c] for c in clause_index]
    masks = _reduce_groups(rows, literal_rows, 2 * u, np.bitwise_and)
    masks = np.concatenate([masks, np.zeros((1, nb), dtype=np.uint8)])  # all-False padding
    clause_rows = [[clause_index[c] for c in d.clauses] for d in dnfs]
    out = _reduce_groups(masks, clause_rows, len(clause_index), np.bitwise_or)
    return np.unpackbits(out, axis=1, count=n).view(np.bool_)


def _reduce_groups(
    table: npt.NDArray[np.uint8], groups: list[list[int]], neutral: int, op: np.ufunc
) -> npt.NDArray[np.uint8]:
    """``op.reduce(table[g])`` for every group ``g`` of row indices, many groups per numpy call.

    Groups of equal length are stacked into one index matrix (so nothing is padded); an empty
    group gives row ``neutral`` (all ones for AND, all zeros for OR).
    """
    out = np.empty((len(groups), table.shape[1]), dtype=np.uint8)
    by_len: dict[int, list[int]] = {}
    for g, members in enumerate(groups):
        by_len.setdefault(len(members), []).append(g)
    for length, gs in by_len.items():
        if length == 0:
            out[gs] = table[neutral]
            continue
        idx = np.array([groups[g] for g in gs], dtype=np.intp)
        step = max(1, _CHUNK_BYTES // (length * max(1, table.shape[1])))
        for s0 in range(0, len(gs), step):
            out[gs[s0 : s0 + step]] = op.reduce(table[idx[s0 : s0 + step]], axis=1)
    return out


def evaluate_many(dnfs: Sequence[DNF], X: np.ndarray) -> BoolArray:
    """Predictions of every rule on every row of ``X`` ``(n, m)``, shape ``(n, K)``."""
    X = np.asarray(X)
    if X.ndim != 2:
        raise ValueError(f"X must be a 2-D (examples, features) matrix, got shape {X.shape}")
    return evaluate_feature_major(dnfs, X.T).T
