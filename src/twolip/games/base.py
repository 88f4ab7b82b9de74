"""The game interface every task implements.

The public API speaks tokens: a state is a 2-D numpy array of token strings (row 0 at the top)
and an action is a click ``(row, col)``. Internally every game works on integer-coded grids
(``int8`` codes indexing :attr:`Game.tokens`), which is what the hot loops use: subclasses only
implement the ``*_codes`` methods, and the token-level methods are thin wrappers around them.
"""

from __future__ import annotations

import inspect
import math
from abc import ABC, abstractmethod
from collections.abc import Mapping, Sequence
from typing import Any, ClassVar

import numpy as np
import numpy.typing as npt

from twolip.bounds import BOUNDS
from twolip.bounds import check as check_bound
from twolip.errors import (
    ExpertError,
    GenerationError,
    InvalidActionError,
    InvalidGridError,
    InvalidSettingsError,
    UnsupportedStateError,
)
from twolip.games.grids import MAX_SIDE, Action, CodeGrid, TokenGrid, as_cell
from twolip.games.render import render_codes
from twolip.games.rollout import DEFAULT_HORIZON, rollout_codes
from twolip.games.sprites import CELL, Image, Sprite, default_sprites, draw_sprite
from twolip.games.symmetry import GroupElement, Symmetry, symmetry_group
from twolip.settings_checks import check_integer


def parse_scale(text: str) -> tuple[float, float]:
    """``"LO,HI"`` (e.g. ``"1,2"``) as the ``scale`` pair of :meth:`Game.generate_codes`."""
    parts = str(text).replace(":", ",").split(",")
    try:
        if len(parts) != 2:
            raise ValueError
        lo, hi = float(parts[0]), float(parts[1])
    except ValueError:
        raise InvalidSettingsError(
            f"expected a scale LO,HI of two numbers (the longer side as a multiple of the largest "
            f"canonical side), got {text!r}; e.g. 1,2 for boards up to twice the canonical size"
        ) from None
    if not (math.isfinite(lo) and math.isfinite(hi) and 0 < lo <= hi):
        raise InvalidSettingsError(
            f"expected a scale LO,HI with 0 < LO <= HI, got {text!r}; e.g. 1,2 for boards up to "
            "twice the canonical size"
        )
    return lo, hi


