"""Policies as disjunctions of conjunctions of feature literals (Section 3.2).

A :class:`DNF` is kept in a canonical form so that two syntactically equal rules compare and hash
equal whatever order a tree produced them in: literals are deduplicated and sorted inside each
clause, clauses that contain both a feature and its negation are dropped (they never hold),
and the remaining clauses are deduplicated and sorted. No further logical simplification is
done, so :meth:`DNF.complexity` still measures the rule the learner proposed.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from twolip.errors import ModelFileError

Literal = tuple[int, bool]
"""``(feature index, polarity)``: polarity True means the feature must hold, False negated."""
Clause = tuple[Literal, ...]
BoolArray = npt.NDArray[np.bool_]


def _canonical(clauses: Sequence[Sequence[Literal]]) -> tuple[Clause, ...]:
    out: set[Clause] = set()
    for clause in clauses:
        lits = sorted({(int(j), bool(p)) for j, p in clause})
        pos = {j for j, p in lits if p}
        if any(not p and j in pos for j, p in lits):
            continue
        out.add(tuple(lits))
    return tuple(sorted(out))


@dataclass(frozen=True)
class DNF:
    """``OR`` over clauses of ``AND`` over literals; no clauses is False, an empty clause True."""

    clauses: tuple[Clause, ...]

    def __post_init__(self) -> None:
        for clause in self.clauses:
            for lit in clause:
                if (
                    len(lit) != 2
                    or not isinstance(lit[0], int | np.integer)
                    or isinstance(lit[0], bool)
                    or lit[0] < 0
                    or not isinstance(lit[1], bool | np.bool_)
                ):
                    raise ValueError(
                        f"a literal must be (feature index >= 0, bool polarity), got {lit!r}"
                    )
        object.__setattr__(self, "clauses", _canonical(self.clauses))

    # ------------------------------------------------------------------ structure
    @property
    def features(self) -> tuple[int, ...]:
        """Sorted feature indices the rule reads."""
        return tuple(sorted({j for clause in self.clauses for j, _ in clause}))

    @property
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

    def _evaluate(self, column: Callable[[int], BoolArray], shape: tuple[int, ...]) -> BoolArray:
        out = np.zeros(shape, dtype=np.bool_)
        for clause in self.clauses:
            out |= _clause_mask(clause, column, shape)
        return out

    def evaluate(self, X: np.ndarray) -> BoolArray:
        """Truth value on every row of a Boolean ``(n, m)`` matrix, shape ``(n,)``."""
        X = np.asarray(X)
        if X.ndim != 2:
            raise ValueError(f"X must be a 2-D (examples, features) matrix, got shape {X.shape}")
        self._check_width(X.shape[1])
        return self._evaluate(lambda j: X[:, j].astype(np.bool_, copy=False), (X.shape[0],))

    def evaluate_masks(self, F: np.ndarray) -> BoolArray:
        """Truth value on every cell of one state's feature masks ``F`` ``(m, H, W)`` -> ``(H, W)``.

        Only the rows of ``F`` for :attr:`features` are read.
        """
        F = np.asarray(F)
        if F.ndim != 3:
            raise ValueError(f"feature masks must have shape (m, H, W), got {F.shape}")
        self._check_width(F.shape[0])
        return self._evaluate(lambda j: F[j].astype(np.bool_, copy=False), F.shape[1:])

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


def _clause_mask(
    clause: Clause, column: Callable[[int], BoolArray], shape: tuple[int, ...]
) -> BoolArray:
    out = np.ones(shape, dtype=np.bool_)
    for j, polarity in clause:
        if polarity:
            out &= column(j)
        else:
            out &= ~column(j)
    return out


def evaluate_many(dnfs: Sequence[DNF], X: np.ndarray) -> BoolArray:
    """Predictions of every rule on every row, shape ``(n, K)``.

    Clauses shared between rules (common among trees grown from nested feature prefixes) are
    evaluated once.
    """
    X = np.asarray(X)
    if X.ndim != 2:
        raise ValueError(f"X must be a 2-D (examples, features) matrix, got shape {X.shape}")
    n, m = X.shape
    for d in dnfs:
        d._check_width(m)
    Xb = np.asfortranarray(X, dtype=np.bool_)

    def column(j: int) -> BoolArray:
        return Xb[:, j]

    uses = Counter(c for d in dnfs for c in d.clauses)
    cache: dict[Clause, BoolArray] = {}
    out = np.zeros((n, len(dnfs)), dtype=np.bool_, order="F")
    for k, d in enumerate(dnfs):
        col = out[:, k]
        for clause in d.clauses:
            mask = cache.get(clause)
            if mask is None:
                mask = _clause_mask(clause, column, (n,))
                if uses[clause] > 1:
                    cache[clause] = mask
            col |= mask
    return out
