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
from twolip.errors import InvalidGridError
from twolip.features.sandbox_worker import (
    HELPERS,
    SAFE_ATTRIBUTES,
    SAFE_BUILTIN_NAMES,
    SAFE_EXCEPTION_NAMES,
)
from twolip.games import Action, CodeGrid, Game
from twolip.llm.views import (
    OFF_GRID,
    RARE_MAX_CELLS,
    click_text,
    grid_text,
    legend_text,
    transition,
)

PROBES_PER_TOKEN = 12
"""Cells of each token clicked per first state when describing what a click does."""


# ------------------------------------------------------------------------------ checks
def check_demo_tokens(game: Game, demos: Sequence[Demonstration]) -> None:
    """Refuse demonstrations recorded on another game (their token codes would be misread)."""
    top = max((int(s.max()) for d in demos for s in d.states), default=0)
    if top >= len(game.tokens):
        raise InvalidGridError(
            f"the demonstrations hold token code {top} but {game.name} has only "
            f"{len(game.tokens)} tokens; pass the game the demonstrations were recorded on"
        )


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
