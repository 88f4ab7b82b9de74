"""What every task of the development suite shares: canonical instances whose training half
shows less than the test half.

A suite task draws layouts with ``draw_layout(rng, full)``: ``full=False`` is the narrower
training distribution (fewer orientations, smaller boards, fewer distractors), ``full=True``
every variation the task has. Canonical instances 0-9 (the demonstrations' pool) are training
layouts and 10-19 (the held-out test split) full ones; generated held-out layouts are full. A
learner that only reproduces what the demonstrations showed fails the test split.
"""

from __future__ import annotations

from abc import abstractmethod
from typing import ClassVar

import numpy as np

from twolip.errors import GenerationError
from twolip.games import CodeGrid, Game


class SuiteGame(Game):
    """A suite task: implement ``draw_layout`` (and the game); canonical instances follow."""

    train_seed: ClassVar[int] = 1
    test_seed: ClassVar[int] = 2

    @abstractmethod
    def draw_layout(self, rng: np.random.Generator, full: bool) -> CodeGrid | None:
        """One random layout (None to draw again); ``full`` adds every variation."""

    def draw_codes(self, rng: np.random.Generator) -> CodeGrid | None:
        return self.draw_layout(rng, True)

    def _draw_solvable(self, rng: np.random.Generator, full: bool) -> CodeGrid:
        for _ in range(self.GENERATE_TRIES * 10):
            codes = self.draw_layout(rng, full)
            if codes is not None and self.solves_codes(codes, self.horizon):
                return codes
        raise GenerationError(f"{self.name}: no solvable {'full' if full else 'training'} layout")

    def canonical_codes(self) -> list[CodeGrid]:
        """Instances 0-9 from the training distribution, 10-19 from the full one."""
        if self._canonical is None:
            train = np.random.default_rng(self.train_seed)
            test = np.random.default_rng(self.test_seed)
            grids = [self._draw_solvable(train, False) for _ in range(10)]
            grids += [self._draw_solvable(test, True) for _ in range(10)]
            for g in grids:
                g.setflags(write=False)
            self._canonical = tuple(grids)
        return [g.copy() for g in self._canonical]
