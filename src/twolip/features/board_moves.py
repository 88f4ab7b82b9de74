"""The moved-board check: a feature's verdicts must move with the board.

A relation between cells does not care where on the board they stand. So each demonstration
state is moved the ways its game declares that its rule survives (:func:`board_moves`):

* **padding**, where the game keeps its rule on a larger board
  (:attr:`~twolip.games.Game.keeps_rule_when_padded`): the state is placed inside a board of the
  background token at several offsets (:data:`~twolip.games.padding.PADDINGS`), and every click
  moves with it. A feature's verdict at the moved click must be its verdict at the click; one
  that changes reads an absolute position, the board's size or shape, or a fingerprint of the
  board (a count of the background), however the code is written.
* **the declared symmetries** (every element of :attr:`~twolip.games.Game.symmetry_group`, the
  click mapped and the tokens renamed). A relation may change its verdicts under a turn ("left
  of" becomes "right of"), so here the evidence is the other way round: verdicts that *stay on
  the same cells* while the board turns under them, where they do not move with it, are tied to
  fixed positions (a table from the board's shape to the answer, arithmetic on the clicked
  coordinates). A relation can stay put by coincidence on one nearly symmetric board, so the
  evidence must come from two states or from an answer cell of the demonstrations, and counts
  only at clicks whose surroundings the turn changed (a relation reading a symmetric floor
  stays put there as well), not on the border where padding breaks the rule (a relation to the
  right edge stays on it), not for a feature true on most of the board, and not on states the
  symmetry leaves unchanged; one state where the verdicts move as a relation's do clears it.

:class:`BoardMoveJudge` runs both in the sandbox on a few states, sized to a fraction of the
featurizing work, and refuses a feature as ``moved-board`` with the transformation, the state,
the click and the two values. :meth:`BoardMoveJudge.judge_masks` runs the same check on features
evaluated in-process (the DSL's programs).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from contextlib import ExitStack
from dataclasses import dataclass
from functools import partial

import numpy as np
import numpy.typing as npt

from twolip.features.sandbox import FeatureOutcome, FeatureSandbox
from twolip.features.scan_order import JUDGE_LIMITS
from twolip.features.shortcuts import ShortcutFlag
from twolip.games import MAX_SIDE, Action, CodeGrid, Game
from twolip.games.padding import PADDINGS
from twolip.games.symmetry import element_symmetry

RULE = "moved-board"
MIN_CLICKS = 100
"""Clicks the check may always spend, however small the demonstrations (a few milliseconds)."""
SHARE = 0.3
"""Of a state's clicks a probe tests (besides the expert's clicks and, under a symmetry, the
cells they move to: about half the board under a mirror)."""
NEAR = 2
"""How far (in steps) a relation is assumed to look around a click when a turn is judged: a
turned click whose surroundings this far did not change tells nothing."""
REQUIRED_TURNS = 2
"""Symmetries every check tries (the mirrors and the half turn first); the rest as time allows:
a verdict tied to a fixed cell stays put under any of them."""
MAX_ANSWER_CELLS = 12
"""The expert's clicks each probe tests, evenly over the demonstrations."""
ANSWER_PROBES = 4
"""States beyond the probed ones tested on the answer cells and a few others (cheap: a table
from the board's shape or a count to the answer gives itself away on the state it recalls, and
a relation shows on more boards that it moves)."""
MAX_PROBES = 8
"""Moved states per check beyond one per move: each costs the sandbox a board to send and read,
whatever its clicks, so the clicks go to a few boards rather than many."""
BoolArray = npt.NDArray[np.bool_]
Cells = npt.NDArray[np.int32]


@dataclass(frozen=True)
class BoardMove:
    """One way the game declares its rule survives: a padding or a symmetry."""

    name: str
    kind: str
    """``padding`` (verdicts must stay with their cells) or ``symmetry`` (verdicts must not stay
    on fixed cells)."""
    grid: Callable[[CodeGrid], CodeGrid]
    cell: Callable[[Action, tuple[int, ...]], Action]


