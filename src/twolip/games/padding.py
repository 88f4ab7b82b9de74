"""Padding: a board placed inside a larger one whose new cells hold the background token.

Where a game declares that padding keeps its rule (:attr:`twolip.games.Game.padding_keeps_rule`),
the expert, shown a padded board, clicks the moved cell of its own click: a rule of relations
between cells does not care where on a larger board they stand. :func:`twolip.games.check_game`
tests the declaration on the expert's rollouts, and the feature checks use it to refuse
features that read absolute positions, board sizes or board fingerprints
(:mod:`twolip.features.board_moves`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from twolip.errors import InvalidSettingsError
from twolip.games.grids import MAX_SIDE, Action, CodeGrid


@dataclass(frozen=True)
class Padding:
    """Rows added above and below, columns added left and right, all of the background (code 0)."""

    top: int
    left: int
    bottom: int
    right: int

    def __post_init__(self) -> None:
        sides = (self.top, self.left, self.bottom, self.right)
        if not all(isinstance(v, int) and not isinstance(v, bool) and v >= 0 for v in sides):
            raise InvalidSettingsError(
                f"padding needs four whole numbers >= 0 (top, left, bottom, right), got {sides}"
            )

    def shape(self, shape: tuple[int, ...]) -> tuple[int, int]:
        """The padded board's shape."""
        return shape[0] + self.top + self.bottom, shape[1] + self.left + self.right

    def fits(self, shape: tuple[int, ...]) -> bool:
        """Whether the padded board stays within :data:`~twolip.games.MAX_SIDE`."""
        return max(self.shape(shape)) <= MAX_SIDE

    def grid(self, codes: CodeGrid) -> CodeGrid:
        """``codes`` placed at row ``top``, column ``left`` of a background board."""
        h, w = codes.shape
        out = np.zeros(self.shape(codes.shape), dtype=codes.dtype)
        out[self.top : self.top + h, self.left : self.left + w] = codes
        return out

    def cell(self, cell: Action, shape: tuple[int, ...] | None = None) -> Action:
        """Where cell ``(row, col)`` lands on the padded board."""
        return cell[0] + self.top, cell[1] + self.left

    def __str__(self) -> str:
        parts = [
            f"{n} {what} {where}"
            for n, what, where in (
                (self.top, "row" if self.top == 1 else "rows", "above"),
                (self.bottom, "row" if self.bottom == 1 else "rows", "below"),
                (self.left, "column" if self.left == 1 else "columns", "on the left"),
                (self.right, "column" if self.right == 1 else "columns", "on the right"),
            )
            if n
        ]
        return "padding with the background: " + (", ".join(parts) or "none")


PADDINGS: tuple[Padding, ...] = (
    Padding(1, 2, 0, 0),
    Padding(0, 0, 2, 1),
    Padding(3, 1, 2, 4),
)
"""The paddings the checks use: the board moves by (1, 2), (0, 0) and (3, 1) cells and grows
by (1, 2), (2, 1) and (5, 5), so that a position, a size and a size's remainder all change."""
