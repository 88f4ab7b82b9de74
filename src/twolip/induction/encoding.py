"""Demonstrations as text for the LLM prompts (paper Appendix E: "board structure, local views,
ray features, distances, and transition effects").

Everything here is derived from the game object and the demonstrations, never hand-written per
task: the environment description lists the game's tokens and rules and what clicking each kind
of cell did when tried on the demonstrated boards; each demonstrated step shows the clicked cell
and its token, a local view, rays in 8 directions, distances to rare tokens and the cells the
transition changed (computed with :meth:`Game.step_codes`).

Long demonstrations are cut to a character budget in a fixed order (see
:func:`encode_demonstrations`), and the text says exactly what was left out.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from twolip.data import Demonstration
from twolip.errors import TwolipError
from twolip.features.sandbox_worker import (
    HELPERS,
    SAFE_ATTRIBUTES,
    SAFE_BUILTIN_NAMES,
    SAFE_EXCEPTION_NAMES,
)
from twolip.games import Action, CodeGrid, Game

DIRECTIONS: tuple[tuple[str, int, int], ...] = (
    ("up", -1, 0),
    ("down", 1, 0),
    ("left", 0, -1),
    ("right", 0, 1),
    ("up-left", -1, -1),
    ("up-right", -1, 1),
    ("down-left", 1, -1),
    ("down-right", 1, 1),
)
"""The 8 ray directions as (name, row step, column step); row 0 is the top row."""

LOCAL_RADIUS = 2
"""Local views are (2 * radius + 1) squares around the clicked cell: 5x5."""
RARE_MAX_CELLS = 4
"""A token is *rare* in a state when it fills 1 to this many cells (agents, stars, kings...)."""
MAX_LISTED_CHANGES = 12
"""Changed cells listed per transition; the rest are counted."""
PROBES_PER_TOKEN = 12
"""Cells of each token clicked per first state when describing what a click does."""
OFF_GRID = "~"
"""Local-view symbol of a cell beyond the border (no game uses it as a token symbol)."""


# ------------------------------------------------------------------------------ small pieces
def background_code(game: Game) -> int:
    """The code rays look through: ``empty`` when the game has it, else the first token."""
    return game.code.get("empty", 0)


def _sym(game: Game) -> dict[int, str]:
    legend = game.legend()
    by_token = {tok: s for s, tok in legend.items()}
    return {game.code[tok]: by_token[tok] for tok in game.tokens}


def legend_text(game: Game) -> str:
    """``'.' = empty, 'o' = token`` for the game's symbols."""
    return ", ".join(f"'{s}' = {tok}" for s, tok in game.legend().items())


