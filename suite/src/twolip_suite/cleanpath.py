"""CleanPath: walk the robot along a path of dirt, cleaning it.

The path never touches itself except between consecutive cells, and distractor dirt and rocks
keep off its neighbours, so at every step exactly one dirt cell is next to the robot: the next
one on the path. A state with two dirt cells next to the robot is refused, as its next move
would be ambiguous.
"""

from __future__ import annotations

from typing import ClassVar, cast

import numpy as np
import numpy.typing as npt

from twolip.errors import ExpertError
from twolip.games import Action, CodeGrid, Sprite, Symmetry
from twolip.games.symmetry import TRANSFORMS, Transform
from twolip_suite.base import SuiteGame

EMPTY, ROBOT, DIRT, CLEAN, ROCK = range(5)
_NEIGHBOURS = ((-1, 0), (0, -1), (0, 1), (1, 0))
"""The four neighbours of a cell, in reading order."""


def _next_to(codes: CodeGrid, r: int, c: int, token: int) -> list[Action]:
    """The 4-neighbours of (r, c) that hold ``token``, in reading order."""
    h, w = codes.shape
    return [
        (r + dr, c + dc)
        for dr, dc in _NEIGHBOURS
        if 0 <= r + dr < h and 0 <= c + dc < w and codes[r + dr, c + dc] == token
    ]


def _robot(codes: CodeGrid) -> tuple[int, int]:
    cells = np.argwhere(codes == ROBOT)
    if len(cells) != 1:
        raise ExpertError(f"CleanPath: expected one robot, found {len(cells)}")
    return int(cells[0][0]), int(cells[0][1])


class CleanPath(SuiteGame):
    """A path of dirt cells leads from the robot, each cell next to the one before. Clicking the
    dirt cell next to the robot (up, down, left or right of it) moves the robot onto it and leaves
    the cell the robot left clean; clicking any other cell does nothing. You win when,
    after a move, no dirt cell is next to the robot: the path's end. Dirt and rocks elsewhere
    never touch the path."""

    person_rule: ClassVar[str] = "Click the dirt next to the robot."

    tokens = ("empty", "robot", "dirt", "clean", "rock")
    required_pieces: ClassVar[dict[str, tuple[int, int | None]]] = {"robot": (1, 1)}
    symmetries: ClassVar[tuple[Symmetry, ...]] = tuple(
        Symmetry(cast(Transform, t)) for t in TRANSFORMS
    )
    styles: ClassVar[dict[str, Sprite]] = {
        "robot": Sprite.of("person", "#1f77b4", edge="#0b3d66"),
        "dirt": Sprite.of("circle", "#8c564b", background="#e8dcc8"),
        "clean": Sprite.of("star", "#2ca02c", background="#ffffff"),
        "rock": Sprite.of("square", "#7f7f7f", background="#6f6f6f"),
    }
    symbols: ClassVar[dict[str, str]] = {"robot": "R", "dirt": "d", "clean": "+", "rock": "#"}

    def check_pieces(self, codes: CodeGrid) -> list[str]:
        problems = super().check_pieces(codes)
        if not problems:
            r, c = _robot(codes)
            dirt = _next_to(codes, r, c, DIRT)
            if len(dirt) > 1:
                problems.append(
                    f"{len(dirt)} dirt cells are next to the robot at {(r, c)}; at most one may be"
                )
        return problems

    def step_codes(self, codes: CodeGrid, action: Action) -> tuple[CodeGrid, float, bool]:
        grid = codes.copy()
        cells = np.argwhere(grid == ROBOT)
        if len(cells) != 1 or grid[action] != DIRT:
            return grid, 0.0, False
        r, c = int(cells[0][0]), int(cells[0][1])
        if abs(int(action[0]) - r) + abs(int(action[1]) - c) != 1:
            return grid, 0.0, False
        grid[r, c], grid[action] = CLEAN, ROBOT
        won = not _next_to(grid, int(action[0]), int(action[1]), DIRT)
        return grid, float(won), won

    def expert_codes(self, codes: CodeGrid) -> Action:
        return self.expert_options_codes(codes)[0]

    def expert_options_codes(self, codes: CodeGrid) -> list[Action]:
        """The dirt cells next to the robot, in reading order (one on every valid state)."""
        dirt = _next_to(codes, *_robot(codes), DIRT)
        if not dirt:
            raise ExpertError("CleanPath expert: no dirt is next to the robot")
        return dirt

    def draw_layout(self, rng: np.random.Generator, full: bool) -> CodeGrid | None:
        if full:
            lo, hi, length, patches, rocks = 6, 12, int(rng.integers(3, 13)), 4, 8
        else:
            lo, hi, length, patches, rocks = 5, 8, int(rng.integers(2, 7)), 2, 4
        h, w = int(rng.integers(lo, hi + 1)), int(rng.integers(lo, hi + 1))
        path = _walk(h, w, length, full, rng)
        if path is None:
            return None
        grid = np.full((h, w), EMPTY, dtype=np.int8)
        near = np.zeros((h, w), dtype=bool)  # the path and its 4-neighbours
        for r, c in path:
            grid[r, c] = DIRT
            near[r, c] = True
            for dr, dc in _NEIGHBOURS:
                if 0 <= r + dr < h and 0 <= c + dc < w:
                    near[r + dr, c + dc] = True
        grid[path[0]] = ROBOT
        for _ in range(int(rng.integers(0, patches + 1))):
            _patch(grid, near, DIRT, int(rng.integers(1, 4)), rng)
        for _ in range(int(rng.integers(0, rocks + 1))):
            _patch(grid, near, ROCK, 1, rng)
        return grid


def _walk(
    h: int, w: int, length: int, full: bool, rng: np.random.Generator
) -> list[tuple[int, int]] | None:
    """The robot's cell and ``length`` dirt cells after it, each next to the one before and
    next to no earlier one; training paths step only right or down. None on a dead end."""
    steps = _NEIGHBOURS if full else ((0, 1), (1, 0))
    start = (int(rng.integers(h)), int(rng.integers(w)))
    path = [start]
    taken = {start}
    for _ in range(length):
        r, c = path[-1]
        options = []
        for dr, dc in steps:
            nr, nc = r + dr, c + dc
            if not (0 <= nr < h and 0 <= nc < w) or (nr, nc) in taken:
                continue
            touches = [
                (nr + a, nc + b) in taken for a, b in _NEIGHBOURS if (nr + a, nc + b) != (r, c)
            ]
            if not any(touches):
                options.append((nr, nc))
        if not options:
            return None
        cell = options[int(rng.integers(len(options)))]
        path.append(cell)
        taken.add(cell)
    return path


def _patch(
    grid: CodeGrid, near: npt.NDArray[np.bool_], token: int, size: int, rng: np.random.Generator
) -> None:
    """Grow a patch of up to ``size`` cells of ``token`` from a random empty cell, on empty
    cells away from the path only."""
    h, w = grid.shape
    r, c = int(rng.integers(h)), int(rng.integers(w))
    for _ in range(size):
        if grid[r, c] != EMPTY or near[r, c]:
            return
        grid[r, c] = token
        dr, dc = _NEIGHBOURS[int(rng.integers(4))]
        if not (0 <= r + dr < h and 0 <= c + dc < w):
            return
        r, c = r + dr, c + dc
