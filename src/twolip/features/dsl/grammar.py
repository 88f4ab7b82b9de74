"""The oracle DSL of Logical Program Policies (Silver et al. 2020): the grammar and its enumeration.

A program answers "is this click good?" for a state ``s`` and a click ``a``. It either looks at the
clicked cell (``at_action_cell``) or at the first cell holding a value (``at_cell_with_value``, which
ignores the click), and runs a *local program* there: ``cell_is_value``, ``shifted`` by a direction,
or ``scanning`` along a direction until a true or a false condition holds. Values are the task's
tokens plus None, which matches out-of-bounds cells.

Semantics, grammar, probabilities and enumeration order follow ``dsl.py`` and ``grammar_utils.py``
of tomsilver/policies_logic_programs (the newer programmatic-policy-learning ``grid_v1`` and
``grammar_based_generator`` are the same):

- PCFG: START -> at_cell_with_value(VALUE, LP) | at_action_cell(LP), 1/2 each;
  LP -> CONDITION | shifted(DIRECTION, CONDITION), 1/2 each;
  CONDITION -> cell_is_value(VALUE) | scanning(DIRECTION, LP, LP), 1/2 each;
  DIRECTION -> (P, 0) | (0, P) | (N, 0) | (0, N) | (P, P) | (N, P) | (P, N) | (N, N), 1/8 each,
  where P is 1 with probability 0.99 or P+1 with 0.01 (N likewise, negative); so a unit diagonal
  costs 0.99 twice, an axis direction once, and longer steps exist with tiny priors;
  VALUE uniform over the tokens, then None last.
- Enumeration is the original's best-first search over leftmost derivations: a heap of partial
  programs keyed by (accumulated -log prob, insertion counter), children tried in production
  order, and a program yielded as soon as it is completed (its parent's pop). Every program ends
  with a VALUE choice, so yields are in non-increasing prior; ties fall to the heap's insertion
  order, which we reproduce exactly, floating-point sums included.

Program text is our own canonical syntax (``at_action_cell(shifted((0, 1), cell_is_value('x')))``),
parsed without evaluation.
"""

from __future__ import annotations

import heapq
from collections.abc import Iterator, Sequence
from functools import cache, lru_cache

import numpy as np

from twolip.errors import InvalidSettingsError
from twolip.features.dsl.syntax import (
    AnyMirror,
    AnyRotation,
    AnySymmetry,
    AtActionCell,
    AtCellWithValue,
    BaseRoot,
    Both,
    CellIsValue,
    Condition,
    CountAlong,
    CountAround,
    Direction,
    EvenCount,
    LocalProgram,
    NearestOf,
    Pattern,
    Program,
    Root,
    Scanning,
    Shifted,
    Value,
    format_tree,
    value_list,
)

# ---------------------------------------------------------------------------------- the grammar
_START, _LP, _COND, _DIR, _POS, _NEG, _VALUE, _KIND, _COUNTING, _COUNT, _ALONG = range(11)
"""The LPP grammar's symbols, then four that only the counting conditions use (the
enumeration never reaches them): a count in place of ``cell_is_value`` (_KIND: a count
around the cell or of the board, or a count along a line), which one (_COUNTING: around,
nearest, even_count, beside), a count of 0-8 cells (_COUNT), and along a line, an exact count or
an even one (_ALONG)."""

_DIR_RHS: tuple[tuple[int, ...], ...] = (
    (_POS,),  # (P, 0)
    (_POS,),  # (0, P)
    (_NEG,),  # (N, 0)
    (_NEG,),  # (0, N)
    (_POS, _POS),
    (_NEG, _POS),
    (_POS, _NEG),
    (_NEG, _NEG),
)
_DIR_SHAPES: tuple[tuple[int, int], ...] = ((1, 0), (0, 1), (-1, 0), (0, -1))
"""Sign pattern of the four axis productions; the diagonal ones take their signs from P/N."""


Rules = dict[int, tuple[tuple[tuple[int, ...], float], ...]]


COUNTING_PROBABILITY = 0.01
"""The prior's probability of a counting condition (around, beside, nearest, even_count) where a
plain ``cell_is_value`` could stand: how much more a test that summarizes many cells costs
than one that looks at one (chosen with the default strategies, ``studies/``)."""
LINE_PROBABILITY = 0.01
"""The prior's probability of a count along a line (along, even_along) where a plain
``cell_is_value`` could stand, apart from the other counting conditions'
(``studies/results/line_counts.md``)."""
NEAREST_SHARE = 0.002
"""Of the counting conditions' prior, the share of ``nearest`` (``around`` and ``even_count``
split the rest): a comparison of every cell of a kind costs more than a count of them, and
more than a relation at a fixed offset, which it would otherwise stand in for where the
demonstrations show only near pairs (the knight's coin is also the nearest)."""