def grid_text(game: Game, codes: CodeGrid, indent: str = "  ") -> str:
    """The grid as symbols (game.to_text) with row numbers and a column ruler."""
    h, w = codes.shape
    rows = game.to_text(codes).split("\n")
    pad = len(str(h - 1))
    lines = []
    if w > 10:
        tens = "".join(str(j // 10) if j % 10 == 0 else " " for j in range(w))
        lines.append(f"{indent}{' ' * pad} |{tens.rstrip()}")
    lines.append(f"{indent}{' ' * pad} |{''.join(str(j % 10) for j in range(w))}")
    lines.extend(f"{indent}{i:>{pad}} |{row}" for i, row in enumerate(rows))
    return "\n".join(lines)


def local_view(
    game: Game, codes: CodeGrid, cell: Action, radius: int = LOCAL_RADIUS, indent: str = "  "
) -> str:
    """The square around ``cell``, the clicked cell in brackets, off-grid cells as ``~``."""
    sym = _sym(game)
    h, w = codes.shape
    r, c = cell
    lines = []
    for i in range(r - radius, r + radius + 1):
        parts = []
        for j in range(c - radius, c + radius + 1):
            ch = sym[int(codes[i, j])] if 0 <= i < h and 0 <= j < w else OFF_GRID
            parts.append(f"[{ch}]" if (i, j) == (r, c) else f" {ch} ")
        lines.append(indent + "".join(parts).rstrip())
    return "\n".join(lines)


@dataclass(frozen=True)
class Ray:
    """What a walk from the clicked cell meets first: a non-background token or the border.

    ``distance`` counts steps: a token in the neighbouring cell is at 1; ``token`` None means the
    walk left the grid at step ``distance`` (so ``distance - 1`` background cells lie between).
    """

    direction: str
    token: str | None
    distance: int

    def __str__(self) -> str:
        what = self.token if self.token is not None else "border"
        return f"{self.direction}={what}@{self.distance}"


def rays(game: Game, codes: CodeGrid, cell: Action) -> list[Ray]:
    """The first non-background cell (or the border) in each of the 8 directions."""
    h, w = codes.shape
    bg = background_code(game)
    out = []
    for name, dr, dc in DIRECTIONS:
        i, j, k = cell[0] + dr, cell[1] + dc, 1
        while 0 <= i < h and 0 <= j < w and int(codes[i, j]) == bg:
            i, j, k = i + dr, j + dc, k + 1
        token = game.tokens[int(codes[i, j])] if 0 <= i < h and 0 <= j < w else None
        out.append(Ray(name, token, k))
    return out


def rays_text(game: Game, codes: CodeGrid, cell: Action) -> str:
    return ", ".join(str(ray) for ray in rays(game, codes, cell))


def rare_tokens(game: Game, codes: CodeGrid) -> list[int]:
    """Codes of the non-background tokens that fill 1..RARE_MAX_CELLS cells, in token order."""
    counts = np.bincount(codes.ravel(), minlength=len(game.tokens))
    bg = background_code(game)
    return [t for t in range(len(game.tokens)) if t != bg and 0 < counts[t] <= RARE_MAX_CELLS]


def nearest_text(game: Game, codes: CodeGrid, cell: Action) -> str:
    """Manhattan distance and offset from ``cell`` to the nearest other cell of each rare
    token (the clicked cell itself is left out: its token is stated with the click)."""
    parts = []
    r, c = cell
    for t in rare_tokens(game, codes):
        rr, cc = np.nonzero(codes == t)
        other = (rr != r) | (cc != c)
        if not other.any():
            parts.append(f"{game.tokens[t]} only at the clicked cell")
            continue
        rr, cc = rr[other], cc[other]
        d = np.abs(rr - r) + np.abs(cc - c)
        k = int(np.argmin(d))
        parts.append(
            f"{game.tokens[t]} {int(d[k])} at ({int(rr[k])}, {int(cc[k])}), "
            f"offset ({int(rr[k]) - r:+d}, {int(cc[k]) - c:+d})"
        )
    return "; ".join(parts) if parts else "(no rare token on this board)"


@dataclass
class Transition:
    """What one click did: the changed cells ``(r, c, old token, new token)``, reward, done."""

    changes: list[tuple[int, int, str, str]]
    reward: float
    done: bool
    error: str | None = None


def transition(game: Game, codes: CodeGrid, action: Action) -> Transition:
    """Apply ``action`` with ``game.step_codes`` (never mutating ``codes``) and diff the grids."""
    try:
        nxt, reward, done = game.step_codes(codes, action)
    except TwolipError as exc:
        return Transition([], 0.0, False, f"{type(exc).__name__}: {exc}")
    rr, cc = np.nonzero(nxt != codes)
    changes = [
        (int(i), int(j), game.tokens[int(codes[i, j])], game.tokens[int(nxt[i, j])])
        for i, j in zip(rr, cc, strict=True)
    ]
    return Transition(changes, float(reward), bool(done))


def transition_text(t: Transition, limit: int = MAX_LISTED_CHANGES) -> str:
    if t.error is not None:
        return f"the game refuses this click ({t.error})"
    if not t.changes:
        head = "nothing changed"
    else:
        listed = ", ".join(f"({i}, {j}) {a}->{b}" for i, j, a, b in t.changes[:limit])
        more = len(t.changes) - limit
        head = f"{len(t.changes)} cell(s) changed: {listed}" + (
            f", and {more} more" if more > 0 else ""
        )
    return f"{head}; reward {t.reward:g}; {'game over' if t.done else 'game goes on'}"


def click_text(game: Game, codes: CodeGrid, cell: Action, indent: str = "    ") -> str:
    """Everything about one click except the full grid: view, rays, distances, effect."""
    r, c = cell
    return "\n".join(
        [
            f"{indent}local view (rows {r - LOCAL_RADIUS}..{r + LOCAL_RADIUS}, columns "
            f"{c - LOCAL_RADIUS}..{c + LOCAL_RADIUS}):",
            local_view(game, codes, cell, indent=indent + "  "),
            f"{indent}rays: {rays_text(game, codes, cell)}",
            f"{indent}nearest rare tokens: {nearest_text(game, codes, cell)}",
            f"{indent}effect: {transition_text(transition(game, codes, cell))}",
        ]
    )


def state_differences(game: Game, a: CodeGrid, b: CodeGrid, limit: int = MAX_LISTED_CHANGES) -> str:
    """The cells where two states differ, as ``(r, c) tokA/tokB`` (or their sizes if unequal)."""
    if a.shape != b.shape:
        return f"different sizes ({a.shape[0]}x{a.shape[1]} vs {b.shape[0]}x{b.shape[1]})"
    rr, cc = np.nonzero(a != b)
    if len(rr) == 0:
        return "identical boards"
    listed = ", ".join(
        f"({int(i)}, {int(j)}) {game.tokens[int(a[i, j])]}/{game.tokens[int(b[i, j])]}"
        for i, j in zip(rr[:limit], cc[:limit], strict=True)
    )
    more = len(rr) - limit
    return f"{len(rr)} cell(s) differ: {listed}" + (f", and {more} more" if more > 0 else "")


# ------------------------------------------------------------------------------ environment
def feature_interface() -> str:
    """The feature-function contract, generated from the sandbox's allowlists."""
    helpers = ", ".join(f"{name}(r, c, s)" for name in HELPERS)
    return "\n".join(
        [
            "A feature is Python source defining exactly one function `def f(s, a):` that "
            "returns True or False (any function name works; no code outside the function).",
            "- s: the grid, a read-only 2-D numpy array of token strings, row 0 at the top; "
            "s[r][c] and s[r, c] both work, len(s) is the number of rows, len(s[0]) the number "
            "of columns, s.shape is (rows, columns).",
            "- a: the candidate click (row, col), a tuple of two ints.",
            f"- builtins: {', '.join(SAFE_BUILTIN_NAMES)}; exceptions: "
            f"{', '.join(SAFE_EXCEPTION_NAMES)}.",
            f"- helpers: {helpers} (out_of_bounds is True off the grid; neighbors4/neighbors8 "
            "list the on-grid neighbour cells).",
            f"- attributes and methods (read only): {', '.join(sorted(SAFE_ATTRIBUTES))}.",
            "- Not allowed (the feature is rejected before it runs): imports, any name not "
            "listed here (no eval, exec, getattr, open, type, print, numpy), names or attributes "
            "containing '__', classes, global/nonlocal, yield, with, async and match. Plain "
            "loops, comparisons and helper functions defined inside f are fine.",
            "- A feature that raises or runs too long on an example is rejected; check bounds "
            "with out_of_bounds before indexing.",
        ]
    )


def _probe_cells(codes: CodeGrid, t: int) -> list[Action]:
    rr, cc = np.nonzero(codes == t)
    if len(rr) > PROBES_PER_TOKEN:
        pick = np.linspace(0, len(rr) - 1, PROBES_PER_TOKEN).round().astype(int)
        rr, cc = rr[pick], cc[pick]
    return [(int(i), int(j)) for i, j in zip(rr, cc, strict=True)]


def click_effects(game: Game, demos: Sequence[Demonstration]) -> list[str]:
    """One line per token: what clicking cells of that token did on the demos' first states."""
    tried: Counter[str] = Counter()
    changed: Counter[str] = Counter()
    refused: Counter[str] = Counter()
    at_cell: dict[str, Counter[str]] = {}
    elsewhere: dict[str, Counter[str]] = {}
    for demo in demos:
        if not demo.states:
            continue
        first = demo.states[0]
        for t in range(len(game.tokens)):
            tok = game.tokens[t]
            for cell in _probe_cells(first, t):
                tried[tok] += 1
                tr = transition(game, first, cell)
                if tr.error is not None:
                    refused[tok] += 1
                    continue
                if tr.changes or tr.reward or tr.done:
                    changed[tok] += 1
                for i, j, old, new in tr.changes:
                    kinds = at_cell if (i, j) == cell else elsewhere
                    kinds.setdefault(tok, Counter())[f"{old}->{new}"] += 1
    lines = []
    for tok in game.tokens:
        n = tried[tok]
        if n == 0:
            continue
        if changed[tok] == 0 and refused[tok] == 0:
            lines.append(f"- clicking {tok}: nothing changed in {n} tries")
            continue
        parts = [f"the grid changed in {changed[tok]} of {n} tries"]
        if refused[tok]:
            parts.append(f"the game refused {refused[tok]}")
        if tok in at_cell:
            top = ", ".join(f"{k} x{v}" for k, v in at_cell[tok].most_common(3))
            parts.append(f"clicked cell: {top}")
        if tok in elsewhere:
            top = ", ".join(f"{k} x{v}" for k, v in elsewhere[tok].most_common(3))
            parts.append(f"other cells: {top}")
        lines.append(f"- clicking {tok}: " + "; ".join(parts))
    return lines


def expert_summary(game: Game, demos: Sequence[Demonstration]) -> str:
    """Which tokens the expert clicked and how much its clicks changed."""
    clicked: Counter[str] = Counter()
    sizes = []
    rewards = 0
    for demo in demos:
        for codes, action in zip(demo.states, demo.actions, strict=True):
            clicked[game.tokens[int(codes[action])]] += 1
            tr = transition(game, codes, action)
            sizes.append(len(tr.changes))
            rewards += tr.reward > 0
    if not sizes:
        return "The demonstrations hold no steps."
    tokens = ", ".join(f"{tok} {n}" for tok, n in clicked.most_common())
    won = sum(d.success for d in demos)
    return (
        f"Over {len(demos)} demonstration(s) the expert clicked {len(sizes)} times: {tokens}. "
        f"Each expert click changed {min(sizes)} to {max(sizes)} cells "
        f"(mean {np.mean(sizes):.1f}); {rewards} click(s) paid a positive reward; "
        f"{won} of {len(demos)} demonstration(s) ended in a win."
    )


def environment_description(game: Game, demos: Sequence[Demonstration]) -> str:
    """The task as the prompts describe it: grid, tokens, rules, click effects, expert summary."""
    shapes = sorted({d.states[0].shape for d in demos if d.states})
    sizes = ", ".join(f"{h}x{w}" for h, w in shapes) or "none"
    lines = [
        f"Task: {game.name}. A state is a grid of cells, each holding one token; row 0 is the "
        "top row and column 0 the left column. Grid sizes vary between instances (in these "
        f"demonstrations: {sizes}), so features must not assume a size or fixed positions.",
        "An action clicks one cell (row, col); any cell may be clicked. The expert makes one "
        "click per step.",
        f"Tokens: {', '.join(game.tokens)}. Symbols in the grids below: {legend_text(game)}.",
        f"Rules: {game.rules}",
    ]
    if game.versus_computer:
        lines.append(
            "A built-in computer player replies inside the same step, so the effect of a click "
            "includes the computer's reply."
        )
    effects = click_effects(game, demos)
    if effects:
        lines.append(
            "What a click does, tried on cells of every token in each demonstration's first "
            "state (changes are old->new token, with counts):"
        )
        lines.extend(effects)
    lines.append(expert_summary(game, demos))
    return "\n".join(lines)


# ------------------------------------------------------------------------------ demonstrations
@dataclass
class EncodedDemos:
    """Demonstrations as text within a budget; ``omitted`` says what was cut, one note each."""

    text: str
    omitted: list[str] = field(default_factory=list)
    steps_shown: int = 0
    steps_total: int = 0


HOW_TO_READ = (
    "How to read a step: the click (row, col) and the token of the clicked cell; the local view "
    f"around it ([x] = the clicked cell, {OFF_GRID} = beyond the border); rays: for each of the 8 "
    "directions the first non-empty cell met walking from the click, as direction=token@steps, "
    "or border@steps when the walk leaves the grid first; nearest rare tokens (tokens with at "
    f"most {RARE_MAX_CELLS} cells): Manhattan distance, position and offset (dr, dc) of the "
    "nearest one other than the clicked cell; effect: the cells the transition changed "
    "(old->new), the reward and whether the game ended."
)


def _step_header(game: Game, codes: CodeGrid, action: Action, t: int, n: int) -> str:
    tok = game.tokens[int(codes[action])]
    return f"Step {t} of {n}: the expert clicks ({action[0]}, {action[1]}), which holds {tok}"


@dataclass
class _Demo:
    header: str
    steps: list[tuple[str, str, str]]  # (header, grid block, click block) per step


def _prepare(game: Game, demos: Sequence[Demonstration]) -> list[_Demo]:
    out = []
    for d, demo in enumerate(demos):
        n = len(demo.actions)
        shape = demo.states[0].shape if demo.states else (0, 0)
        header = (
            f"=== Demonstration {d + 1} (instance {demo.instance_id}, {shape[0]}x{shape[1]} "
            f"grid, {n} step(s), {'won' if demo.success else 'not won'}) ==="
        )
        steps = []
        for t, (codes, action) in enumerate(zip(demo.states, demo.actions, strict=True)):
            steps.append(
                (
                    _step_header(game, codes, action, t, n),
                    "  grid before the click:\n" + grid_text(game, codes, indent="    "),
                    click_text(game, codes, action),
                )
            )
        out.append(_Demo(header, steps))
    return out


def _span(what: str, first: int, last: int) -> str:
    """``step 3`` or ``steps 3-7 (5 steps)``."""
    if first == last:
        return f"{what} {first}"
    return f"{what}s {first}-{last} ({last - first + 1} {what}s)"


def _assemble(
    demos: list[_Demo], grids: str, keep: int | None, max_demos: int
) -> tuple[str, list[str], int]:
    """Text of the first ``max_demos`` demos; ``grids`` is "all" or "first"; ``keep`` None keeps
    every step, else the first and last ``keep`` steps of each demo."""
    parts = [HOW_TO_READ]
    notes: list[str] = []
    shown = 0
    for d, demo in enumerate(demos[:max_demos]):
        parts.append(demo.header)
        n = len(demo.steps)
        if keep is None or 2 * keep >= n:
            kept = list(range(n))
        else:
            kept = [*range(keep), *range(n - keep, n)]
            notes.append(f"demonstration {d + 1}: {_span('step', keep, n - keep - 1)} omitted")
        for t in range(n):
            if t not in kept:
                if keep is not None and t == keep:
                    span = _span("step", keep, n - keep - 1)
                    parts.append(f"[{span} omitted to fit the prompt budget]")
                continue
            header, grid, click = demo.steps[t]
            parts.append(header)
            if grids == "all" or t == 0:
                parts.append(grid)
            parts.append(click)
            shown += 1
    if grids != "all":
        notes.insert(0, "full grids shown only for the first state of each demonstration")
    if max_demos < len(demos):
        notes.append(f"{_span('demonstration', max_demos + 1, len(demos))} omitted entirely")
    if notes:
        parts.insert(0, "Omitted to fit the prompt budget: " + "; ".join(notes) + ".")
    return "\n".join(parts), notes, shown


def encode_demonstrations(game: Game, demos: Sequence[Demonstration], budget: int) -> EncodedDemos:
    """The demonstrations as text of at most ``budget`` characters.

    Cuts, in this order, until the text fits: (1) full grids for every state but the first of
    each demonstration; (2) middle steps, keeping the first and last ``k`` steps of every
    demonstration for the largest ``k`` that fits; (3) whole demonstrations from the last;
    (4) the text itself, at the budget, with a marker. Each cut is named in a note at the top of
    the text and in ``omitted``.
    """
    prepared = _prepare(game, demos)
    total = sum(len(d.steps) for d in prepared)
    longest = max((len(d.steps) for d in prepared), default=0)
    attempts: list[tuple[str, int | None, int]] = [("all", None, len(prepared))]
    attempts.append(("first", None, len(prepared)))
    attempts.extend(("first", k, len(prepared)) for k in range((longest - 1) // 2, 0, -1))
    attempts.extend(("first", 1, m) for m in range(len(prepared) - 1, 0, -1))
    text, shown = "", 0
    notes: list[str] = []
    for grids, keep, max_demos in attempts:
        text, notes, shown = _assemble(prepared, grids, keep, max_demos)
        if len(text) <= budget:
            return EncodedDemos(text, notes, shown, total)
    marker = "\n[... demonstration text cut here to fit the prompt budget]"
    cut = max(0, budget - len(marker))
    notes = [*notes, f"the text after character {cut} was cut"]
    text = (text[:cut] + marker)[: max(0, budget)]
    return EncodedDemos(text, notes, shown, total)
