"""ArrowTargets: clear every arrow by clicking the target it points at.

Each arrow's ray ends on a target (the first non-empty cell along it), and distractor targets
stand where no arrow looks. Removing a target and its arrows only empties cells, so every other
arrow keeps pointing at its own target: a valid state stays valid whatever is clicked.
"""

from __future__ import annotations

from typing import ClassVar, cast

import numpy as np

from twolip.errors import ExpertError
from twolip.games import Action, CodeGrid, Sprite, Symmetry
from twolip.games.symmetry import TRANSFORMS, Transform
from twolip_suite.base import SuiteGame

EMPTY, TARGET, UP, DOWN, LEFT, RIGHT = range(6)
_TOKENS = ("empty", "target", "up_arrow", "down_arrow", "left_arrow", "right_arrow")
STEP: dict[int, tuple[int, int]] = {UP: (-1, 0), DOWN: (1, 0), LEFT: (0, -1), RIGHT: (0, 1)}
"""Each arrow code's direction, as a (row, column) step."""


def _aim(codes: CodeGrid, r: int, c: int) -> tuple[int, int] | None:
    """The first non-empty cell along the ray of the arrow at (r, c), or None at the border."""
    dr, dc = STEP[int(codes[r, c])]
    h, w = codes.shape
    r, c = r + dr, c + dc
    while 0 <= r < h and 0 <= c < w:
        if codes[r, c] != EMPTY:
            return r, c
        r, c = r + dr, c + dc
    return None


def _pointed(codes: CodeGrid) -> dict[tuple[int, int], list[tuple[int, int]]]:
    """Target cell -> the arrows pointing at it (only targets some arrow points at)."""
    out: dict[tuple[int, int], list[tuple[int, int]]] = {}
    for r, c in np.argwhere(codes >= UP):
        aim = _aim(codes, int(r), int(c))
        if aim is not None and codes[aim] == TARGET:
            out.setdefault(aim, []).append((int(r), int(c)))
    return out


def _renaming(transform: str) -> dict[str, str]:
    """The arrow renaming a board transform implies: each arrow becomes the arrow of its
    moved direction (the step from the middle of a 3x3 board, moved with the board)."""
    sym = Symmetry(cast(Transform, transform))
    by_step = {step: code for code, step in STEP.items()}
    out = {}
    for code, (dr, dc) in STEP.items():
        r, c = sym.cell((1 + dr, 1 + dc), (3, 3))
        if by_step[(r - 1, c - 1)] != code:
            out[_TOKENS[code]] = _TOKENS[by_step[(r - 1, c - 1)]]
    return out


