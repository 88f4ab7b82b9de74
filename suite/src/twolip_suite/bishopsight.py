"""BishopSight: a bishop collects gems it sees along a diagonal.

The layouts chain the gems so that at every step the bishop sees exactly one of them: the
others lie off its diagonals or behind a wall or another gem. Walls also stand on the
diagonals themselves. The training layouts only hop down-right or up-left, one to three cells,
so the gems there all lie on one diagonal line; the test layouts hop along all four diagonals,
up to seven cells, on larger boards, and hide later gems behind walls.
"""

from __future__ import annotations

from typing import ClassVar, cast

import numpy as np

from twolip.errors import ExpertError, InvalidGridError
from twolip.games import Action, CodeGrid, Sprite, Symmetry
from twolip.games.symmetry import TRANSFORMS, Transform
from twolip_suite.base import SuiteGame

EMPTY, BISHOP, GEM, WALL = range(4)
DIAGONALS: tuple[tuple[int, int], ...] = ((1, 1), (1, -1), (-1, 1), (-1, -1))
TRAIN_DIAGONALS: tuple[tuple[int, int], ...] = ((1, 1), (-1, -1))
"""The training layouts' hops: down-right and up-left only."""


def _bishop(codes: CodeGrid) -> Action:
    cells = np.argwhere(codes == BISHOP)
    if len(cells) != 1:
        raise InvalidGridError(f"BishopSight: expected one 'bishop', found {len(cells)}")
    return int(cells[0][0]), int(cells[0][1])


def _between(a: Action, b: Action) -> list[Action]:
    """The cells strictly between two cells of one diagonal."""
    k = abs(b[0] - a[0])
    dr, dc = (b[0] - a[0]) // k, (b[1] - a[1]) // k
    return [(a[0] + i * dr, a[1] + i * dc) for i in range(1, k)]


def _on_diagonal(a: Action, b: Action) -> bool:
    return a != b and abs(a[0] - b[0]) == abs(a[1] - b[1])


def _sight(codes: CodeGrid) -> list[Action]:
    """The gems the bishop sees (only empty cells between), in reading order."""
    r, c = _bishop(codes)
    h, w = codes.shape
    seen = []
    for dr, dc in DIAGONALS:
        i, j = r + dr, c + dc
        while 0 <= i < h and 0 <= j < w and codes[i, j] == EMPTY:
            i, j = i + dr, j + dc
        if 0 <= i < h and 0 <= j < w and codes[i, j] == GEM:
            seen.append((i, j))
    return sorted(seen)


class BishopSight(SuiteGame):
    """Collect every gem with the bishop: clicking a gem the bishop sees along one of the four
    diagonals (only empty cells between them) moves the bishop there and takes the gem;
    clicking anything else does nothing. Walls and other gems block the bishop's sight. You win
    when no gem is left."""

    person_rule: ClassVar[str] = "Click the gem the bishop sees along a diagonal."

    tokens: ClassVar[tuple[str, ...]] = ("empty", "bishop", "gem", "wall")
    required_pieces: ClassVar[dict[str, tuple[int, int | None]]] = {
        "bishop": (1, 1),
        "gem": (0, None),
    }
    symmetries: ClassVar[tuple[Symmetry, ...]] = tuple(
        Symmetry(cast(Transform, t)) for t in TRANSFORMS
    )
    styles: ClassVar[dict[str, Sprite]] = {
        "bishop": Sprite.of("crown", "#7b2fbf", edge="#3f1066"),
        "gem": Sprite.of("diamond", "#17a8d8", edge="#0b5e80"),
        "wall": Sprite.of("square", "#6b4f34", background="#4a3522"),
    }
    symbols: ClassVar[dict[str, str]] = {"bishop": "B", "gem": "*", "wall": "#"}

    def step_codes(self, codes: CodeGrid, action: Action) -> tuple[CodeGrid, float, bool]:
        grid = codes.copy()
        if grid[action] == GEM and action in _sight(codes):
            grid[_bishop(codes)] = EMPTY
            grid[action] = BISHOP
        won = not (grid == GEM).any()
        return grid, float(won), won

    def expert_codes(self, codes: CodeGrid) -> Action:
        seen = _sight(codes)
        if not seen:
            raise ExpertError("BishopSight expert: the bishop sees no gem")
        return seen[0]

    def expert_options_codes(self, codes: CodeGrid) -> list[Action]:
        return _sight(codes) or [self.expert_codes(codes)]

    def draw_layout(self, rng: np.random.Generator, full: bool) -> CodeGrid | None:
        lo, hi = (6, 12) if full else (5, 8)
        h, w = int(rng.integers(lo, hi + 1)), int(rng.integers(lo, hi + 1))
        n = int(rng.integers(1, 4))
        drawn = _draw_chain(rng, h, w, n, DIAGONALS if full else TRAIN_DIAGONALS, 7 if full else 3)
        if drawn is None:
            return None
        chain, paths = drawn
        grid = np.full((h, w), EMPTY, dtype=np.int8)
        grid[chain[0]] = BISHOP
        for cell in chain[1:]:
            grid[cell] = GEM
        # Walls never stand on a hop's path or a cell of the chain.
        blocked = set(paths) | set(chain)
        if not self._hide_later_gems(rng, grid, chain, blocked):
            return None
        # More walls, half of them on the bishop's diagonals where it stands.
        diagonal = sorted(
            {
                (i, j)
                for p in chain[:-1]
                for i in range(h)
                for j in range(w)
                if _on_diagonal(p, (i, j)) and (i, j) not in blocked and grid[i, j] == EMPTY
            }
        )
        extra = int(rng.integers(2, 9)) if full else int(rng.integers(1, 4))
        anywhere = sorted({(i, j) for i in range(h) for j in range(w) if (i, j) not in blocked})
        for k in range(extra):
            pool = diagonal if k % 2 == 0 and diagonal else anywhere
            pool = [cell for cell in pool if grid[cell] == EMPTY]
            if pool:
                grid[pool[int(rng.integers(len(pool)))]] = WALL
        # Exactly one gem in sight at every state of the expert's play.
        state = grid
        for cell in chain[1:]:
            if _sight(state) != [cell]:
                return None
            state, _, _ = self.step_codes(state, cell)
        return grid

    def _hide_later_gems(
        self,
        rng: np.random.Generator,
        grid: CodeGrid,
        chain: list[Action],
        blocked: set[Action],
    ) -> bool:
        """Put a wall between the bishop and every gem it would see before its turn; False where
        one cannot be hidden. Changes ``grid`` in place."""
        for _ in range(4 * len(chain)):
            state = grid
            for k, cell in enumerate(chain[1:]):
                seen = _sight(state)
                extra = [g for g in seen if g != cell]
                if extra:
                    free = [b for b in _between(chain[k], extra[0]) if b not in blocked]
                    if not free:
                        return False
                    grid[free[int(rng.integers(len(free)))]] = WALL
                    break
                state, _, _ = self.step_codes(state, cell)
            else:
                return True
        return False


