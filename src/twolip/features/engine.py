"""Featurizing: a library evaluated on states, as Boolean matrices and whole-grid masks.

DSL programs are evaluated vectorized over every cell of a state at once; source features run in
the sandbox's worker processes, one batch per call. Both give the same thing: for a dataset, a
Boolean matrix (examples x features); for one state at test time, masks (features x H x W).
"""

from __future__ import annotations

import logging
import math
from dataclasses import replace
from functools import lru_cache

import numpy as np
import numpy.typing as npt

from twolip.data import ContrastiveDataset
from twolip.errors import FeatureFileError
from twolip.features.dsl.compiler import ProgramEvaluator
from twolip.features.dsl.parser import parse_program
from twolip.features.dsl.syntax import GroupElement, Program
from twolip.features.library import Feature, FeatureLibrary, source_log_prior
from twolip.features.sandbox import FeatureSandbox
from twolip.features.source_check import check_source
from twolip.features.workers import SandboxLimits
from twolip.games import CodeGrid, Game

BoolMatrix = npt.NDArray[np.bool_]

log = logging.getLogger(__name__)

SLOW_FAILURES_ALLOWED = 3
"""Costly failures (below) of one source feature in :meth:`FeatureEngine.masks` before the engine
stops running it: each costs up to ``wall_seconds_per_feature`` and a new worker, so a feature
whose cost grows with the board would otherwise make every state of an evaluation that slow."""

SLOW_FAILURES = (
    "timed out",
    "exceeded the CPU time limit",
    "stopped while running: the sandbox budget",  # not "not started": a queued one never ran
    "worker ",  # killed (memory), crashed, died, stopped answering
)
"""How the sandbox's reasons for a costly failure start; a feature that raises or returns a
non-Boolean fails fast and is run again on the next state."""


