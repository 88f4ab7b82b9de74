"""The scan-order check: does a feature's answer depend on the order it visits equal candidates?

A feature that scans the whole grid and returns from inside the loop may be finding *the* one
falling object (a relation: there is one, whichever order it is met in) or *the first* empty
cell (an anchor: one of many, singled out by the scan's row-major order). The code looks the
same; the behaviour does not. :func:`reverse_scans` rewrites a source so that every tie-break
by order goes the other way: its whole-grid scans (nested loops over all rows and columns, loops
over every cell, comprehensions of either) visit cells from the last to the first;
``.index()`` finds the last occurrence; ``.nonzero()`` lists cells backwards; ``argmax()`` and
``argmin()`` on a whole array pick the last extreme; min/max/sorted/``.sort()`` of positions
gathered by a scan break their ties backwards: the first part of each position is compared as
written (the topmost block is still the topmost) and only the parts after it are reversed (of
two equally high blocks, the other one), while bare cell numbers of a scan over every cell are
compared backwards (their order is the reading order). Indices keep their values, so a feature
that does not depend on the order answers exactly as before. :class:`ScanOrderJudge` runs both versions in
the sandbox on probe states (the demonstrations' own, and generated instances with their
expert's rollouts, where several candidates of a kind are likely) and calls a feature an anchor
when the two disagree on some click, naming the state and click.

Loops over one row or one column (rays, walks from the click, "the top of this pile") are not
reversed: their order is the geometry, not a tie-break.
"""

from __future__ import annotations

import ast
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from twolip.errors import TwolipError
from twolip.features.sandbox import FeatureSandbox
from twolip.features.shortcuts import ShortcutFlag
from twolip.features.source_check import check_source
from twolip.features.source_facts import SourceFacts, call_name, names_in, parse_feature
from twolip.features.workers import SandboxLimits
from twolip.games import CodeGrid, Game

_HELPERS = """
def _tw_key(t):
    if isinstance(t, (tuple, list)) and len(t) > 1:
        return (t[0],) + tuple(-v for v in t[1:])
    return t
def _tw_flat(k):
    return -k
def _tw_index(xs, x):
    if isinstance(xs, str):
        return xs.rindex(x)
    xs = list(xs)
    return len(xs) - 1 - xs[::-1].index(x)
def _tw_nonzero(m):
    return tuple(v[::-1] for v in m.nonzero())
def _tw_argmax(m):
    v = m.ravel()
    return v.size - 1 - v[::-1].argmax()
def _tw_argmin(m):
    v = m.ravel()
    return v.size - 1 - v[::-1].argmin()
"""


def _helper_defs() -> list[ast.stmt]:
    return ast.parse(_HELPERS).body


class _Reverser(ast.NodeTransformer):
    def __init__(self, facts: SourceFacts) -> None:
        self.facts = facts
        self.owners = facts.scan_owners()
        self.positions = _position_lists(facts, self.owners)
        self.flat = _flat_lists(facts, self.owners)
        self.changed = False

    def _reversed(self, it: ast.expr) -> ast.expr:
        self.changed = True
        inner = ast.Call(ast.Name("list", ast.Load()), [it], [])
        return ast.Call(ast.Name("reversed", ast.Load()), [inner], [])

    def visit_For(self, node: ast.For) -> ast.AST:
        reverse = id(node) in self.owners or _row_search(self.facts, node)
        self.generic_visit(node)
        if reverse and self.facts.axis(node.iter) is not None:
            node.iter = self._reversed(node.iter)
        return node

    def _comprehension(self, node: ast.AST) -> ast.AST:
        scan = id(node) in self.owners
        positioned = _carries_positions(self.facts, node)
        parent = self.facts.parent.get(node)
        first_of = call_name(parent) == "next" if parent is not None else False
        self.generic_visit(node)
        if scan and (positioned or first_of):
            for g in node.generators:  # type: ignore[attr-defined]
                if self.facts.axis(g.iter) is not None:
                    g.iter = self._reversed(g.iter)
        return node

    def visit_ListComp(self, node: ast.ListComp) -> ast.AST:
        return self._comprehension(node)

    def visit_SetComp(self, node: ast.SetComp) -> ast.AST:
        return self._comprehension(node)

    def visit_GeneratorExp(self, node: ast.GeneratorExp) -> ast.AST:
        return self._comprehension(node)

    def visit_DictComp(self, node: ast.DictComp) -> ast.AST:
        return self._comprehension(node)

    def visit_Call(self, node: ast.Call) -> ast.AST:
        name = call_name(node)
        keyed = any(k.arg == "key" for k in node.keywords)
        ordered = name in ("min", "max", "sorted") and len(node.args) == 1 and not keyed
        ordered = ordered and self._positions(node.args[0])  # decided before any rewriting
        func = node.func
        whole = isinstance(func, ast.Attribute) and _spans_grid(self.facts, func.value, self.flat)
        self.generic_visit(node)
        if isinstance(func, ast.Attribute) and not node.keywords and whole:
            helper = {"index": "_tw_index"}.get(func.attr) if len(node.args) == 1 else None
            if not node.args and func.attr in ("nonzero", "argmax", "argmin"):
                helper = f"_tw_{func.attr}"
            if helper is not None:
                self.changed = True
                return ast.Call(ast.Name(helper, ast.Load()), [func.value, *node.args], [])
        in_place = (
            isinstance(func, ast.Attribute)
            and func.attr == "sort"
            and not node.args
            and not keyed
            and self._positions(func.value)
        )
        if ordered or in_place:
            self.changed = True
            target = node.args[0] if ordered else func
            key = "_tw_flat" if ordered and _flat_indices(self.facts, target) else "_tw_key"
            node.keywords.append(ast.keyword("key", ast.Name(key, ast.Load())))
        return node

    def _positions(self, node: ast.AST) -> bool:
        if isinstance(node, ast.Name):
            return node.id in self.positions
        return id(node) in self.owners and _carries_positions(self.facts, node)


