"""Arms for ``evaluate_arms.py`` that leave the coordinate anchors out of the guided search's
start library (``"start.anchors": false``), as repair leaves them out of what it proposes
(:func:`twolip.induction.guided.is_position_anchor`: a cell two or more steps off the grid, or
any off-grid cell where the game does not declare that its border matters). The product's
start holds the grammar's first programs and the families whole, anchors included.

The question: on tasks whose border carries no meaning, rules learned from small training
boards test "two below the click is off the grid", which locates the click by its distance
to the edge and fails on larger boards; does offering no such test at all do better?
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from twolip.induction.guided import GuidedProposer

_PRODUCT = GuidedProposer._offered_at_start


def _no_anchors(self: GuidedProposer) -> npt.NDArray[np.bool_]:
    assert self.pool is not None
    if self.allow_anchors:
        return np.ones(len(self.pool.programs), dtype=bool)
    return ~self.pool.anchored


def install(anchors: bool | None) -> None:
    """Leave the anchors out of the start (False) or not (None, True: as the product)."""
    GuidedProposer._offered_at_start = _PRODUCT if anchors is None or anchors else _no_anchors  # type: ignore[method-assign]
