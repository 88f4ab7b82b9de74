"""The shapes every game module shares: a click, an integer-coded grid, a token grid.

Kept below the game interface so that rollouts and rendering need no game class to name them.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import numpy.typing as npt

Action = tuple[int, int]
"""A click ``(row, col)``; row 0 is the top row."""
CodeGrid = npt.NDArray[np.int8]
"""A state as ``int8`` codes indexing the game's tokens."""
TokenGrid = npt.NDArray[np.object_]
"""A state as token strings."""

MAX_SIDE = 64
"""Largest grid side accepted anywhere (instance files, the gymnasium env, generators)."""


_NOT_INDICES = (bool, np.bool_, str, bytes)
"""Values ``int()`` would take that are no row or column."""


def as_cell(action: Any) -> tuple[int, int] | None:
    """``action`` as a ``(row, col)`` pair of ints, or None when it is not two integers (a bool,
    a string or a fraction is not one); the game's action check and the renderer share it."""
    try:
        r, c = action
        if isinstance(r, _NOT_INDICES) or isinstance(c, _NOT_INDICES):
            return None
        ri, ci = int(r), int(c)
        if ri != r or ci != c:
            return None
    except (TypeError, ValueError, OverflowError):
        return None
    return ri, ci