def _flat_indices(facts: SourceFacts, node: ast.AST) -> bool:
    """A comprehension of bare cell numbers over every cell (``k for k in range(h * w)``):
    their order is the reading order itself, so the whole comparison is the tie-break."""
    if not isinstance(node, ast.ListComp | ast.GeneratorExp | ast.SetComp):
        return False
    elt = node.elt
    return isinstance(elt, ast.Name) and any(
        facts.axis(g.iter) == "all" and elt.id in _index_vars(facts, g.target, g.iter)
        for g in node.generators
    )


def _spans_grid(facts: SourceFacts, node: ast.AST, flat: set[str]) -> bool:
    """``node`` holds the whole grid (``s == t``, ``s.flatten().tolist()``, a flat list of its
    cells), not one row or column of it (``s[r]``, ``s[:, c]``): searching a row or column from
    its start is geometry, like a walk from the click, and is not reversed."""
    if isinstance(node, ast.Name) and node.id in flat:
        return True
    grid_names = [n for n in ast.walk(node) if isinstance(n, ast.Name) and n.id in facts.grid]
    if not grid_names:
        return False
    return not any(
        isinstance(n, ast.Subscript) and isinstance(n.value, ast.Name) and n.value.id in facts.grid
        for n in ast.walk(node)
    ) and not any(isinstance(n, ast.Name) and n.id in facts.rows for n in ast.walk(node))


def _flat_lists(facts: SourceFacts, owners: set[int]) -> set[str]:
    """Names holding every cell's value in scan order: ``flat = [v for row in s for v in row]``
    or ``flat = s.flatten().tolist()``."""
    out: set[str] = set()
    for node in facts.nodes:
        if isinstance(node, ast.Assign) and len(node.targets) == 1:
            target, value = node.targets[0], node.value
            if not isinstance(target, ast.Name):
                continue
            scanned = id(value) in owners and not _carries_positions(facts, value)
            if scanned or _all_cells(facts, value):
                out.add(target.id)
    return out


def _all_cells(facts: SourceFacts, value: ast.AST) -> bool:
    """``s.flatten()``, ``list(s.ravel())``, ``s.flatten().tolist()``: every cell in order."""
    if facts.axis(value) == "all":
        return True
    if isinstance(value, ast.Call) and call_name(value) == "list" and value.args:
        return facts.axis(value.args[0]) == "all"
    return (
        isinstance(value, ast.Call)
        and isinstance(value.func, ast.Attribute)
        and value.func.attr == "tolist"
        and facts.axis(value.func.value) == "all"
    )


def _carries_positions(facts: SourceFacts, node: ast.AST) -> bool:
    """A comprehension whose elements name their cell (an index, or a tuple holding one), so
    reversing the scan changes their order but not what they mean; a list of values or of
    numbers computed from indices (``heights[k]``) means its order and is left alone."""
    elts = [getattr(node, k) for k in ("elt", "key", "value") if getattr(node, k, None)]
    indices = {
        v for g in getattr(node, "generators", []) for v in _index_vars(facts, g.target, g.iter)
    }
    parts = [p for e in elts for p in (e.elts if isinstance(e, ast.Tuple) else [e])]
    return any(isinstance(p, ast.Name) and p.id in indices for p in parts)