@cache
def _rules(
    n_values: int, counting: float = 0.5, nearest: float = 1.0 / 3, line: float = 0.5
) -> Rules:
    """Per symbol: (right-hand-side nonterminals, -log prob) for each production, in order.

    Costs come from ``np.log`` of the probability list, as the original computes them, so that
    sums (and therefore heap ties) match it bit for bit.
    """
    table: dict[int, tuple[list[tuple[int, ...]], list[float]]] = {
        _START: ([(_VALUE, _LP), (_LP,)], [0.5, 0.5]),
        _LP: ([(_COND,), (_DIR, _COND)], [0.5, 0.5]),
        _COND: ([(_VALUE,), (_DIR, _LP, _LP)], [0.5, 0.5]),
        _DIR: (list(_DIR_RHS), [1.0 / 8] * 8),
        _POS: ([(), (_POS,)], [0.99, 0.01]),
        _NEG: ([(), (_NEG,)], [0.99, 0.01]),
        _VALUE: ([()] * n_values, [1.0 / n_values] * n_values),
        _KIND: ([(), (), ()], [1.0 - counting, counting, line]),
        _COUNTING: (
            [(), (), (), ()],
            [(1 - nearest) / 2, nearest, (1 - nearest) / 2, (1 - nearest) / 2],
        ),
        _COUNT: ([()] * 9, [1.0 / 9] * 9),
        _ALONG: ([(), ()], [0.5, 0.5]),
    }
    rules: Rules = {}
    for sym, (rhs, probs) in table.items():
        costs = -np.log(np.array(probs, dtype=np.float64))
        rules[sym] = tuple(zip(rhs, (float(c) for c in costs), strict=True))
    return rules


class _Builder:
    """Rebuilds a syntax tree from its leftmost derivation (production indices in order)."""

    def __init__(self, choices: Sequence[int], values: Sequence[Value]) -> None:
        self._it = iter(choices)
        self._values = values

    def root(self) -> BaseRoot:
        if next(self._it) == 0:
            value = self._values[next(self._it)]
            return AtCellWithValue(value, self.local())
        return AtActionCell(self.local())

    def local(self) -> LocalProgram:
        if next(self._it) == 0:
            return self.condition()
        direction = self.direction()
        return Shifted(direction, self.condition())

    def condition(self) -> Condition:
        if next(self._it) == 0:
            return CellIsValue(self._values[next(self._it)])
        direction = self.direction()
        true_lp = self.local()
        return Scanning(direction, true_lp, self.local())

    def direction(self) -> Direction:
        i = next(self._it)
        if i < 4:
            mag = self.magnitude()
            sr, sc = _DIR_SHAPES[i]
            return (sr * mag, sc * mag)
        row = self.magnitude() * (1 if i in (4, 6) else -1)
        return (row, self.magnitude() * (1 if i in (4, 5) else -1))

    def magnitude(self) -> int:
        mag = 1
        while next(self._it) == 1:
            mag += 1
        return mag


def _derivation(tree: BaseRoot, values: Sequence[Value]) -> Iterator[tuple[int, int]]:
    """The leftmost derivation of ``tree`` as (symbol, production index), the builder's inverse."""
    index = {v: i for i, v in enumerate(values)}

    def magnitude(sym: int, k: int) -> Iterator[tuple[int, int]]:
        for _ in range(abs(k) - 1):
            yield sym, 1
        yield sym, 0

    def direction(d: Direction) -> Iterator[tuple[int, int]]:
        r, c = d
        if c == 0 or r == 0:
            i = _DIR_SHAPES.index((int(np.sign(r)), int(np.sign(c))))
            yield _DIR, i
            yield from magnitude(_DIR_RHS[i][0], r or c)
            return
        i = {(1, 1): 4, (-1, 1): 5, (1, -1): 6, (-1, -1): 7}[(int(np.sign(r)), int(np.sign(c)))]
        yield _DIR, i
        yield from magnitude(_POS if r > 0 else _NEG, r)
        yield from magnitude(_POS if c > 0 else _NEG, c)

    def local(node: LocalProgram) -> Iterator[tuple[int, int]]:
        if isinstance(node, Shifted):
            yield _LP, 1
            yield from direction(node.direction)
            yield from condition(node.condition)
        else:
            yield _LP, 0
            yield from condition(node)

    def condition(node: Condition) -> Iterator[tuple[int, int]]:
        if isinstance(node, CellIsValue):
            yield _COND, 0
            yield _VALUE, index[node.value]
        elif isinstance(node, CountAround | NearestOf | EvenCount):
            yield _COND, 0
            yield _KIND, 1
            if isinstance(node, CountAround):
                kind = 3 if node.beside else 0
            else:
                kind = 1 if isinstance(node, NearestOf) else 2
            yield _COUNTING, kind
            yield _VALUE, index[node.value]
            if isinstance(node, CountAround):
                yield _COUNT, node.count
            elif isinstance(node, NearestOf):
                yield _VALUE, index[node.anchor]
        elif isinstance(node, CountAlong):
            yield _COND, 0
            yield _KIND, 2
            yield _ALONG, 0 if node.count is None else 1
            yield from direction(node.direction)
            yield _VALUE, index[node.value]
            if node.count is not None:
                yield _COUNT, node.count
        else:
            yield _COND, 1
            yield from direction(node.direction)
            yield from local(node.true_condition)
            yield from local(node.false_condition)

    if isinstance(tree, AtCellWithValue):
        yield _START, 0
        yield _VALUE, index[tree.value]
    else:
        yield _START, 1
    yield from local(tree.local_program)


