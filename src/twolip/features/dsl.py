"""The oracle DSL of Logical Program Policies (Silver et al. 2020): grammar, enumeration, evaluation.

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

import ast
import heapq
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from functools import cache
from typing import Any

import numpy as np
import numpy.typing as npt

from twolip.errors import FeatureFileError
from twolip.features.dsl_eval import (
    SCAN_TIMEOUT,
    CellGroup,
    Group,
    MaskPlan,
    ScanGroup,
    ShiftGroup,
)

Value = str | None
Direction = tuple[int, int]

MAX_STEP = 64
"""Largest direction component accepted by the parser (grids are at most 64 wide)."""

LPP_OBJECT_TYPES: dict[str, tuple[str, ...]] = {
    "TwoPileNim": ("empty", "token"),
    "CheckmateTactic": (
        "empty",
        "highlighted_white_queen",
        "black_king",
        "highlighted_white_king",
        "white_king",
        "white_queen",
    ),
    "StopTheFall": (
        "empty",
        "falling_token",
        "red_token",
        "static_token",
        "advance_token",
        "drawn_token",
    ),
    "Chase": (
        "empty",
        "target",
        "agent",
        "wall",
        "drawn",
        "left_arrow",
        "right_arrow",
        "up_arrow",
        "down_arrow",
    ),
    "ReachForTheStar": ("empty", "agent", "star", "drawn", "left_arrow", "right_arrow"),
}
"""The original's VALUE list per task (``env_settings.get_object_types``, None omitted).