class ArrowTargets(SuiteGame):
    """Every arrow points along its direction at a target: the first non-empty cell on its ray.
    Clicking a target that some arrow points at removes that target and the arrow(s) pointing
    at it; clicking a target no arrow points at loses the game; clicking anything else does
    nothing. You win when no arrow is left."""

    person_rule: ClassVar[str] = "Click a target an arrow points at."

    tokens = _TOKENS
    required_pieces: ClassVar[dict[str, tuple[int, int | None]]] = {"target": (1, None)}
    symmetries: ClassVar[tuple[Symmetry, ...]] = tuple(
        Symmetry(cast(Transform, t), _renaming(t)) for t in TRANSFORMS
    )
    styles: ClassVar[dict[str, Sprite]] = {
        "target": Sprite.of("ring", "#d62728"),
        "up_arrow": Sprite.of("arrow_up", "#1f5fbf", background="#ffffff"),
        "down_arrow": Sprite.of("arrow_down", "#1f5fbf", background="#ffffff"),
        "left_arrow": Sprite.of("arrow_left", "#1f5fbf", background="#ffffff"),
        "right_arrow": Sprite.of("arrow_right", "#1f5fbf", background="#ffffff"),
    }
    symbols: ClassVar[dict[str, str]] = {
        "target": "o",
        "up_arrow": "^",
        "down_arrow": "v",
        "left_arrow": "<",
        "right_arrow": ">",
    }

    def check_pieces(self, codes: CodeGrid) -> list[str]:
        problems = super().check_pieces(codes)
        for r, c in np.argwhere(codes >= UP):
            aim = _aim(codes, int(r), int(c))
            name = _TOKENS[int(codes[r, c])]
            if aim is None:
                problems.append(f"the {name} at {(int(r), int(c))} points at the border")
            elif codes[aim] != TARGET:
                problems.append(
                    f"the {name} at {(int(r), int(c))} points at {_TOKENS[int(codes[aim])]!r} "
                    f"at {aim}, not at a target"
                )
        return problems

    def step_codes(self, codes: CodeGrid, action: Action) -> tuple[CodeGrid, float, bool]:
        grid = codes.copy()
        if grid[action] != TARGET:
            return grid, 0.0, False
        arrows = _pointed(grid).get((int(action[0]), int(action[1])))
        if not arrows:
            return grid, 0.0, True
        grid[action] = EMPTY
        for cell in arrows:
            grid[cell] = EMPTY
        won = not (grid >= UP).any()
        return grid, float(won), won

    def expert_codes(self, codes: CodeGrid) -> Action:
        return self.expert_options_codes(codes)[0]

    def expert_options_codes(self, codes: CodeGrid) -> list[Action]:
        """Every target some arrow points at, in reading order: clearing any of them is
        right, and the expert takes the first."""
        options = sorted(_pointed(codes))
        if not options:
            raise ExpertError("ArrowTargets expert: no arrow points at a target")
        return options

    def draw_layout(self, rng: np.random.Generator, full: bool) -> CodeGrid | None:
        lo, hi = (6, 12) if full else (5, 8)
        h, w = int(rng.integers(lo, hi + 1)), int(rng.integers(lo, hi + 1))
        kinds = (UP, DOWN, LEFT, RIGHT) if full else (UP, RIGHT)
        n_arrows = int(rng.integers(1, 5 if full else 3))
        n_distractors = int(rng.integers(1, 5 if full else 3))
        grid = np.full((h, w), EMPTY, dtype=np.int8)
        ray = np.zeros((h, w), dtype=bool)  # cells strictly between an arrow and its target
        for _ in range(n_arrows):
            if not _place_arrow(grid, ray, int(rng.choice(kinds)), rng):
                return None
        free = np.argwhere((grid == EMPTY) & ~ray)
        if len(free) < n_distractors:
            return None
        for k in rng.choice(len(free), size=n_distractors, replace=False):
            grid[tuple(free[k])] = TARGET
        return grid if self._stays_valid(grid) else None

    def _stays_valid(self, codes: CodeGrid) -> bool:
        """Whether every state along the expert's play keeps each arrow on a target."""
        for _ in range(self.horizon):
            if self.check_pieces(codes):
                return False
            if not (codes >= UP).any():
                return True
            codes, _, done = self.step_codes(codes, self.expert_codes(codes))
            if done:
                return not (codes >= UP).any()
        return False


def _place_arrow(grid: CodeGrid, ray: np.ndarray, kind: int, rng: np.random.Generator) -> bool:
    """Put an arrow of ``kind`` and its own target on empty cells, off every other arrow's ray,
    with only empty cells between them (rays may cross); False when a few tries find no room."""
    h, w = grid.shape
    dr, dc = STEP[kind]
    for _ in range(20):
        r, c = int(rng.integers(h)), int(rng.integers(w))
        if grid[r, c] != EMPTY or ray[r, c]:
            continue
        ends = []  # distances at which the target may stand
        d = 1
        while 0 <= r + d * dr < h and 0 <= c + d * dc < w and grid[r + d * dr, c + d * dc] == EMPTY:
            if not ray[r + d * dr, c + d * dc]:
                ends.append(d)
            d += 1
        if not ends:
            continue
        dist = int(rng.choice(ends))
        grid[r, c] = kind
        grid[r + dist * dr, c + dist * dc] = TARGET
        for k in range(1, dist):
            ray[r + k * dr, c + k * dc] = True
        return True
    return False