def board_moves(game: Game) -> list[BoardMove]:
    """The paddings (where the game keeps its rule when padded), then every non-identity element
    of its symmetry group."""
    out = []
    if game.keeps_rule_when_padded:
        out += [BoardMove(str(p), "padding", p.grid, p.cell) for p in PADDINGS]
    turns = []
    for element in game.symmetry_group[1:]:
        sym = element_symmetry(element)
        if sym is None:
            continue
        moved = partial(sym.grid, code_map=sym.code_map(game.tokens))
        turns.append(BoardMove(str(sym), "symmetry", moved, sym.cell))
    keeps_shape = ("the left-right mirror", "the top-bottom mirror", "the half turn")
    turns.sort(key=lambda m: m.name not in keeps_shape)  # these compare on every board
    return out + turns


@dataclass(frozen=True)
class MoveProbe:
    """One state under one move: the clicks tested and where they land."""

    state: int
    move: BoardMove
    cells: Cells
    """Clicks on the original state; for a symmetry, closed under it (so the cell each click
    came from is among them)."""
    moved_grid: CodeGrid
    moved_cells: Cells
    source_of: npt.NDArray[np.int64] | None
    """For a symmetry: index ``j`` with ``cells[j]`` moved onto ``cells[k]``, for each ``k``."""
    informative: BoolArray
    """For a symmetry: the clicks whose surroundings the move changed (within :data:`NEAR`
    cells; none on the border where padding breaks the rule): a relation that reads only what
    is near a click cannot tell elsewhere, so only these count as evidence."""


@dataclass(frozen=True)
class MoveWitness:
    """Where a feature's verdicts fail to move with the board."""

    probe: MoveProbe
    index: int
    original: bool
    moved: bool

    def describe(self, label: str, shape: tuple[int, ...]) -> str:
        p = self.probe
        cell = tuple(int(v) for v in p.cells[self.index])
        to = tuple(int(v) for v in p.moved_cells[self.index])
        h, w = shape[0], shape[1]
        mh, mw = p.moved_grid.shape
        fix = (
            "a relation between cells moves with the board: compare cells with each other and "
            "with the click, not with fixed positions, the board's size or shape, or counts"
        )
        if p.move.kind == "padding":
            return (
                f"its verdict changes when the board moves: on {label} (a {h}x{w} board) with "
                f"{p.move.name}, click {cell} gives {self.original}, but the same cell, at {to} "
                f"of the {mh}x{mw} padded board, gives {self.moved}; {fix}"
            )
        return (
            f"its verdicts stay on the same cells when the board turns: on {label} (a {h}x{w} "
            f"board) under {p.move.name}, click {cell} gives {self.original}, but the same cell, "
            f"moved to {to} of the turned board, gives {self.moved}, while {cell} of the turned "
            f"board still gives {self.original} (and so on every click tested): it reads fixed "
            f"positions, not relations; {fix}"
        )


def _orbit_closed(cells: list[Action], move: BoardMove, shape: tuple[int, ...]) -> list[Action]:
    """``cells`` and their images under repeated ``move`` (a same-shape symmetry), each once."""
    out = list(dict.fromkeys(cells))
    seen = set(out)
    frontier = list(out)
    while frontier:
        grown = []
        for c in frontier:
            image = move.cell(c, shape)
            if image not in seen:
                seen.add(image)
                grown.append(image)
        out += grown
        frontier = grown
    return out


def _near_change(codes: CodeGrid, moved: CodeGrid) -> BoolArray:
    """Cells within :data:`NEAR` steps (any direction) of a cell the move changed."""
    near = codes != moved
    for _ in range(NEAR):
        grown = near.copy()
        grown[1:] |= near[:-1]
        grown[:-1] |= near[1:]
        grown[:, 1:] |= near[:, :-1]
        grown[:, :-1] |= near[:, 1:]
        near = grown
    return near


