"""The behavioural shortcut checks together: what a feature does, not how it is written.

:class:`BehaviourJudge` runs the scan-order check (:mod:`twolip.features.scan_order`: does the
answer depend on the order equal candidates are visited in?) and the moved-board check
(:mod:`twolip.features.board_moves`: do the verdicts move with the board?) in one sandbox, and
gives each source its first flag. :func:`shortcut_flags` adds the constant rules read from the
code (:mod:`twolip.features.shortcuts`): everything the LLM proposer applies to a reply.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from twolip.data import ContrastiveDataset
from twolip.features.board_moves import BoardMoveJudge
from twolip.features.sandbox import FeatureSandbox
from twolip.features.scan_order import JUDGE_LIMITS, BoolArray, ScanOrderJudge, probe_states
from twolip.features.shortcuts import ShortcutFlag, check_shortcuts
from twolip.games import Action, CodeGrid, Game


def expert_clicks(data: ContrastiveDataset) -> list[Action | None]:
    """The expert's click on each of ``data``'s states (its first positive row), None where a
    state has none."""
    out: list[Action | None] = [None] * len(data.states)
    for row in np.flatnonzero(data.y)[::-1]:  # backwards, so the first positive wins
        out[int(data.state_of[row])] = (int(data.cells[row][0]), int(data.cells[row][1]))
    return out


class BehaviourJudge:
    """The scan-order and moved-board checks on one game's demonstration states.

    ``states`` are the demonstrations' code grids and ``expert`` their expert's clicks (see
    :func:`expert_clicks`); the scan-order check adds ``generated`` fresh instances to them.
    Each check can be switched off; with both off no source is judged.
    """

    def __init__(
        self,
        game: Game,
        states: Sequence[CodeGrid],
        expert: Sequence[Action | None] = (),
        *,
        scan_order: bool = True,
        moved_board: bool = True,
        generated: int = 6,
        seed: int = 0,
        workers: int = 2,
    ) -> None:
        self.game = game
        self.workers = workers
        self.scan: ScanOrderJudge | None = None
        self.moves: BoardMoveJudge | None = None
        self._origins: list[int | None] = []
        if scan_order:
            probes, labels, self._origins = probe_states(
                game, states, generated=generated, seed=seed
            )
            self.scan = ScanOrderJudge(game, probes, labels, workers=workers)
        if moved_board:
            labels = [f"demonstration state {i}" for i in range(len(states))]
            self.moves = BoardMoveJudge(
                game, states, labels, answers=expert, seed=seed, workers=workers
            )
        self.unjudged: dict[int, str] = {}
        """After :meth:`judge`: sources (by position) that could not be run, and why."""

    def judge(self, sources: Sequence[str]) -> list[ShortcutFlag | None]:
        """One flag per source, the scan-order check's first, or None."""
        out: list[ShortcutFlag | None] = [None] * len(sources)
        self.unjudged = {}
        if not sources or (self.scan is None and self.moves is None):
            return out
        with FeatureSandbox(JUDGE_LIMITS, self.workers) as box:
            if self.scan is not None:
                out = self.scan.judge(sources, box)
                self.unjudged.update(self.scan.unjudged)
            rest = [i for i, flag in enumerate(out) if flag is None]
            if self.moves is not None and rest:
                known = [self.known_verdicts(i) for i in rest]
                moved = self.moves.judge([sources[i] for i in rest], box, known)
                for k, i in enumerate(rest):
                    out[i] = moved[k]
                for k, why in self.moves.unjudged.items():
                    self.unjudged.setdefault(rest[k], why)
        return out

    def known_verdicts(self, k: int) -> dict[int, BoolArray] | None:
        """Source ``k``'s verdicts on the demonstration states the scan-order check ran it on
        (by state index), which the moved-board check need not compute again."""
        if self.scan is None or k not in self.scan.verdicts:
            return None
        known = {}
        for p, values in zip(self.scan.kept, self.scan.verdicts[k], strict=True):
            origin = self._origins[p]
            if origin is not None:
                known[origin] = values
        return known


def shortcut_flags(
    game: Game,
    states: Sequence[CodeGrid],
    sources: Sequence[str],
    *,
    expert: Sequence[Action | None] = (),
    seed: int = 0,
) -> list[tuple[ShortcutFlag, ...]]:
    """Every anti-shortcut rule each source breaks: the constant rules, then the behavioural
    checks on ``states`` (what the LLM proposer applies to a reply)."""
    static = [check_shortcuts(src) for src in sources]
    judged = BehaviourJudge(game, states, expert, seed=seed).judge(sources)
    return [s + ((j,) if j is not None else ()) for s, j in zip(static, judged, strict=True)]
