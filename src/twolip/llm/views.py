"""One game state as text for LLM prompts: the grid, a local view, rays, nearest rare tokens and
what a click changed (paper Appendix E). Derived from the game object, never hand-written per task.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from twolip.errors import TwolipError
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
OFF_GRID = "~"
"""Local-view symbol of a cell beyond the border (no game uses it as a token symbol)."""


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
