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
  coordinates). States the symmetry leaves unchanged are skipped: on them nothing can move.

:class:`BoardMoveJudge` runs both in the sandbox on a sample of each state's clicks (the
expert's click always among them), sized to a fraction of the featurizing work, and refuses a
feature as ``moved-board`` with the transformation, the state, the click and the two values.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from functools import partial

import numpy as np
import numpy.typing as npt

from twolip.features.sandbox import FeatureSandbox
from twolip.features.scan_order import JUDGE_LIMITS
from twolip.features.shortcuts import ShortcutFlag
from twolip.games import MAX_SIDE, Action, CodeGrid, Game
from twolip.games.padding import PADDINGS
from twolip.games.symmetry import element_symmetry

RULE = "moved-board"
MIN_CLICKS = 100
"""Clicks the check may always spend, however small the demonstrations (a few milliseconds)."""
REQUIRED_TURNS = 2
"""Symmetries every check tries (the mirrors and the half turn first); the rest as time allows:
a verdict tied to a fixed cell stays put under any of them."""
MAX_PROBES = 8
"""Moved states per check beyond one per move: each costs the sandbox a board to send and read,
whatever its clicks, so the clicks go to a few boards rather than many."""
MAX_ANSWER_CELLS = 12
"""Expert clicks of other states tested on each probe: a memorized answer is one of them."""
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
    """Clicks on the original state (for a symmetry: closed under it, so that the cell a click
    came from is among them)."""
    moved_grid: CodeGrid
    moved_cells: Cells
    source_of: npt.NDArray[np.int64] | None
    """For a symmetry: index ``j`` with ``cells[j]`` moved onto ``cells[k]``, for each ``k``."""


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


