"""SquareCompletion: fill every empty cell that completes a two-by-two square of blocks.

A local shape rule with look-alike distractors (single blocks and straight pairs, which complete
nothing). The training layouts always miss the bottom-right corner of their squares, on small
boards with one or two; the full ones miss any corner, with up to four squares, and filling one
may make another cell completable.
"""

from __future__ import annotations

from typing import ClassVar, cast

import numpy as np
import numpy.typing as npt

from twolip.errors import ExpertError
from twolip.games import Action, CodeGrid, Sprite, Symmetry
from twolip.games.symmetry import TRANSFORMS, Transform
from twolip_suite.base import SuiteGame

EMPTY, BLOCK = range(2)

_TRIES = 30
"""Random places the generator tries for each piece before it redraws the layout."""


def _completable(codes: CodeGrid) -> npt.NDArray[np.bool_]:
    """The empty cells whose filling completes some 2x2 square of blocks."""
    b = (codes == BLOCK).astype(np.int8)
    # Blocks in each 2x2 window, padded by a window of zeros on every side so that each cell
    # lies in four windows: those whose top-left corner is one of (r-1..r, c-1..c).
    p = np.pad(b, 1)
    windows = p[:-1, :-1] + p[:-1, 1:] + p[1:, :-1] + p[1:, 1:]  # (h+1, w+1)
    three = windows == 3
    near = three[:-1, :-1] | three[:-1, 1:] | three[1:, :-1] | three[1:, 1:]
    out: npt.NDArray[np.bool_] = (codes == EMPTY) & near
    return out


class SquareCompletion(SuiteGame):
    """Clicking an empty cell that completes a two-by-two square of blocks (some 2x2 square
    holding the cell has blocks in its other three cells) turns it into a block; clicking any
    other empty cell loses the game; clicking a block does nothing. You win when no empty cell
    completes a 2x2 square; a square just completed may make another cell completable."""

    person_rule: ClassVar[str] = "Click an empty cell that completes a two-by-two square of blocks."
    tokens: ClassVar[tuple[str, ...]] = ("empty", "block")
    required_pieces: ClassVar[dict[str, tuple[int, int | None]]] = {"block": (3, None)}
    symmetries: ClassVar[tuple[Symmetry, ...]] = tuple(
        Symmetry(cast(Transform, t)) for t in TRANSFORMS
    )
    styles: ClassVar[dict[str, Sprite]] = {
        "block": Sprite.of("square", "#8b5a2b", background="#d9c2a0", edge="#4a2f14"),
    }
    symbols: ClassVar[dict[str, str]] = {"block": "#"}

    def step_codes(self, codes: CodeGrid, action: Action) -> tuple[CodeGrid, float, bool]:
        grid = codes.copy()
        r, c = action
        if grid[r, c] == EMPTY:
            if not _completable(codes)[r, c]:
                return grid, 0.0, True
            grid[r, c] = BLOCK
        won = not _completable(grid).any()
        return grid, float(won), won

    def expert_codes(self, codes: CodeGrid) -> Action:
        return self.expert_options_codes(codes)[0]

    def expert_options_codes(self, codes: CodeGrid) -> list[Action]:
        cells = np.argwhere(_completable(codes))
        if len(cells) == 0:
            raise ExpertError(
                "SquareCompletion expert: no empty cell completes a square; the game is over"
            )
        return [(int(r), int(c)) for r, c in cells]

    def draw_layout(self, rng: np.random.Generator, full: bool) -> CodeGrid | None:
        """L-shapes first, then distractors, each tried at a few random places until it fits:
        the completable cells stay exactly the Ls' missing corners (and, in training, filling
        them completes nothing more, so that every demonstrated click fills a bottom-right
        corner). None when some piece fits nowhere it was tried."""
        if full:
            h, w = (int(x) for x in rng.integers(6, 13, size=2))
            n_ls, n_distractors = int(rng.integers(1, 5)), int(rng.integers(1, 7))
        else:
            h, w = (int(x) for x in rng.integers(5, 9, size=2))
            n_ls, n_distractors = int(rng.integers(1, 3)), int(rng.integers(1, 4))
        grid = np.full((h, w), EMPTY, dtype=np.int8)
        missing = np.zeros((h, w), dtype=bool)

        def place(blocks: list[tuple[int, int]], gap: tuple[int, int] | None) -> bool:
            cells = [*blocks, *([gap] if gap else [])]
            if any(not (r < h and c < w) or grid[r, c] or missing[r, c] for r, c in cells):
                return False
            trial, trial_missing = grid.copy(), missing.copy()
            for cell in blocks:
                trial[cell] = BLOCK
            if gap:
                trial_missing[gap] = True
            if not np.array_equal(_completable(trial), trial_missing):
                return False
            if not full and _completable(np.where(trial_missing, BLOCK, trial)).any():
                return False
            grid[:], missing[:] = trial, trial_missing
            return True

        for _ in range(n_ls):
            for _ in range(_TRIES):
                r, c = int(rng.integers(h - 1)), int(rng.integers(w - 1))
                square = [(r, c), (r, c + 1), (r + 1, c), (r + 1, c + 1)]
                gap = square[int(rng.integers(4))] if full else square[3]
                if place([cell for cell in square if cell != gap], gap):
                    break
            else:
                return None
        for _ in range(n_distractors):
            for _ in range(_TRIES):
                r, c = int(rng.integers(h)), int(rng.integers(w))
                blocks = [(r, c)]
                if rng.random() < 0.5:
                    dr, dc = ((0, 1), (1, 0))[int(rng.integers(2))]
                    blocks.append((r + dr, c + dc))
                if place(blocks, None):
                    break
            else:
                return None
        return grid