SYMMETRY_LOG_PRIOR = float(np.log(0.5))
"""What ``any_rotation`` or ``any_mirror`` adds to its program's log prior: one more binary
choice (take the symmetric union or not), as if START -> any_rotation(START) | START were a
production of 1/2 each. The LPP grammar has no such production, so its enumeration (the
oracle's programs) is untouched."""


BOTH_LOG_PRIOR = float(np.log(0.5))
"""What ``both`` adds to the log priors of its two programs: one more binary choice, as if
START -> both(BASE, BASE) | BASE were a production of 1/2 each (LPP's grammar has none)."""

NEGATION_LOG_PRIOR = float(np.log(0.5))
"""What negating the second program of a ``both`` adds: one more binary choice (``both(P, Q)``
or ``both(P, not Q)``)."""


PATTERN_PART_LOG_PRIOR = float(np.log(0.5))
"""What each part of a ``pattern`` beyond the first adds to the mean of its parts' log priors:
a shape of two or three cells costs about what one of its tests costs, a little more per cell."""


def log_prior_of(tree: Root, values: Sequence[Value]) -> float:
    """Sum of production costs in derivation order: the same float the enumerator computes
    (plus :data:`SYMMETRY_LOG_PRIOR` for ``any_rotation`` and ``any_mirror``, and
    :data:`BOTH_LOG_PRIOR` and both programs' for ``both``, and :data:`NEGATION_LOG_PRIOR` for
    ``both(P, not Q)``). Remembered per tree and prices (a study may set the module's prices):
    the program families build thousands of programs from the same few hundred parts."""
    prices = (
        COUNTING_PROBABILITY,
        NEAREST_SHARE,
        LINE_PROBABILITY,
        SYMMETRY_LOG_PRIOR,
        PATTERN_PART_LOG_PRIOR,
        BOTH_LOG_PRIOR,
        NEGATION_LOG_PRIOR,
    )
    return _log_prior(tree, tuple(values), prices)


@lru_cache(maxsize=1 << 16)
def _log_prior(tree: Root, values: tuple[Value, ...], prices: tuple[float, ...]) -> float:
    del prices  # part of the cache's key only: the module-level prices are read below
    if isinstance(tree, AnyRotation | AnyMirror | AnySymmetry):
        return log_prior_of(tree.program, values) + SYMMETRY_LOG_PRIOR
    if isinstance(tree, Pattern):
        parts = [log_prior_of(p, values) for p in tree.parts]
        return sum(parts) / len(parts) + PATTERN_PART_LOG_PRIOR * (len(parts) - 1)
    if isinstance(tree, Both):
        first, second = log_prior_of(tree.first, values), log_prior_of(tree.second, values)
        return first + second + BOTH_LOG_PRIOR + (NEGATION_LOG_PRIOR if tree.negated else 0.0)
    rules = _rules(len(values), COUNTING_PROBABILITY, NEAREST_SHARE, LINE_PROBABILITY)
    total = 0.0
    for sym, i in _derivation(tree, values):
        total = total + rules[sym][i][1]
    return -total


# ---------------------------------------------------------------------------------- enumeration
def _derivations(n_values: int) -> Iterator[tuple[tuple[int, ...], float]]:
    """Complete leftmost derivations best-first, in the original generator's exact order."""
    rules = _rules(n_values)
    heap: list[tuple[float, int, tuple[int, ...], tuple[int, ...]]] = [(0.0, 0, (), (_START,))]
    counter = 1
    while heap:
        priority, _, choices, pending = heapq.heappop(heap)
        rest = pending[1:]
        for i, (rhs, cost) in enumerate(rules[pending[0]]):
            child_priority = priority + cost
            child_pending = rhs + rest
            if child_pending:
                heapq.heappush(heap, (child_priority, counter, (*choices, i), child_pending))
                counter += 1
            else:
                yield (*choices, i), -child_priority


@cache
def _enumerate(values: tuple[Value, ...], n: int) -> tuple[Program, ...]:
    out: list[Program] = []
    for choices, log_prior in _derivations(len(values)):
        if len(out) >= n:
            break
        tree = _Builder(choices, values).root()
        out.append(Program(format_tree(tree), log_prior, tree))
    return tuple(out)


def enumerate_programs(tokens: Sequence[str], n: int) -> list[Program]:
    """The first ``n`` programs of the grammar over ``tokens`` (plus None), best-first by prior.

    Deterministic: the original's order, ties broken by heap insertion order (see the module doc).
    The order of ``tokens`` matters for ties; see :attr:`twolip.games.Game.dsl_values`.
    """
    if n < 0:
        raise InvalidSettingsError(f"n must be >= 0, got {n}")
    return list(_enumerate(value_list(tokens), n))