class BoardMoveJudge:
    """Judges sources by running them on moved copies of demonstration states.

    ``states`` are the demonstrations' code grids and ``expert`` their expert's click each (None
    where unknown). The clicks tested number about ``fraction`` of the states' cells (at least
    one probe per move, each with the expert's click and ``min_cells`` others).
    """

    def __init__(
        self,
        game: Game,
        states: Sequence[CodeGrid],
        expert: Sequence[Action | None] | None = None,
        labels: Sequence[str] | None = None,
        *,
        fraction: float = 0.12,
        min_cells: int = 10,
        seed: int = 0,
        workers: int = 2,
    ) -> None:
        self.game = game
        self.states = [np.asarray(s) for s in states]
        self.labels = (
            list(labels) if labels is not None else [f"state {i}" for i in range(len(states))]
        )
        self.workers = workers
        self.unjudged: dict[int, str] = {}
        """After :meth:`judge`: sources (by position) that could not be run, and why."""
        self.evidence: dict[int, tuple[list[MoveWitness], bool]] = {}
        """After :meth:`judge`: per source, the probes its verdicts failed to move on, and
        whether under some symmetry they changed without staying put."""
        experts: list[Action | None] = (
            list(expert) if expert is not None else [None] * len(self.states)
        )
        self.probes = self._plan(board_moves(game), experts, fraction, min_cells, seed)

    @property
    def clicks(self) -> int:
        """Clicks each source is run on (original and moved)."""
        return sum(2 * len(p.cells) for p in self.probes)

    def _plan(
        self,
        moves: list[BoardMove],
        experts: list[Action | None],
        fraction: float,
        min_cells: int,
        seed: int,
    ) -> list[MoveProbe]:
        if not moves or not self.states:
            return []
        paddings = sum(m.kind == "padding" for m in moves)
        required = paddings + min(len(moves) - paddings, REQUIRED_TURNS)
        rng = np.random.default_rng(seed)
        budget = max(fraction * sum(s.size for s in self.states), MIN_CLICKS)
        answers = list(dict.fromkeys(e for e in experts if e is not None))
        if len(answers) > MAX_ANSWER_CELLS:  # evenly over the demonstrations
            keep = np.linspace(0, len(answers) - 1, num=MAX_ANSWER_CELLS).round().astype(int)
            answers = [answers[int(j)] for j in keep]
        n = len(self.states)
        spread = np.linspace(0, n - 1, num=n).round().astype(int)
        spread = np.concatenate([spread[::2], spread[1::2]])  # over the demonstrations
        shapes: set[tuple[int, ...]] = set()
        first = []  # one state of each board shape first: a table keyed by it meets its key
        for i in spread:
            if self.states[i].shape not in shapes:
                shapes.add(self.states[i].shape)
                first.append(int(i))
        order = np.array(first + [int(i) for i in spread if int(i) not in set(first)])
        probes: list[MoveProbe] = []
        used = 0
        for k in range(len(moves) * n):
            move = moves[k % len(moves)]
            i = int(order[(k // len(moves) + k) % n])
            codes = self.states[i]
            moved_grid = move.grid(codes)
            if max(moved_grid.shape) > MAX_SIDE or (
                move.kind == "symmetry" and np.array_equal(moved_grid, codes)
            ):
                continue
            h, w = codes.shape
            picked = rng.choice(h * w, size=min(min_cells, h * w), replace=False)
            expert = experts[i]
            own = [expert] if expert is not None else []
            inside = [(r, c) for r, c in answers if r < h and c < w]
            base: list[Action] = [
                *own,
                *inside,
                *((int(v) // w, int(v) % w) for v in picked),
            ]  # the expert's click, every answer cell of the demonstrations, random ones
            same_shape = move.kind == "symmetry" and moved_grid.shape == codes.shape
            cells = (
                _orbit_closed(base, move, codes.shape) if same_shape else list(dict.fromkeys(base))
            )
            source_of = None
            if same_shape:
                where = {c: j for j, c in enumerate(cells)}
                source_of = np.array([where[move.cell(c, codes.shape)] for c in cells])
                # cells[k] moves onto cells[source_of[k]]; invert: which cell moves onto k
                inverse = np.empty_like(source_of)
                inverse[source_of] = np.arange(len(cells))
                source_of = inverse
            elif move.kind == "symmetry":
                continue  # a turn that changes the board's shape: no cell stays put to compare
            moved_cells = [move.cell(c, codes.shape) for c in cells]
            probes.append(
                MoveProbe(
                    i,
                    move,
                    np.array(cells, dtype=np.int32),
                    moved_grid,
                    np.array(moved_cells, dtype=np.int32),
                    source_of,
                )
            )
            used += 2 * len(cells)
            covered = k + 1 >= required
            if covered and (used >= budget or len(probes) >= max(required, MAX_PROBES)):
                break
        return probes

    def judge(
        self, sources: Sequence[str], box: FeatureSandbox | None = None
    ) -> list[ShortcutFlag | None]:
        """One flag per source: ``moved-board`` with its witness, or None. ``box``: a sandbox
        to run in (default: one of its own)."""
        out: list[ShortcutFlag | None] = [None] * len(sources)
        self.unjudged = {}
        self.evidence = {}
        if not self.probes or not sources:
            return out
        states = sorted({p.state for p in self.probes})
        originals = {
            i: np.unique(np.concatenate([p.cells for p in self.probes if p.state == i]), axis=0)
            for i in states
        }
        grids = [self.game.decode(self.states[i]) for i in states]
        actions = [originals[i] for i in states]
        grids += [self.game.decode(p.moved_grid) for p in self.probes]
        actions += [p.moved_cells for p in self.probes]
        if box is None:
            with FeatureSandbox(JUDGE_LIMITS, self.workers) as own:
                outcomes = own.evaluate(sources, grids, actions)
        else:
            outcomes = box.evaluate(sources, grids, actions)
        bounds = np.cumsum([0] + [len(a) for a in actions])
        for k, outcome in enumerate(outcomes):
            values = outcome.values
            if values is None:
                self.unjudged[k] = str(outcome.error)
                continue
            verdicts = {
                i: {
                    tuple(c): bool(v)
                    for c, v in zip(
                        originals[i].tolist(), values[bounds[j] : bounds[j + 1]], strict=True
                    )
                }
                for j, i in enumerate(states)
            }
            found: list[MoveWitness] = []
            moved_freely = False
            for m, probe in enumerate(self.probes, start=len(states)):
                moved = values[bounds[m] : bounds[m + 1]]
                original = np.array([verdicts[probe.state][tuple(c)] for c in probe.cells.tolist()])
                witness, free = _witness(probe, original, moved, self.game.border_matters)
                moved_freely = moved_freely or free
                if witness is not None:
                    found.append(witness)
            self.evidence[k] = (found, moved_freely)
            padded = [w for w in found if w.probe.move.kind == "padding"]
            witness = padded[0] if padded else (found[0] if found and not moved_freely else None)
            if witness is not None:
                label = self.labels[witness.probe.state]
                text = witness.describe(label, self.states[witness.probe.state].shape)
                out[k] = ShortcutFlag(RULE, 0, text)
        return out


def _witness(
    probe: MoveProbe, original: BoolArray, moved: BoolArray, border_matters: bool
) -> tuple[MoveWitness | None, bool]:
    """Where ``probe``'s verdicts fail to move, and whether they moved as a relation's may:
    for a padding, the first changed click; for a symmetry, a click whose verdict changed when
    every verdict stayed on its cell (the second value says the verdicts changed without
    staying put). Where the border matters, a verdict that stays on a border cell is a relation
    to the border (the right edge mirrors to the left one), not evidence."""
    changed = original != moved
    if not changed.any():
        return None, False
    if probe.source_of is not None:
        stayed = moved[probe.source_of]  # the verdict of each cell of the turned board
        if not np.array_equal(stayed, original):
            return None, True
        evidence = changed & original
        if border_matters:
            h, w = probe.moved_grid.shape
            r, c = probe.cells[:, 0], probe.cells[:, 1]
            evidence &= (r > 0) & (c > 0) & (r < h - 1) & (c < w - 1)
        if not evidence.any():
            return None, False
        changed = evidence
    k = int(np.flatnonzero(changed)[0])
    return MoveWitness(probe, k, bool(original[k]), bool(moved[k])), False