def _index_vars(facts: SourceFacts, target: ast.AST, it: ast.AST) -> set[str]:
    """The loop variables that hold a row/column/cell number (not the cell's value)."""
    if isinstance(it, ast.Call) and call_name(it) == "enumerate":
        if isinstance(target, ast.Tuple) and target.elts:
            return names_in(target.elts[0])
        return set()
    if isinstance(it, ast.Call) and call_name(it) == "range":
        return names_in(target)
    return set()


def _position_lists(facts: SourceFacts, owners: set[int]) -> set[str]:
    """Names holding positions gathered by a scan: ``cells = [(r, c) for ...]`` or
    ``cells.append((r, c))`` inside a scan loop."""
    out: set[str] = set()
    for node in facts.nodes:
        if isinstance(node, ast.Assign) and len(node.targets) == 1:
            target, value = node.targets[0], node.value
            if (
                isinstance(target, ast.Name)
                and id(value) in owners
                and _carries_positions(facts, value)
            ):
                out.add(target.id)
        if (
            isinstance(node, ast.Call)
            and isinstance(node.func, ast.Attribute)
            and node.func.attr in ("append", "add")
            and isinstance(node.func.value, ast.Name)
            and len(node.args) == 1
            and isinstance(node.args[0], ast.Tuple)
            and facts.in_owner(node, owners)
        ):
            out.add(node.func.value.id)
    return out


def _row_search(facts: SourceFacts, node: ast.For) -> bool:
    """A loop over the grid's rows that searches each whole row (``t in row``)."""
    if not (facts.is_grid(node.iter) or (call_name(node.iter) == "enumerate")):
        return False
    rows = {n for n in names_in(node.target) if n in facts.rows}
    for n in ast.walk(node):
        if (
            isinstance(n, ast.Compare)
            and any(isinstance(op, ast.In) for op in n.ops)
            and any(isinstance(c, ast.Name) and c.id in rows for c in n.comparators)
        ):
            return True
    return False


def reverse_scans(source: str) -> str | None:
    """``source`` with every order tie-break reversed (see the module docstring), or None when
    it has none to reverse or cannot be parsed."""
    tree = parse_feature(source)
    if tree is None:
        return None
    try:
        facts = SourceFacts(tree)
        if facts.function is None:
            return None
        reverser = _Reverser(facts)
        reverser.visit(tree)
    except RecursionError:
        return None
    if not reverser.changed or facts.function is None:
        return None
    fn = facts.function
    first = 1 if fn.body and isinstance(fn.body[0], ast.Expr) else 0
    fn.body[first:first] = _helper_defs()
    ast.fix_missing_locations(tree)
    text = ast.unparse(tree)
    return text if check_source(text).ok else None


# ------------------------------------------------------------------------------ evidence
BoolArray = npt.NDArray[np.bool_]
JUDGE_LIMITS = SandboxLimits(wall_seconds_per_feature=5.0)
"""The sandbox limits the behavioural checks run features under."""
MAX_PAIRS_PER_CALL = 4000
"""Clicks evaluated per sandbox call: probe states are taken in order until this many."""


@dataclass(frozen=True)
class Witness:
    """Where the two scan orders disagree."""

    state: int
    cell: tuple[int, int]
    original: bool

    def describe(self, origin: str) -> str:
        return (
            f"its answer depends on the scan order: on {origin}, click {self.cell} gives "
            f"{self.original} scanning from the top-left and {not self.original} scanning from "
            "the bottom-right (it picks one of several equal candidates by position)"
        )