class Game(ABC):
    """A grid game: tokens, dynamics, an expert, instances.

    A new game needs its :attr:`tokens`, :meth:`step_codes`, :meth:`expert_codes` and a layout
    generator (:meth:`draw_codes`); everything else has a working default that a game may
    declare instead: its :attr:`rules` (default: the class docstring), :attr:`symbols` and
    :attr:`styles` (how tokens print and draw), :attr:`symmetries`, :attr:`padding_keeps_rule`,
    :attr:`horizon` and its canonical instances (default: :attr:`num_canonical` layouts of its
    own generator).

    Games hold no state: every method is a pure function of its arguments, and ``step`` never
    mutates its input. Get the shared instance of a task with :func:`twolip.games.get_game`.
    """

    name: str = ""
    """The task's name (default: the class name; a game registered under another name takes
    that one)."""
    tokens: ClassVar[tuple[str, ...]]
    """Token names; a token's code is its index here, and code 0 is the background."""
    rules: str = ""
    """A few sentences on what a click does and what wins, for docs and LLM prompts (default:
    the class docstring)."""
    symbols: ClassVar[Mapping[str, str]] = {}
    """Token -> the one character :meth:`to_text` prints for it; a token left out gets one
    derived from its name (``empty`` prints as ``.``)."""
    styles: ClassVar[Mapping[str, Sprite]] = {}
    """Token -> its :class:`~twolip.games.sprites.Sprite` in pictures; a token left out gets a
    distinct coloured shape."""
    symmetries: ClassVar[tuple[Symmetry, ...]] = ()
    """The turns and reflections under which the expert acts as the moved image of itself, up
    to clicks of the same outcome (:class:`~twolip.games.symmetry.Symmetry`, with the tokens
    they rename): a demonstration seen through one is another demonstration, which few-shot
    learning adds. :func:`~twolip.games.check_game` tests each on the expert's rollouts."""
    horizon: ClassVar[int] = DEFAULT_HORIZON
    """Steps an episode may take before it counts as lost (demonstrations, evaluation,
    generation, the gymnasium environment's truncation)."""
    num_canonical: ClassVar[int] = 20
    """How many canonical instances there are: 0-9 train the paper's policies, 10-19 test them."""
    canonical_seed: ClassVar[int] = 0
    """Seed of the default canonical instances (the game's own generator)."""
    border_matters: ClassVar[bool] = False
    """Whether being next to the board's edge is part of the rule (a pile stands on the bottom
    row, a king in a corner is trapped). Without it the learner is not offered tests of the
    cells just off the grid, which would read the demonstrations' board sizes as meaning."""
    padding_keeps_rule: ClassVar[bool | None] = None
    """Whether a board placed inside a larger one, the new cells holding the background token
    (code 0), is the same task: the expert clicks the moved cell of its own click
    (:class:`~twolip.games.padding.Padding`). None (the default) reads it from
    :attr:`border_matters`: padding keeps the rule exactly when the border does not matter.
    :func:`~twolip.games.check_game` tests it on the expert's rollouts, and the feature checks
    refuse a feature whose verdicts change when a demonstration's board is padded."""
    versus_computer: ClassVar[bool] = False
    """True when a built-in opponent replies inside ``step`` (TwoPileNim, CheckmateTactic, Chase)."""
    required_pieces: ClassVar[dict[str, tuple[int, int | None]]] = {}
    """Token -> (min count, max count or None) that every valid state of the task satisfies."""
    dsl_values: ClassVar[tuple[str, ...] | None] = None
    """The original's DSL VALUE list (``env_settings.get_object_types``, None omitted), which
    fixes the oracle DSL's enumeration order: it differs from the token order for Chase and
    ReachForTheStar, and CheckmateTactic's lacks ``highlighted_black_king``. None: the tokens."""

    @property
    def dsl_tokens(self) -> tuple[str, ...]:
        """The tokens in the order the oracle DSL enumerates them (see :attr:`dsl_values`)."""
        return self.dsl_values if self.dsl_values is not None else self.tokens

    @property
    def keeps_rule_when_padded(self) -> bool:
        """:attr:`padding_keeps_rule` as declared, else ``not border_matters``."""
        declared = self.padding_keeps_rule
        return not self.border_matters if declared is None else bool(declared)

    @property
    def mirror_symmetric(self) -> bool:
        """Whether a left-right mirror is among :attr:`symmetries`."""
        return self.symmetry("flip_lr") is not None

    _symmetry_group: tuple[tuple[Symmetry, ...], tuple[GroupElement, ...]] | None

    @property
    def symmetry_group(self) -> tuple[GroupElement, ...]:
        """Every composition of the declared :attr:`symmetries` (the identity first), as the
        program grammar's ``any_symmetry`` reads it."""
        declared = tuple(self.symmetries)
        if self._symmetry_group is None or self._symmetry_group[0] != declared:
            self._symmetry_group = (declared, symmetry_group(declared, self.tokens))
        return self._symmetry_group[1]

    def symmetry(self, transform: str) -> Symmetry | None:
        """The declared symmetry of ``transform`` (e.g. ``"flip_lr"``), or None."""
        return next((s for s in self.symmetries if s.transform == transform), None)

    def __init__(self, name: str | None = None) -> None:
        cls = type(self)
        self.name = name or cls.name or cls.__name__
        self.rules = cls.rules or " ".join((inspect.getdoc(cls) or "").split())
        self.code: dict[str, int] = {tok: i for i, tok in enumerate(self.tokens)}
        self._token_array: TokenGrid = np.array(self.tokens, dtype=object)
        order = np.argsort(np.array(self.tokens, dtype=str))
        self._sorted_tokens = np.array(self.tokens, dtype=str)[order]
        self._sorted_codes = order.astype(np.int8)
        self._symbols = _derive_symbols(self.tokens, self.symbols)
        defaults = default_sprites(len(self.tokens))
        self.sprites: tuple[Sprite, ...] = tuple(
            self.styles.get(t, defaults[i]) for i, t in enumerate(self.tokens)
        )
        """Each code's sprite: :attr:`styles`, or the default for a token it leaves out."""
        self._canonical: tuple[CodeGrid, ...] | None = None
        self._symmetry_group = None

    # ----------------------------------------------------------------- hot path (codes)
    @abstractmethod
    def step_codes(self, codes: CodeGrid, action: Action) -> tuple[CodeGrid, float, bool]:
        """Apply a click (and the opponent's reply, if any); never mutates ``codes``.

        ``action`` is already checked to lie on the grid.
        """

    @abstractmethod
    def expert_codes(self, codes: CodeGrid) -> Action:
        """The expert's click in this state."""

    def expert_options_codes(self, codes: CodeGrid) -> list[Action]:
        """Every click the expert counts as right in this state, its own first. A game whose
        expert picks one of several equally good clicks (the first of the gems in reading
        order, any of which would do) lists them all, so that a declared symmetry is checked
        against the set rather than the expert's one pick. Default: the expert's click."""
        return [self.expert_codes(codes)]

    def canonical_codes(self) -> list[CodeGrid]:
        """The canonical instances, in order (fresh copies). The paper's games return the
        original benchmark's 20; the default draws :attr:`num_canonical` layouts from
        ``numpy.random.default_rng(canonical_seed)`` with :meth:`generate_codes`."""
        if self._canonical is None:
            drawn = self.generate_codes(
                self.num_canonical, np.random.default_rng(self.canonical_seed)
            )
            for grid in drawn:
                grid.setflags(write=False)
            self._canonical = tuple(drawn)
        return [g.copy() for g in self._canonical]

    GENERATE_TRIES: ClassVar[int] = 100
    """Draws per generated instance before giving up (the generators almost never redraw)."""
    MIN_GENERATED_SIDE: ClassVar[int] = 2
    """The smallest longer side :meth:`draw_sized_codes` can draw (a ``scale`` whose range ends
    below it is refused)."""

    @abstractmethod
    def draw_codes(self, rng: np.random.Generator) -> CodeGrid | None:
        """One random layout of the task's generator, or None when the draw does not fit."""

    def draw_sized_codes(self, rng: np.random.Generator, sides: tuple[int, int]) -> CodeGrid | None:
        """One random layout meant to have its longer side in ``sides`` (inclusive), or None.

        :meth:`generate_codes` rejects any layout outside the range, so the default simply draws
        :meth:`draw_codes` layouts, which only works where the task's own generator reaches
        those sizes often; games override it to draw there.
        """
        return self.draw_codes(rng)

    @property
    def draws_sizes(self) -> bool:
        """Whether the game draws layouts of a chosen size (it overrides
        :meth:`draw_sized_codes`); without it, ``scale`` only keeps the layouts of
        :meth:`draw_codes` that happen to fit."""
        return type(self).draw_sized_codes is not Game.draw_sized_codes

    @property
    def canonical_max_side(self) -> int:
        """The longest side of any canonical instance: the unit of ``scale``."""
        return max(max(c.shape) for c in self.canonical_codes())

    def side_range(self, scale: tuple[float, float]) -> tuple[int, int]:
        """The longer-side range ``scale = (lo, hi)`` asks for: ``ceil(lo * S) .. floor(hi * S)``
        cells, S being :attr:`canonical_max_side`. Refuses ranges no board can meet.
        """
        try:
            lo, hi = (float(x) for x in scale)
        except (TypeError, ValueError):
            raise InvalidSettingsError(
                f"{self.name}: scale must be a pair (lo, hi) of numbers, got {scale!r}; e.g. "
                "(1, 2) for boards whose longer side is 1 to 2 times the largest canonical side"
            ) from None
        if not (math.isfinite(lo) and math.isfinite(hi) and 0 < lo <= hi):
            raise InvalidSettingsError(
                f"{self.name}: scale needs finite 0 < lo <= hi, got ({lo:g}, {hi:g}); e.g. (1, 2) "
                "for boards 1 to 2 times the largest canonical side"
            )
        side = self.canonical_max_side
        a, b = (
            max(math.ceil(lo * side - 1e-9), self.MIN_GENERATED_SIDE),
            math.floor(hi * side + 1e-9),
        )
        if b > MAX_SIDE:
            raise InvalidSettingsError(
                f"{self.name}: scale ({lo:g}, {hi:g}) asks for sides up to {b} cells (the largest "
                f"canonical side is {side}), above the {MAX_SIDE}-cell limit; use hi <= "
                f"{math.floor(MAX_SIDE / side * 100) / 100:g}"
            )
        if a > b:
            raise InvalidSettingsError(
                f"{self.name}: scale ({lo:g}, {hi:g}) leaves no board size: longer sides "
                f"{math.ceil(lo * side - 1e-9)}..{b} cells (the largest canonical side is {side}, "
                f"the generator's smallest {self.MIN_GENERATED_SIDE}); widen the range"
            )
        return a, b

    def solves_codes(self, codes: CodeGrid, horizon: int | None = None) -> bool:
        """Whether the expert wins ``codes`` within ``horizon`` steps (default: the game's
        :attr:`horizon`; the expert's errors count as no).

        Games with a faster byte-level rollout override this.
        """
        horizon = self.horizon if horizon is None else horizon
        try:
            return rollout_codes(self, codes, self.expert_codes, horizon=horizon).success
        except (ExpertError, UnsupportedStateError):
            return False

    def generate_codes(
        self, n: int, rng: np.random.Generator, scale: tuple[float, float] | None = None
    ) -> list[CodeGrid]:
        """``n`` fresh instances, each solvable by the expert within :attr:`horizon` steps.

        Draws with :meth:`draw_codes` and keeps a layout only if :meth:`solves_codes`. With
        ``scale = (lo, hi)`` every instance's longer side is ``lo`` to ``hi`` times the largest
        canonical side (:meth:`side_range`), drawn by :meth:`draw_sized_codes`; e.g. ``(1, 2)``
        for boards larger than the canonical ones, up to twice their size.
        """
        sides = None if scale is None else self.side_range(scale)
        tries = self.GENERATE_TRIES if sides is None else self.GENERATE_TRIES * 10
        out: list[CodeGrid] = []
        for _ in range(n):
            for _ in range(tries):
                if sides is None:
                    codes = self.draw_codes(rng)
                else:
                    codes = self.draw_sized_codes(rng, sides)
                    if codes is not None and not sides[0] <= max(codes.shape) <= sides[1]:
                        codes = None
                if codes is not None and self.solves_codes(codes, self.horizon):
                    out.append(codes)
                    break
            else:
                where = "" if sides is None else f" with longer side {sides[0]}..{sides[1]}"
                fix = "" if sides is None else "; ask for a larger or wider scale"
                if sides is not None and not self.draws_sizes:
                    fix = (
                        "; this game draws no layouts of a chosen size (it has no "
                        "draw_sized_codes), so a scale keeps only its own layouts that fit"
                    )
                raise GenerationError(
                    f"{self.name}: no layout{where} the expert solves in {tries} draws{fix}"
                )
        return out

    def is_dead_end_codes(self, codes: CodeGrid) -> bool:
        """True when no sequence of clicks can win from here (evaluation stops early).

        The default never claims it; a game overrides it only where it is provable.
        """
        return False

    def check_pieces(self, codes: CodeGrid) -> list[str]:
        """Problems that make ``codes`` an invalid state of this task (empty when valid).

        The default checks :attr:`required_pieces`; games add task-specific checks.
        """
        problems = []
        counts = np.bincount(codes.ravel(), minlength=len(self.tokens))
        for tok, (lo, hi) in self.required_pieces.items():
            n = int(counts[self.code[tok]])
            if n < lo:
                problems.append(f"needs at least {lo} {tok!r} cell(s), found {n}")
            elif hi is not None and n > hi:
                problems.append(f"allows at most {hi} {tok!r} cell(s), found {n}")
        return problems

    # ------------------------------------------------------------------ encode / decode
    def encode(self, grid: Any) -> CodeGrid:
        """Token grid (nested lists or array of strings) -> ``int8`` codes; checks tokens and shape."""
        if isinstance(grid, np.ndarray) and grid.dtype == np.int8:
            raise InvalidGridError(
                f"{self.name}: expected a grid of token strings, got an int8 array; "
                "integer-coded grids go to the *_codes methods directly"
            )
        arr = _as_string_grid(grid, self.name)
        idx = np.searchsorted(self._sorted_tokens, arr)
        idx = np.clip(idx, 0, len(self._sorted_tokens) - 1)
        bad = self._sorted_tokens[idx] != arr
        if bad.any():
            unknown = sorted({str(t) for t in arr[bad]})
            raise InvalidGridError(
                f"{self.name}: unknown token(s) {', '.join(map(repr, unknown[:5]))}; "
                f"expected one of {', '.join(self.tokens)}"
            )
        return self._sorted_codes[idx]

    def decode(self, codes: CodeGrid) -> TokenGrid:
        """``int8`` codes -> a new 2-D object array of token strings."""
        out: TokenGrid = self._token_array[codes]
        return out

    def validate(self, grid: Any) -> CodeGrid:
        """Encode ``grid`` and check it is a valid state of this task; returns the codes."""
        codes = self.encode(grid)
        problems = self.check_pieces(codes)
        if problems:
            raise InvalidGridError(f"{self.name}: invalid grid: {'; '.join(problems)}")
        return codes

    def check_action(self, codes: CodeGrid, action: Any) -> Action:
        """Normalise ``action`` to a ``(row, col)`` tuple of ints on the grid, or raise."""
        cell = as_cell(action)
        if cell is None:
            raise InvalidActionError(
                f"{self.name}: expected an action (row, col) of two integers, got {action!r}"
            )
        ri, ci = cell
        h, w = codes.shape
        if not (0 <= ri < h and 0 <= ci < w):
            raise InvalidActionError(
                f"{self.name}: action {(ri, ci)} is off the {h}x{w} grid; "
                f"rows are 0..{h - 1} and columns 0..{w - 1}"
            )
        return ri, ci

    # ------------------------------------------------------------------ public token API
    def step(self, grid: Any, action: Any) -> tuple[TokenGrid, float, bool]:
        """Apply a click to a token grid: ``(next_grid, reward, done)``; the input is untouched."""
        codes = self.encode(grid)
        nxt, reward, done = self.step_codes(codes, self.check_action(codes, action))
        return self.decode(nxt), reward, done

    def expert(self, grid: Any) -> Action:
        """The expert's click on a token grid."""
        return self.expert_codes(self.encode(grid))

    def canonical_instances(self) -> list[TokenGrid]:
        """The canonical instances (0-9 train the paper's policies, 10-19 test them)."""
        return [self.decode(c) for c in self.canonical_codes()]

    def generate(
        self, n: int, seed: int, scale: tuple[float, float] | None = None
    ) -> list[TokenGrid]:
        """``n`` fresh instances, deterministic per ``seed``, each solvable by the expert;
        ``scale`` as in :meth:`generate_codes`."""
        check_integer("n", n, 0, maximum=BOUNDS["generated"].high, meaning=" (how many instances)")
        rng = np.random.default_rng(check_bound("seed", seed))
        return [self.decode(c) for c in self.generate_codes(n, rng, scale)]

    def to_text(self, grid: Any) -> str:
        """The grid as lines of one symbol per cell (see :meth:`legend`)."""
        codes = self._codes_of(grid)
        sym = np.array([self._symbols[t] for t in self.tokens], dtype="<U1")
        return "\n".join("".join(row) for row in sym[codes])

    def legend(self) -> dict[str, str]:
        """Symbol -> token for :meth:`to_text`."""
        return {self._symbols[t]: t for t in self.tokens}

    def symbol(self, token: str) -> str:
        """The character :meth:`to_text` prints for ``token``."""
        return self._symbols[token]

    def render(self, grid: Any, action: Action | None = None, cell: int = CELL) -> Image:
        """An RGB image (``uint8``, H x W x 3) of the grid, with the clicked cell outlined."""
        return render_codes(self.sprites, self._codes_of(grid), action, cell)

    def sprite(self, token: str, cell: int = CELL) -> Image:
        """The (read-only) picture of one token, as :meth:`render` draws it."""
        return draw_sprite(self.sprites[self.code[token]], cell)

    def _codes_of(self, grid: Any) -> CodeGrid:
        """A token grid encoded, or an ``int8`` code grid checked: a code that is no token's
        would index past the tokens (or, negative, wrap round to the last ones)."""
        if not _is_code_grid(grid):
            return self.encode(grid)
        n = len(self.tokens)
        if grid.ndim != 2 or grid.size == 0:
            raise InvalidGridError(
                f"{self.name}: expected a non-empty 2-D code grid, got an array of shape "
                f"{grid.shape}"
            )
        bad = (grid < 0) | (grid >= n)
        if bad.any():
            unknown = sorted({int(v) for v in grid[bad]})
            raise InvalidGridError(
                f"{self.name}: unknown code(s) {', '.join(map(str, unknown[:5]))}; expected codes "
                f"0..{n - 1}, one per token ({', '.join(self.tokens)}); encode token grids "
                "with encode()"
            )
        return grid

    def __repr__(self) -> str:
        return f"{type(self).__name__}()"


