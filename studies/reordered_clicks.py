"""Arms for ``evaluate_arms.py`` that widen which of the expert's later clicks leave a step's
negatives (``"negatives.reordered"``), beside the product's own choice
(:func:`twolip.data.tied_later_clicks`, ``DatasetSettings.reordered``).

The question: when several clicks are equally right (the tops of several lowest towers), a
scripted expert takes one by a tie-break of its own (the leftmost), and every other right click
becomes a negative, so the learner pays for allowing them or learns the tie-break. A click the
expert makes later that, made first with the expert's clicks in between after it, reaches the
very state the expert reached, with the same rewards and the episode going on as long, is such
a tie by the game's dynamics alone. The arms: ``"any"`` drops every such later click,
``"same-token"`` only one on the token the expert clicked; the product (arm ``drop``) also asks
that none of the clicks in between changed its 3x3 surroundings, and ``"dataset.reordered":
"negative"`` keeps them all (arm ``negative``). ``results/reordered.md`` has the answer.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

import twolip.data
from twolip.data import ContrastiveDataset, Demonstration, later_clicks_that
from twolip.games import CodeGrid, Game

MODES = ("any", "same-token")
_PLAIN = twolip.data.build_dataset


def reorderable_clicks(game: Game, demo: Demonstration, mode: str) -> list[set[int]]:
    """For each step of ``demo``, the flat cells of the expert's later clicks that could have been
    made at that step instead (with ``"same-token"``, only on the token the expert clicked)."""
    here = demo.actions

    def also(states: Sequence[CodeGrid], t: int, x: tuple[int, int]) -> bool:
        return mode != "same-token" or states[t][x] == states[t][tuple(here[t])]

    return later_clicks_that(game, demo, also)


def install(mode: str | None) -> None:
    """Make every dataset the product builds drop reorderable clicks by ``mode`` (None: as the
    product's settings say)."""
    if mode is None:
        twolip.data.build_dataset = _PLAIN
        return
    if mode not in MODES:
        raise ValueError(f"negatives.reordered must be one of {MODES}, got {mode!r}")

    def build_dataset(game: Game, demos: Sequence[Demonstration], **options: Any) -> Any:
        data: ContrastiveDataset = _PLAIN(game, demos, **{**options, "reordered": "negative"})
        drop = np.zeros(len(data), dtype=bool)
        s = 0
        for demo in demos:
            for later in reorderable_clicks(game, demo, mode):
                if later:
                    rows = data.rows_of_state(s)
                    width = data.states[s].shape[1]
                    flat = data.cells[rows, 0] * width + data.cells[rows, 1]
                    drop[rows[np.isin(flat, sorted(later)) & ~data.y[rows]]] = True
                s += 1
        keep = ~drop
        data.state_of, data.cells = data.state_of[keep], data.cells[keep]
        data.y, data.w = data.y[keep], data.w[keep]
        return data

    twolip.data.build_dataset = build_dataset