class FeatureEngine:
    """Evaluates one library on states of one game.

    Source features need worker processes: use the engine as a context manager (or call
    :meth:`close`) so they are stopped. A library of DSL programs alone starts no process.
    """

    def __init__(
        self,
        game: Game,
        library: FeatureLibrary,
        *,
        limits: SandboxLimits | None = None,
        workers: int = 2,
    ) -> None:
        self.game = game
        self.library = FeatureLibrary([with_prior(f, game) for f in library])
        self._dsl_idx = [i for i, f in enumerate(self.library) if f.kind == "dsl"]
        self._src_idx = [i for i, f in enumerate(self.library) if f.kind == "source"]
        programs = [_parse_feature(self.library[i], game) for i in self._dsl_idx]
        self._dsl = ProgramEvaluator(programs, game.tokens) if programs else None
        self._static_errors: dict[int, str] = {}
        for i in self._src_idx:
            check = check_source(self.library[i].source)
            if not check.ok:
                self._static_errors[i] = str(check.reason)
        self._sandbox = FeatureSandbox(limits or SandboxLimits(), workers=workers)
        """Starts its workers on the first source feature it evaluates, never before."""
        self.failures = 0
        """Source-feature evaluations that failed, timed out or were refused by the static check
        in :meth:`masks` (each counted False); the evaluation reads it per episode and warns."""
        self.first_failure: str | None = None
        self._slow_failures: dict[int, int] = {}
        self.dropped: set[int] = set()
        """Source features no longer run after :data:`SLOW_FAILURES_ALLOWED` costly failures;
        each still counts as a failure (False) on every state :meth:`masks` is asked."""

    # ------------------------------------------------------------------ lifecycle
    def __enter__(self) -> FeatureEngine:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        """Stop the sandbox's workers (idempotent); the engine cannot be used afterwards."""
        self._sandbox.close()

    # ------------------------------------------------------------------ evaluation
    def matrix(self, data: ContrastiveDataset) -> tuple[BoolMatrix, list[str | None]]:
        """The (examples x features) matrix and, per feature, why it could not be evaluated."""
        n, m = len(data), len(self.library)
        X = np.zeros((n, m), dtype=bool)
        errors: list[str | None] = [None] * m
        if self._dsl is not None:
            cols = np.asarray(self._dsl_idx)
            for s, codes in enumerate(data.states):
                rows = data.rows_of_state(s)
                masks = self._dsl.masks(codes)
                cells = data.cells[rows]
                X[np.ix_(rows, cols)] = masks[:, cells[:, 0], cells[:, 1]].T
        runnable = [i for i in self._src_idx if i not in self._static_errors]
        for i, reason in self._static_errors.items():
            errors[i] = reason
        if runnable:
            grids = [self.game.decode(c) for c in data.states]
            actions = [data.cells[data.rows_of_state(s)] for s in range(len(data.states))]
            order = np.concatenate([data.rows_of_state(s) for s in range(len(data.states))])
            outcomes = self._sandbox.evaluate(
                [self.library[i].source for i in runnable], grids, actions
            )
            for i, out in zip(runnable, outcomes, strict=True):
                if out.values is None:
                    errors[i] = out.error or "failed"
                else:
                    X[order, i] = out.values
        return X, errors

    def masks(self, codes: CodeGrid) -> BoolMatrix:
        """(features x H x W) values for a click on every cell of one state.

        A source feature that fails on this state is False everywhere (it cannot vote); one
        that timed out or killed its worker on :data:`SLOW_FAILURES_ALLOWED` states is not run
        again (evaluation would otherwise pay its timeout on every state).
        """
        h, w = codes.shape
        out = np.zeros((len(self.library), h, w), dtype=bool)
        if self._dsl is not None:
            out[self._dsl_idx] = self._dsl.masks(codes)
        skip = self._static_errors.keys() | self.dropped
        runnable = [i for i in self._src_idx if i not in skip]
        self.failures += len(self.dropped) + len(self._static_errors)  # never run: each False
        if self._static_errors and self.first_failure is None:
            i, reason = next(iter(self._static_errors.items()))
            self.first_failure = f"{self.library[i].id}: {reason}"
        if runnable:
            outcomes = self._sandbox.evaluate_grid(
                [self.library[i].source for i in runnable], self.game.decode(codes)
            )
            for i, res in zip(runnable, outcomes, strict=True):
                if res.values is not None:
                    out[i] = res.values.reshape(h, w)
                else:
                    self._failed(i, str(res.error))
        return out

    def _failed(self, i: int, error: str) -> None:
        """Count a failure of source feature ``i``; drop the feature after too many costly ones."""
        feature = self.library[i]
        self.failures += 1
        if self.first_failure is None:
            self.first_failure = f"{feature.id}: {error}"
        if not error.startswith(SLOW_FAILURES):
            return
        n = self._slow_failures[i] = self._slow_failures.get(i, 0) + 1
        if n >= SLOW_FAILURES_ALLOWED:
            self.dropped.add(i)
            log.warning(
                "feature %s (%s) failed on %d states (last: %s); it is not run again and counts "
                "as False on every further state",
                feature.id,
                feature.name[:60],
                n,
                error,
            )


@lru_cache(maxsize=65536)
def _parse(text: str, tokens: tuple[str, ...], group: tuple[GroupElement, ...]) -> Program:
    """Parsing is pure; libraries are re-parsed often (every engine, every repair round)."""
    return parse_program(text, tokens, group)


def _parse_feature(feature: Feature, game: Game, where: str = "") -> Program:
    """A DSL feature's program, or :class:`FeatureFileError` naming the feature (and ``where``,
    its file) with a hint: an unknown value most often means a library of another task."""
    try:
        return _parse(feature.source, game.tokens, game.symmetry_group)
    except FeatureFileError as exc:
        at = f"{where}: " if where else ""
        raise FeatureFileError(
            f"{at}feature {feature.id!r}: {exc}; is the library for another task than "
            f"{game.name}? (use a library made for {game.name}, or the task it was made for)"
        ) from None


def check_programs(library: FeatureLibrary, game: Game, where: str) -> None:
    """Parse every DSL feature of ``library`` for ``game`` now, so a library of another task is
    one message naming the file ``where`` and the feature, before any work starts."""
    for feature in library:
        if feature.kind == "dsl":
            _parse_feature(feature, game, where)


def with_prior(feature: Feature, game: Game) -> Feature:
    """Fill a missing prior: a DSL program's from the grammar, a source feature's from its
    size. A prior that is not a number (None, NaN) is missing; 0.0 is not."""
    prior = feature.log_prior
    if prior is not None and not math.isnan(prior):
        return feature
    if feature.kind == "dsl":
        return replace(feature, log_prior=_parse_feature(feature, game).log_prior)
    return replace(feature, log_prior=source_log_prior(feature.source))