def _draw_chain(
    rng: np.random.Generator,
    h: int,
    w: int,
    n: int,
    directions: tuple[tuple[int, int], ...],
    reach: int,
) -> tuple[list[Action], list[Action]] | None:
    """The bishop's start and ``n`` gems, each a diagonal hop of 1..``reach`` cells from the one
    before, and the cells the hops cross (which must stay empty). Where it can, a gem lands
    where a wall must hide it from an earlier cell of the bishop, or where the next gem can."""
    for _ in range(30):
        chain: list[Action] = [(int(rng.integers(h)), int(rng.integers(w)))]
        paths: list[Action] = []
        for j in range(n):
            options, behind = _hops(h, w, chain, paths, directions, reach)
            if not options:
                break
            if j < n - 1:
                behind = [
                    o
                    for o in options
                    if _hops(h, w, [*chain, o], paths + _between(chain[-1], o), directions, reach)[
                        1
                    ]
                ]
            if behind and rng.random() < 0.7:
                options = behind
            cell = options[int(rng.integers(len(options)))]
            paths += _between(chain[-1], cell)
            chain.append(cell)
        else:
            return chain, paths
    return None


def _hops(
    h: int,
    w: int,
    chain: list[Action],
    paths: list[Action],
    directions: tuple[tuple[int, int], ...],
    reach: int,
) -> tuple[list[Action], list[Action]]:
    """The cells the next gem of ``chain`` may take, and those of them a wall must hide. A gem
    lands neither on a crossed cell nor on a cell of the chain, nor where an earlier cell of
    the bishop would see it with no room for a wall between."""
    r, c = chain[-1]
    options: list[Action] = []
    behind: list[Action] = []
    for dr, dc in directions:
        for k in range(1, reach + 1):
            cell = (r + k * dr, c + k * dc)
            if not (0 <= cell[0] < h and 0 <= cell[1] < w):
                break
            if cell in chain or cell in paths:
                continue
            sight = _seen_from_earlier(chain, paths + _between(chain[-1], cell), cell)
            if sight != "open":
                options.append(cell)
            if sight == "wall":
                behind.append(cell)
    return options, behind


def _seen_from_earlier(chain: list[Action], paths: list[Action], gem: Action) -> str:
    """How the bishop, on each earlier cell of ``chain`` but the last, fails to see a new
    ``gem``: "hidden" (off its diagonals or behind a gem still there), "wall" (a wall can go
    between), or "open" (it would see the gem and no wall fits)."""
    out = "hidden"
    for k, p in enumerate(chain[:-1]):
        if not _on_diagonal(p, gem):
            continue
        between = _between(p, gem)
        if any(g in between for g in chain[k + 1 :]):
            continue
        if not any(b not in chain and b not in paths for b in between):
            return "open"
        out = "wall"
    return out