Pass one of these to :func:`enumerate_programs` to reproduce the original order exactly: it
differs from the games' token order for Chase and ReachForTheStar, and CheckmateTactic lacks
``highlighted_black_king``.
"""


# ---------------------------------------------------------------------------------- syntax trees
@dataclass(frozen=True, slots=True)
class CellIsValue:
    value: Value


@dataclass(frozen=True, slots=True)
class Shifted:
    direction: Direction
    condition: Condition


@dataclass(frozen=True, slots=True)
class Scanning:
    direction: Direction
    true_condition: LocalProgram
    false_condition: LocalProgram


@dataclass(frozen=True, slots=True)
class AtCellWithValue:
    value: Value
    local_program: LocalProgram


@dataclass(frozen=True, slots=True)
class AtActionCell:
    local_program: LocalProgram


Condition = CellIsValue | Scanning
LocalProgram = CellIsValue | Scanning | Shifted
Root = AtCellWithValue | AtActionCell


@dataclass(frozen=True)
class Program:
    """One DSL program: canonical text, PCFG log prior and syntax tree."""

    text: str
    log_prior: float
    tree: Root

    def __str__(self) -> str:
        return self.text


def _fmt_value(value: Value) -> str:
    return "None" if value is None else repr(value)


def _fmt(node: Root | LocalProgram) -> str:
    if isinstance(node, CellIsValue):
        return f"cell_is_value({_fmt_value(node.value)})"
    if isinstance(node, Shifted):
        return f"shifted({node.direction}, {_fmt(node.condition)})"
    if isinstance(node, Scanning):
        t, f = _fmt(node.true_condition), _fmt(node.false_condition)
        return f"scanning({node.direction}, {t}, {f})"
    if isinstance(node, AtCellWithValue):
        return f"at_cell_with_value({_fmt_value(node.value)}, {_fmt(node.local_program)})"
    return f"at_action_cell({_fmt(node.local_program)})"


# ---------------------------------------------------------------------------------- the grammar
_START, _LP, _COND, _DIR, _POS, _NEG, _VALUE = range(7)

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


@cache
def _rules(n_values: int) -> Rules:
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
    }
    rules: Rules = {}
    for sym, (rhs, probs) in table.items():
        costs = -np.log(np.array(probs, dtype=np.float64))
        rules[sym] = tuple(zip(rhs, (float(c) for c in costs), strict=True))
    return rules


def _value_list(tokens: Sequence[str]) -> tuple[Value, ...]:
    toks = tuple(tokens)
    if not toks or any(not isinstance(t, str) for t in toks) or len(set(toks)) != len(toks):
        raise ValueError(f"tokens must be distinct strings (at least one), got {toks!r}")
    return (*toks, None)


class _Builder:
    """Rebuilds a syntax tree from its leftmost derivation (production indices in order)."""

    def __init__(self, choices: Sequence[int], values: Sequence[Value]) -> None:
        self._it = iter(choices)
        self._values = values

    def root(self) -> Root:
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


def _derivation(tree: Root, values: Sequence[Value]) -> Iterator[tuple[int, int]]:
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


def _log_prior(tree: Root, values: Sequence[Value]) -> float:
    """Sum of production costs in derivation order: the same float the enumerator computes."""
    rules = _rules(len(values))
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
        out.append(Program(_fmt(tree), log_prior, tree))
    return tuple(out)


def enumerate_programs(tokens: Sequence[str], n: int) -> list[Program]:
    """The first ``n`` programs of the grammar over ``tokens`` (plus None), best-first by prior.

    Deterministic: the original's order, ties broken by heap insertion order (see the module doc).
    The order of ``tokens`` matters for ties; see :data:`LPP_OBJECT_TYPES`.
    """
    if n < 0:
        raise ValueError(f"n must be >= 0, got {n}")
    return list(_enumerate(_value_list(tokens), n))


# ---------------------------------------------------------------------------------- parsing
class _Parser:
    def __init__(self, text: str, values: tuple[Value, ...]) -> None:
        self.text = text
        self.values = values

    def error(self, why: str) -> FeatureFileError:
        return FeatureFileError(f"bad DSL program {self.text!r}: {why}")

    def call(self, node: ast.expr, names: tuple[str, ...]) -> tuple[str, list[ast.expr]]:
        if not (isinstance(node, ast.Call) and isinstance(node.func, ast.Name)):
            raise self.error(f"expected a call to one of {', '.join(names)}")
        name = node.func.id
        if name not in names:
            raise self.error(f"{name!r} is not allowed here; expected one of {', '.join(names)}")
        if node.keywords:
            raise self.error(f"{name} takes positional arguments only")
        arity = {"at_cell_with_value": 2, "at_action_cell": 1, "shifted": 2, "cell_is_value": 1}
        want = arity.get(name, 3)
        if len(node.args) != want:
            raise self.error(f"{name} takes {want} argument(s), got {len(node.args)}")
        return name, list(node.args)

    def root(self, node: ast.expr) -> Root:
        name, args = self.call(node, ("at_action_cell", "at_cell_with_value"))
        if name == "at_action_cell":
            return AtActionCell(self.local(args[0]))
        return AtCellWithValue(self.value(args[0]), self.local(args[1]))

    def local(self, node: ast.expr) -> LocalProgram:
        name, args = self.call(node, ("cell_is_value", "scanning", "shifted"))
        if name == "shifted":
            return Shifted(self.direction(args[0]), self.condition(args[1]))
        return self.condition(node)

    def condition(self, node: ast.expr) -> Condition:
        name, args = self.call(node, ("cell_is_value", "scanning"))
        if name == "cell_is_value":
            return CellIsValue(self.value(args[0]))
        return Scanning(self.direction(args[0]), self.local(args[1]), self.local(args[2]))

    def value(self, node: ast.expr) -> Value:
        if (
            isinstance(node, ast.Constant)
            and (node.value is None or isinstance(node.value, str))
            and node.value in self.values
        ):
            value: Value = node.value
            return value
        shown = ast.unparse(node)
        allowed = ", ".join(_fmt_value(v) for v in self.values)
        raise self.error(f"unknown value {shown}; expected one of {allowed}")

    def integer(self, node: ast.expr) -> int:
        sign = 1
        if isinstance(node, ast.UnaryOp) and isinstance(node.op, ast.USub | ast.UAdd):
            sign = -1 if isinstance(node.op, ast.USub) else 1
            node = node.operand
        if (
            isinstance(node, ast.Constant)
            and isinstance(node.value, int)
            and not isinstance(node.value, bool)
        ):
            return sign * node.value
        raise self.error(f"expected an integer direction component, got {ast.unparse(node)}")

    def direction(self, node: ast.expr) -> Direction:
        if not (isinstance(node, ast.Tuple) and len(node.elts) == 2):
            raise self.error(f"expected a direction (row, col), got {ast.unparse(node)}")
        d = (self.integer(node.elts[0]), self.integer(node.elts[1]))
        if d == (0, 0) or max(abs(d[0]), abs(d[1])) > MAX_STEP:
            raise self.error(f"direction {d} must be nonzero with components within ±{MAX_STEP}")
        return d


def program_from_tree(tree: Root, tokens: Sequence[str]) -> Program:
    """The :class:`Program` of a hand-built syntax tree (its text and prior computed)."""
    values = _value_list(tokens)
    bad = [v for v in _values_of(tree) if v not in values]
    if bad:
        raise FeatureFileError(f"value {bad[0]!r} is not one of the tokens {', '.join(tokens)}")
    return Program(_fmt(tree), _log_prior(tree, values), tree)


def parse_program(text: str, tokens: Sequence[str]) -> Program:
    """Parse canonical program text (the inverse of :attr:`Program.text`); never evaluates it.

    Raises :class:`FeatureFileError` on text outside the grammar or a value not in ``tokens``.
    """
    values = _value_list(tokens)
    if not isinstance(text, str):
        raise FeatureFileError(f"bad DSL program {text!r}: expected a string")
    parser = _Parser(text, values)
    try:
        expr = ast.parse(text.strip(), mode="eval").body
    except (SyntaxError, ValueError, RecursionError, MemoryError) as exc:
        raise parser.error(f"not a valid expression ({type(exc).__name__})") from None
    try:
        tree = parser.root(expr)
    except RecursionError:
        raise parser.error("nested too deeply") from None
    return Program(_fmt(tree), _log_prior(tree, values), tree)


# ---------------------------------------------------------------------------------- reference
def evaluate_reference(program: Program, grid: Any, action: tuple[int, int]) -> bool:
    """Plain interpreter for one (state, click), mirroring the original primitives line by line.

    ``grid`` holds token strings. Slow; the tests and the benchmark compare
    :class:`ProgramEvaluator` against it.
    """
    obs = np.asarray(grid, dtype=object)
    tree = program.tree
    if isinstance(tree, AtActionCell):
        return _ref_local(tree.local_program, (int(action[0]), int(action[1])), obs)
    cell: tuple[int, int] | None = None
    if tree.value is not None:
        matches = np.argwhere(obs == tree.value)
        if len(matches):
            cell = (int(matches[0][0]), int(matches[0][1]))
    return _ref_local(tree.local_program, cell, obs)


def _out_of_bounds(cell: tuple[int, int], shape: tuple[int, ...]) -> bool:
    return cell[0] < 0 or cell[1] < 0 or cell[0] >= shape[0] or cell[1] >= shape[1]


def _ref_local(node: LocalProgram, cell: tuple[int, int] | None, obs: npt.NDArray[Any]) -> bool:
    if isinstance(node, CellIsValue):
        focus = None if cell is None or _out_of_bounds(cell, obs.shape) else obs[cell]
        return bool(focus == node.value)
    dr, dc = node.direction
    if isinstance(node, Shifted):
        return _ref_local(
            node.condition, None if cell is None else (cell[0] + dr, cell[1] + dc), obs
        )
    if cell is None:
        return False
    for _ in range(SCAN_TIMEOUT):
        cell = (cell[0] + dr, cell[1] + dc)
        if _ref_local(node.true_condition, cell, obs):
            return True
        if _ref_local(node.false_condition, cell, obs):
            return False
        if _out_of_bounds(cell, obs.shape):
            return False
    return False


# ---------------------------------------------------------------------------------- fast evaluation
class ProgramEvaluator:
    """Evaluates a fixed list of programs at every cell of a state, vectorized.

    Each distinct local program (across all programs) is one plane computed once per state, so
    shared subprograms cost nothing extra; see :mod:`twolip.features.dsl_eval`.
    """

    def __init__(self, programs: Sequence[Program], tokens: Sequence[str]) -> None:
        self.programs = tuple(programs)
        self.tokens = tuple(tokens)
        values = _value_list(self.tokens)
        code = {v: i for i, v in enumerate(values)}  # None -> len(tokens), the off-grid code
        try:
            self._plan = _compile(self.programs, code, len(self.tokens))
        except KeyError:  # a value outside the tokens: name the first program that uses one
            for p in self.programs:
                for node in _values_of(p.tree):
                    if node not in code:
                        raise FeatureFileError(
                            f"program {p.text!r} uses value {node!r}, not one of the tokens "
                            f"{', '.join(self.tokens)}"
                        ) from None
            raise

    def masks(self, codes: npt.NDArray[np.integer]) -> npt.NDArray[np.bool_]:
        """Boolean ``(n_programs, H, W)``: program ``i`` for the click at each cell of ``codes``."""
        return self._plan.masks(codes)


def _values_of(tree: Root | LocalProgram) -> Iterator[Value]:
    if isinstance(tree, CellIsValue | AtCellWithValue):
        yield tree.value
    if isinstance(tree, AtCellWithValue | AtActionCell):
        yield from _values_of(tree.local_program)
    elif isinstance(tree, Shifted):
        yield from _values_of(tree.condition)
    elif isinstance(tree, Scanning):
        yield from _values_of(tree.true_condition)
        yield from _values_of(tree.false_condition)


@dataclass
class _Slot:
    node: LocalProgram
    level: int
    need: tuple[int, int]
    none_value: bool
    children: tuple[int, ...]


def _compile(programs: Sequence[Program], code: dict[Value, int], n_tokens: int) -> MaskPlan:
    """Intern every local program, then lay slots out in groups of one level, kind and direction."""
    slots: list[_Slot] = []
    ids: dict[LocalProgram, int] = {}

    def intern(node: LocalProgram) -> int:
        found = ids.get(node)
        if found is not None:
            return found
        if isinstance(node, CellIsValue):
            slot = _Slot(node, 0, (0, 0), node.value is None, ())
        else:
            dr, dc = abs(node.direction[0]), abs(node.direction[1])
            if isinstance(node, Shifted):
                kids: tuple[int, ...] = (intern(node.condition),)
            else:
                kids = (intern(node.true_condition), intern(node.false_condition))
            level = 1 + max(slots[k].level for k in kids)
            need = (
                dr + max(slots[k].need[0] for k in kids),
                dc + max(slots[k].need[1] for k in kids),
            )
            # shifted(None) stays None; scanning from None is False
            none_value = slots[kids[0]].none_value if isinstance(node, Shifted) else False
            slot = _Slot(node, level, need, none_value, kids)
        ids[node] = len(slots)
        slots.append(slot)
        return ids[node]

    roots = [intern(p.tree.local_program) for p in programs]

    def group_key(i: int) -> tuple[int, int, tuple[int, int]]:
        node = slots[i].node
        if isinstance(node, CellIsValue):
            return (0, 0, (0, 0))
        return (slots[i].level, 1 if isinstance(node, Shifted) else 2, node.direction)

    order = sorted(range(len(slots)), key=lambda i: (group_key(i), i))
    new_id = np.empty(len(slots), dtype=np.intp)
    new_id[order] = np.arange(len(slots))

    groups: list[Group] = []
    start = 0
    while start < len(order):
        key = group_key(order[start])
        stop = start
        while stop < len(order) and group_key(order[stop]) == key:
            stop += 1
        members = [slots[i] for i in order[start:stop]]
        first = members[0].node
        if isinstance(first, CellIsValue):
            codes = [code[m.node.value] for m in members if isinstance(m.node, CellIsValue)]
            groups.append(CellGroup(start, stop, np.array(codes, dtype=np.int16)))
        elif isinstance(first, Shifted):
            kids = new_id[[m.children[0] for m in members]]
            groups.append(ShiftGroup(start, stop, first.direction, kids))
        else:
            assert isinstance(first, Scanning)
            t = new_id[[m.children[0] for m in members]]
            f = new_id[[m.children[1] for m in members]]
            groups.append(ScanGroup(start, stop, first.direction, t, f))
        start = stop

    is_action = [isinstance(p.tree, AtActionCell) for p in programs]
    act = [i for i, a in enumerate(is_action) if a]
    cell = [i for i, a in enumerate(is_action) if not a]
    cell_codes = []
    for i in cell:
        tree = programs[i].tree
        assert isinstance(tree, AtCellWithValue)
        cell_codes.append(code[tree.value])
    root_ids = new_id[roots] if roots else np.zeros(0, dtype=np.intp)
    margin = (
        max((slots[r].need[0] for r in roots), default=0),
        max((slots[r].need[1] for r in roots), default=0),
    )
    none_values = np.zeros(len(slots), dtype=bool)
    none_values[new_id] = [s.none_value for s in slots]
    return MaskPlan(
        n_tokens=n_tokens,
        n_programs=len(programs),
        n_slots=len(slots),
        margin=margin,
        groups=tuple(groups),
        action_programs=np.array(act, dtype=np.intp),
        action_slots=root_ids[act] if act else np.zeros(0, dtype=np.intp),
        cell_programs=np.array(cell, dtype=np.intp),
        cell_codes=np.array(cell_codes, dtype=np.intp),
        cell_slots=root_ids[cell] if cell else np.zeros(0, dtype=np.intp),
        none_values=none_values,
    )