def probe_states(
    game: Game,
    states: Sequence[CodeGrid],
    *,
    generated: int = 6,
    steps: int = 3,
    seed: int = 0,
    max_pairs: int = MAX_PAIRS_PER_CALL,
) -> tuple[list[CodeGrid], list[str], list[int | None]]:
    """Probe states with a label each and the index in ``states`` each came from (None for a
    generated one): the demonstrations' states (evenly spaced, within half of ``max_pairs``
    clicks), then ``generated`` fresh instances and the first ``steps`` states of their
    expert's rollouts, where several candidates of a kind are likely."""
    demo = [np.asarray(s) for s in states]
    order = np.arange(len(demo))
    if sum(s.size for s in demo) > max_pairs // 2:
        spread = np.linspace(0, len(demo) - 1, num=len(demo)).round().astype(int)
        order = np.concatenate([spread[::2], spread[1::2]])  # every other state first
    out: list[CodeGrid] = []
    labels: list[str] = []
    origins: list[int | None] = []
    used = 0
    for i in order:
        if out and used + demo[i].size > max_pairs // 2:
            continue
        out.append(demo[i])
        labels.append(f"demonstration state {i}")
        origins.append(int(i))
        used += demo[i].size
    for k, codes in enumerate(game.generate_codes(generated, np.random.default_rng(seed))):
        current = codes
        for t in range(steps + 1):
            out.append(current)
            labels.append(f"generated instance {k}, step {t}")
            origins.append(None)
            if t == steps:
                break
            try:
                current, _, done = game.step_codes(current, game.expert_codes(current))
            except TwolipError:  # an expert that cannot move here: keep what we have
                break
            if done:
                break
    return out, labels, origins


class ScanOrderJudge:
    """Judges sources by running them with and without their scans reversed.

    ``states`` are the probe states (code grids of ``game``) in the order they are used:
    demonstrations first. A feature that fails to run either way gets no verdict here (the
    sandbox's own filtering reports it).
    """

    def __init__(
        self,
        game: Game,
        states: Sequence[CodeGrid],
        labels: Sequence[str] | None = None,
        *,
        workers: int = 2,
        max_pairs: int = MAX_PAIRS_PER_CALL,
    ) -> None:
        self.game = game
        self.labels = (
            list(labels) if labels is not None else [f"state {i}" for i in range(len(states))]
        )
        self._grids: list[npt.NDArray[np.object_]] = []
        self._actions: list[npt.NDArray[np.int32]] = []
        self.kept: list[int] = []
        """Positions in ``states`` of the states judged on (within ``max_pairs`` clicks)."""
        total = 0
        for p, codes in enumerate(states):
            h, w = codes.shape
            if self._grids and total + h * w > max_pairs:
                continue
            self._grids.append(game.decode(codes))
            self._actions.append(np.indices((h, w), dtype=np.int32).reshape(2, -1).T)
            self.kept.append(p)
            total += h * w
        self.workers = workers
        self.unjudged: dict[int, str] = {}
        """After :meth:`judge`: sources (by position) that could not be run both ways, and why."""
        self.verdicts: dict[int, list[BoolArray]] = {}
        """After :meth:`judge`: for each source run both ways and not flagged (by position), its
        verdicts as written on every cell of each kept state (one grid each, in the order of
        :attr:`kept`), which the moved-board check reuses instead of running them again."""

    def judge(
        self, sources: Sequence[str], box: FeatureSandbox | None = None
    ) -> list[ShortcutFlag | None]:
        """One flag per source: ``scan-order-anchor`` with its witness, or None. ``box``: a
        sandbox to run in (default: one of its own)."""
        out: list[ShortcutFlag | None] = [None] * len(sources)
        self.unjudged = {}
        self.verdicts = {}
        pairs = [(i, reverse_scans(src)) for i, src in enumerate(sources)]
        todo = [(i, rev) for i, rev in pairs if rev is not None]
        if not todo:
            return out
        run = [sources[i] for i, _ in todo] + [rev for _, rev in todo]
        if box is None:
            with FeatureSandbox(JUDGE_LIMITS, self.workers) as own:
                outcomes = own.evaluate(run, self._grids, self._actions)
        else:
            outcomes = box.evaluate(run, self._grids, self._actions)
        n = len(todo)
        bounds = np.cumsum([0] + [len(a) for a in self._actions])
        for k, (i, _) in enumerate(todo):
            a, b = outcomes[k].values, outcomes[n + k].values
            if a is None or b is None:
                self.unjudged[i] = str(outcomes[k].error or outcomes[n + k].error)
                continue
            diff = np.flatnonzero(a != b)
            if diff.size:
                row = int(diff[0])
                state = int(np.searchsorted(bounds, row, side="right") - 1)
                r, c = self._actions[state][row - bounds[state]]
                witness = Witness(state, (int(r), int(c)), bool(a[row]))
                out[i] = ShortcutFlag("scan-order-anchor", 0, witness.describe(self.labels[state]))
            else:
                self.verdicts[i] = [
                    a[bounds[j] : bounds[j + 1]].reshape(g.shape) for j, g in enumerate(self._grids)
                ]
        return out