class BoardMoveJudge:
    """Judges sources by running them on moved copies of demonstration states.

    ``states`` are the demonstrations' code grids and ``answers`` their expert's clicks. Each
    probe is one state under one move, on :data:`SHARE` of its clicks drawn from ``seed`` and
    every answer cell: under a padding only clicks off the old border (where a test of the next
    cell cannot tell off the grid from the background), under a symmetry with the cells they
    move to. States whose answer lies off the border and one of each board shape come first (a
    table keyed by the shape meets its key), every padding and :data:`REQUIRED_TURNS`
    symmetries are tried at least once, and probes are added while their clicks stay within
    ``fraction`` of the states' cells (at least :data:`MIN_CLICKS`); then up to
    :data:`ANSWER_PROBES` more states, mostly on the answer cells.
    """

    def __init__(
        self,
        game: Game,
        states: Sequence[CodeGrid],
        labels: Sequence[str] | None = None,
        *,
        answers: Sequence[Action | None] = (),
        fraction: float = 0.12,
        seed: int = 0,
        workers: int = 2,
    ) -> None:
        self.game = game
        self.states = [np.asarray(s) for s in states]
        self._answer_of = list(answers) + [None] * (len(self.states) - len(answers))
        distinct = list(dict.fromkeys(a for a in answers if a is not None))
        keep = np.linspace(0, len(distinct) - 1, num=min(len(distinct), MAX_ANSWER_CELLS))
        self.answers = [distinct[int(j)] for j in keep.round()]
        """Expert's clicks each probe tests (a memorized answer is one of them)."""
        self._rng = np.random.default_rng(seed)
        self.labels = (
            list(labels) if labels is not None else [f"state {i}" for i in range(len(states))]
        )
        self.workers = workers
        self.unjudged: dict[int, str] = {}
        """After :meth:`judge`: sources (by position) that could not be run, and why."""
        self.evidence: dict[int, tuple[list[MoveWitness], bool]] = {}
        """After :meth:`judge`: per source, the probes its verdicts failed to move on, and
        whether under some symmetry they changed without staying put."""
        self.probes = self._plan(board_moves(game), fraction)

    @property
    def clicks(self) -> int:
        """Clicks each source is run on (original and moved)."""
        return sum(2 * len(p.cells) for p in self.probes)

    def _order(self) -> list[int]:
        """States spread over the demonstrations, those whose answer lies off the border
        before the others (a memorized answer on the border may be a relation to it), and one
        of each board shape first."""
        n = len(self.states)
        evenly = np.linspace(0, n - 1, num=n).round().astype(int)
        spread = [int(i) for i in np.concatenate([evenly[::2], evenly[1::2]])]
        spread.sort(key=lambda i: not self._inner_answer(i))
        shapes: set[tuple[int, ...]] = set()
        first = []
        for i in spread:
            if self.states[i].shape not in shapes:
                shapes.add(self.states[i].shape)
                first.append(i)
        return first + [i for i in spread if i not in set(first)]

    def _at_answer(self, witness: MoveWitness) -> bool:
        """Whether the witness's click is one of the demonstrations' answers."""
        r, c = (int(v) for v in witness.probe.cells[witness.index])
        return (r, c) in set(self.answers)

    def _inner_answer(self, i: int) -> bool:
        answer = self._answer_of[i]
        h, w = self.states[i].shape
        return answer is not None and 0 < answer[0] < h - 1 and 0 < answer[1] < w - 1

    def _plan(self, moves: list[BoardMove], fraction: float) -> list[MoveProbe]:
        if not moves or not self.states:
            return []
        paddings = sum(m.kind == "padding" for m in moves)
        required = paddings + min(len(moves) - paddings, REQUIRED_TURNS)
        budget = max(fraction * sum(s.size for s in self.states), MIN_CLICKS)
        order = self._order()
        n = len(order)
        probes: list[MoveProbe] = []
        used = 0
        for k in range(len(moves) * n):
            move = moves[k % len(moves)]
            probe = self._probe(order[(k // len(moves) + k) % n], move)
            if probe is None:
                continue
            cost = 2 * len(probe.cells)
            if k >= required and (used + cost > budget or len(probes) >= MAX_PROBES):
                break  # every required move has had its chance; the next would overspend
            probes.append(probe)
            used += cost
        probed = {p.state for p in probes}
        rest = [i for i in order if i not in probed][:ANSWER_PROBES]
        for k, i in enumerate(rest):  # the answers on more states: what a table recalls
            probe = self._probe(i, moves[k % len(moves)], answers_only=True)
            if probe is not None:
                probes.append(probe)
        return probes

    def _probe(self, i: int, move: BoardMove, answers_only: bool = False) -> MoveProbe | None:
        """State ``i`` under ``move``, or None where it tells nothing (the move leaves the
        board as it was, or turns it into another shape, or the padded board is too large);
        ``answers_only``: on the demonstrations' answer cells and a sixth as many other clicks."""
        codes = self.states[i]
        moved_grid = move.grid(codes)
        h, w = codes.shape
        if max(moved_grid.shape) > MAX_SIDE:
            return None
        if move.kind == "symmetry" and (
            moved_grid.shape != codes.shape or np.array_equal(moved_grid, codes)
        ):
            return None  # no cell stays put to compare, or nothing moved
        rows, cols = np.indices((h, w)).reshape(2, -1)
        chosen = self._rng.random(h * w) < (SHARE / 6 if answers_only else SHARE)
        chosen[[r * w + c for r, c in self.answers if r < h and c < w]] = True
        if move.kind == "padding":  # off the old border: a next-cell test cannot tell there
            chosen &= (rows > 0) & (rows < h - 1) & (cols > 0) & (cols < w - 1)
            picked: list[Action] = [
                (int(r), int(c)) for r, c in zip(rows[chosen], cols[chosen], strict=True)
            ]
        else:  # with the cells the chosen ones move to, so each click's source is tested
            picked = _orbit_closed(
                [(int(r), int(c)) for r, c in zip(rows[chosen], cols[chosen], strict=True)],
                move,
                codes.shape,
            )
        if not picked:
            return None
        cells = np.array(picked, dtype=np.int32)
        moved_cells = np.array([move.cell(c, codes.shape) for c in picked], dtype=np.int32).reshape(
            -1, 2
        )
        source_of = None
        informative = np.ones(len(cells), dtype=bool)
        if move.kind == "symmetry":
            where = {c: j for j, c in enumerate(picked)}
            source_of = np.empty(len(picked), dtype=np.int64)
            for j, c in enumerate(moved_cells.tolist()):
                source_of[where[(c[0], c[1])]] = j  # cell j moves onto that one
            near = _near_change(codes, moved_grid)
            if not self.game.keeps_rule_when_padded:  # the border is part of the rule
                near[[0, -1], :] = False
                near[:, [0, -1]] = False
            informative = near[cells[:, 0], cells[:, 1]]
        return MoveProbe(i, move, cells, moved_grid, moved_cells, source_of, informative)

    def _batch(self) -> tuple[list[int], dict[int, Cells], list[CodeGrid], list[Cells]]:
        """What to run: the probed states, their clicks, and every board with its clicks
        (originals first, then each probe's moved board)."""
        states = sorted({p.state for p in self.probes})
        originals = {
            i: np.unique(np.concatenate([p.cells for p in self.probes if p.state == i]), axis=0)
            for i in states
        }
        grids = [self.states[i] for i in states] + [p.moved_grid for p in self.probes]
        actions = [originals[i] for i in states] + [p.moved_cells for p in self.probes]
        return states, originals, grids, actions

    def judge(
        self,
        sources: Sequence[str],
        box: FeatureSandbox | None = None,
        known: Sequence[Mapping[int, BoolArray] | None] = (),
    ) -> list[ShortcutFlag | None]:
        """One flag per source: ``moved-board`` with its witness, or None. ``box``: a sandbox
        to run in (default: one of its own). ``known``: per source, its verdicts already
        computed on every cell of some of the states (by state index, one grid each), which
        are not computed again."""
        self.unjudged = {}
        self.evidence = {}
        if not self.probes or not sources:
            return [None] * len(sources)
        batch = self._batch()
        states, originals, codes, actions = batch
        grids = [self.game.decode(c) for c in codes]
        if len(known) > len(sources):
            raise ValueError(f"known verdicts for {len(known)} sources, got {len(sources)}")
        given: list[Mapping[int, BoolArray]] = [g or {} for g in known]
        given += [{}] * (len(sources) - len(given))
        groups: dict[tuple[int, ...], list[int]] = {}  # by the probed states to run on
        for k, held in enumerate(given):
            groups.setdefault(tuple(j for j, i in enumerate(states) if i not in held), []).append(k)
        first = len(states)
        outcomes: dict[int, FeatureOutcome] = {}
        with ExitStack() as stack:
            if box is None:
                box = stack.enter_context(FeatureSandbox(JUDGE_LIMITS, self.workers))
            for missing, members in groups.items():
                run = list(missing) + list(range(first, len(grids)))
                ran = box.evaluate(
                    [sources[k] for k in members],
                    [grids[j] for j in run],
                    [actions[j] for j in run],
                )
                outcomes.update(zip(members, ran, strict=True))
        out: list[ShortcutFlag | None] = [None] * len(sources)
        for k, held in enumerate(given):
            outcome = outcomes[k]
            if outcome.values is None:
                self.unjudged[k] = str(outcome.error)
                continue
            out[k] = self._flag(k, self._assemble(outcome.values, held, originals), batch)
        return out

    def _assemble(
        self, ran: BoolArray, held: Mapping[int, BoolArray], originals: dict[int, Cells]
    ) -> BoolArray:
        """A source's values over the whole batch (see :meth:`_batch`) from those it was run on
        (the probed states not in ``held``, then the moved boards) and those ``held``."""
        parts = []
        at = 0
        for i, cells in originals.items():  # the probed states, in the batch's order
            if i in held:
                parts.append(held[i][cells[:, 0], cells[:, 1]])
            else:
                parts.append(ran[at : at + len(cells)])
                at += len(cells)
        return np.concatenate([*parts, ran[at:]])

    def judge_masks(
        self, masks: Callable[[CodeGrid], BoolArray], count: int
    ) -> list[ShortcutFlag | None]:
        """The same check for ``count`` features evaluated in-process: ``masks(codes)`` gives
        their (features x H x W) values on a board (a DSL program evaluator's masks)."""
        self.unjudged = {}
        self.evidence = {}
        if not self.probes or not count:
            return [None] * count
        batch = self._batch()
        boards = zip(batch[2], batch[3], strict=True)
        columns = [masks(codes)[:, cells[:, 0], cells[:, 1]] for codes, cells in boards]
        values = np.concatenate(columns, axis=1)
        return [self._flag(k, values[k], batch) for k in range(count)]

    def _flag(
        self,
        k: int,
        values: BoolArray,
        batch: tuple[list[int], dict[int, Cells], list[CodeGrid], list[Cells]],
    ) -> ShortcutFlag | None:
        """Feature ``k``'s flag from its values over the batch (see :meth:`_batch`)."""
        states, originals, _, actions = batch
        bounds = np.cumsum([0] + [len(a) for a in actions])
        verdicts = {
            i: dict(
                zip(
                    map(tuple, originals[i].tolist()),
                    values[bounds[j] : bounds[j + 1]].tolist(),
                    strict=True,
                )
            )
            for j, i in enumerate(states)
        }
        found: list[MoveWitness] = []
        moved_freely = False
        for m, probe in enumerate(self.probes, start=len(states)):
            moved = np.asarray(values[bounds[m] : bounds[m + 1]], dtype=bool)
            original = np.array([verdicts[probe.state][tuple(c)] for c in probe.cells.tolist()])
            witness, free = _witness(probe, original, moved)
            moved_freely = moved_freely or free
            if witness is not None:
                found.append(witness)
        self.evidence[k] = (found, moved_freely)
        padded = [w for w in found if w.probe.move.kind == "padding"]
        witness = padded[0] if padded else None
        if witness is None and found and not moved_freely:
            # a relation may stay put on one nearly symmetric board: fixed cells stay put on
            # every board, and a recalled answer stays on its answer cell
            at_answers = [w for w in found if self._at_answer(w)]
            if at_answers or len({w.probe.state for w in found}) >= 2:
                witness = (at_answers or found)[0]
        if witness is None:
            return None
        label = self.labels[witness.probe.state]
        return ShortcutFlag(
            RULE, 0, witness.describe(label, self.states[witness.probe.state].shape)
        )


def _witness(
    probe: MoveProbe, original: BoolArray, moved: BoolArray
) -> tuple[MoveWitness | None, bool]:
    """Where ``probe``'s verdicts fail to move, and whether they moved as a relation's may:
    for a padding, the first changed click; for a symmetry, an informative click (see
    :attr:`MoveProbe.informative`) whose verdict changed when every verdict stayed on its cell
    (the second value says the verdicts changed without staying put)."""
    changed = original != moved
    if not changed.any():
        return None, False
    if probe.source_of is not None:
        stayed = moved[probe.source_of]  # the verdict of each cell of the turned board
        if not np.array_equal(stayed, original):
            return None, True
        if original.mean() > 0.5:  # true almost everywhere: the board's frame, not a position
            return None, False
        evidence = changed & original & probe.informative
        if not evidence.any():
            return None, False
        changed = evidence
    k = int(np.flatnonzero(changed)[0])
    return MoveWitness(probe, k, bool(original[k]), bool(moved[k])), False
