"""FlagRun: a complete twolip game in one file, the example of the docs page "Your own task".

A robot and a flag stand on one row of a room; two arrow cells on the floor row move the robot
one cell left or right. Reaching the flag wins. Rocks on the other rows are distractors. The
expert clicks the arrow that points from the robot towards the flag.
"""

from __future__ import annotations

import numpy as np

from twolip.games import Action, CodeGrid, Game, Sprite, mirror_lr

EMPTY, ROBOT, FLAG, ROCK, LEFT, RIGHT = range(6)


class FlagRun(Game):
    """Walk the robot to the flag: the left arrow moves it one cell left, the right arrow one
    cell right (a rock or the border stops it); clicking anything else does nothing. You win
    when the robot reaches the flag, which stands on the robot's row."""

    tokens = ("empty", "robot", "flag", "rock", "left_arrow", "right_arrow")
    required_pieces = {"robot": (1, 1), "flag": (0, 1), "left_arrow": (1, 1), "right_arrow": (1, 1)}
    symmetries = (mirror_lr({"left_arrow": "right_arrow"}),)
    styles = {
        "robot": Sprite.of("person", "#f08a1c", edge="#b65a00"),
        "flag": Sprite.of("triangle", "#d62728"),
        "rock": Sprite.of("square", "#7f7f7f", background="#6f6f6f"),
        "left_arrow": Sprite.of("arrow_left", "#7b2fbf", background="#ffffff"),
        "right_arrow": Sprite.of("arrow_right", "#7b2fbf", background="#ffffff"),
    }
    symbols = {"left_arrow": "<", "right_arrow": ">", "rock": "#"}

    def step_codes(self, codes: CodeGrid, action: Action) -> tuple[CodeGrid, float, bool]:
        grid = codes.copy()
        clicked = grid[action]
        if clicked in (LEFT, RIGHT):
            ((r, c),) = np.argwhere(grid == ROBOT)
            c2 = c + (1 if clicked == RIGHT else -1)
            if 0 <= c2 < grid.shape[1] and grid[r, c2] in (EMPTY, FLAG):
                grid[r, c], grid[r, c2] = EMPTY, ROBOT
        won = not (grid == FLAG).any()
        return grid, float(won), won

    def expert_codes(self, codes: CodeGrid) -> Action:
        ((_, robot),) = np.argwhere(codes == ROBOT)
        ((_, flag),) = np.argwhere(codes == FLAG)
        ((r, c),) = np.argwhere(codes == (RIGHT if flag > robot else LEFT))
        return int(r), int(c)

    def draw_codes(self, rng: np.random.Generator) -> CodeGrid:
        h, w = int(rng.integers(3, 7)), int(rng.integers(5, 16))
        grid = np.full((h, w), EMPTY, dtype=np.int8)
        grid[h - 1, 0], grid[h - 1, w - 1] = LEFT, RIGHT
        row = int(rng.integers(0, h - 1))
        robot, flag = rng.choice(w, size=2, replace=False)
        grid[row, robot], grid[row, flag] = ROBOT, FLAG
        rocks = rng.random((h - 1, w)) < 0.15
        rocks[row] = False
        grid[: h - 1][rocks] = ROCK
        return grid