def _is_code_grid(grid: Any) -> bool:
    return isinstance(grid, np.ndarray) and grid.dtype == np.int8


def _as_string_grid(grid: Any, task: str) -> npt.NDArray[np.str_]:
    """Check the shape of a token grid and return it as a numpy unicode array."""
    if isinstance(grid, np.ndarray):
        if grid.ndim != 2:
            raise InvalidGridError(
                f"{task}: expected a 2-D grid, got an array of shape {grid.shape}"
            )
        rows: Sequence[Any] = grid.tolist()
    elif isinstance(grid, Sequence) and not isinstance(grid, str):
        rows = grid
    else:
        raise InvalidGridError(
            f"{task}: expected a grid (a list of rows), got {type(grid).__name__}"
        )
    if len(rows) == 0:
        raise InvalidGridError(f"{task}: the grid has no rows; expected at least one row")
    width = None
    for i, row in enumerate(rows):
        if not isinstance(row, Sequence) or isinstance(row, str):
            raise InvalidGridError(
                f"{task}: row {i} is a {type(row).__name__}, expected a list of token strings"
            )
        if len(row) == 0:
            raise InvalidGridError(f"{task}: row {i} is empty; every row needs at least one cell")
        if width is None:
            width = len(row)
        elif len(row) != width:
            raise InvalidGridError(
                f"{task}: ragged grid: row 0 has {width} cells but row {i} has {len(row)}; "
                "every row must have the same length"
            )
        for cell in row:
            if not isinstance(cell, str):
                raise InvalidGridError(
                    f"{task}: row {i} holds {cell!r} ({type(cell).__name__}); "
                    "expected token strings such as 'empty'"
                )
    assert width is not None
    if len(rows) > MAX_SIDE or width > MAX_SIDE:
        raise InvalidGridError(
            f"{task}: the grid is {len(rows)}x{width}, larger than the {MAX_SIDE}x{MAX_SIDE} limit"
        )
    return np.array(rows, dtype=str)


_SYMBOL_POOL = "".join(chr(c) for c in range(33, 127) if chr(c) not in "\"'\\`")


def _derive_symbols(tokens: Sequence[str], declared: Mapping[str, str]) -> dict[str, str]:
    """Each token's text symbol: the declared one, else the first free character of its name
    (lower case, then upper case), ``.`` for ``empty``, else the first free printable one."""
    out = {t: declared[t] for t in tokens if t in declared}
    used = set(out.values())
    for token in tokens:
        if token in out:
            continue
        name = "".join(ch for ch in token if ch.isalnum())
        wanted = (["."] if token == "empty" else []) + [
            *(ch.lower() for ch in name),
            *(ch.upper() for ch in name),
            *_SYMBOL_POOL,
        ]
        out[token] = next((ch for ch in wanted if ch not in used), "?")
        used.add(out[token])
    return out
