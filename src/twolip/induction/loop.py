"""The collision-guided repair loop (paper Sections 3.5-3.6, Algorithm 1).

Featurize, find mixed-label buckets, ask a proposer for features that split the top buckets,
keep the proposal only if it lowers R* (Proposition 1), repeat. Every round is recorded.
Proposers (LLM, guided search over the DSL) differ only in how they answer a request.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field, replace
from typing import Any, Protocol

import numpy as np
import numpy.typing as npt

from twolip.data import ContrastiveDataset
from twolip.errors import TwolipError
from twolip.features.collisions import CollisionReport
from twolip.features.featurize import Featurized, extend, featurize
from twolip.features.library import Feature, FeatureLibrary
from twolip.games import Game

log = logging.getLogger(__name__)


@dataclass
class RepairRequest:
    """What a proposer sees in one repair round."""

    round: int
    game: Game
    data: ContrastiveDataset
    library: FeatureLibrary
    X: npt.NDArray[np.bool_]
    collisions: CollisionReport
    top_buckets: int


class Proposer(Protocol):
    """Something that writes features: an initial library, then repairs."""

    name: str

    def initial(self, game: Game, data: ContrastiveDataset) -> list[Feature]: ...

    def repair(self, request: RepairRequest) -> list[Feature]: ...

    def values_of(
        self, features: list[Feature], data: ContrastiveDataset
    ) -> npt.NDArray[np.bool_] | None:
        """The features' values on ``data`` when the proposer already computed them (the
        guided search evaluates its whole program pool), else None: the loop evaluates."""
        ...


@dataclass
class RoundRecord:
    """One round of Algorithm 1, as stored with the model and drawn in Figure A.3."""

    round: int
    proposed: list[str]
    accepted: list[str]
    rejected: dict[str, str]
    r_star_before: float
    r_star_after: float
    mixed_before: int
    mixed_after: int
    pairs_before: int
    pairs_after: int
    library_size: int
    seconds: float
    note: str = ""

    def to_json(self) -> dict[str, Any]:
        return asdict(self)


@dataclass
class InducedLibrary(Featurized):
    """The loop's result: the accepted library featurized on the dataset (``verdicts`` holds
    every feature offered in any round), and its history."""

    rounds: list[RoundRecord] = field(default_factory=list)
    stopped_because: str = ""


def _unique_ids(features: list[Feature], taken: FeatureLibrary, origin: str) -> list[Feature]:
    """Give proposals ids that do not clash with the library, and tag their origin."""
    out = []
    used = {f.id for f in taken}
    for f in features:
        fid = f.id
        if fid in used:
            n = len(used) + 1
            while f"f{n}" in used:
                n += 1
            fid = f"f{n}"
        used.add(fid)
        out.append(replace(f, id=fid, origin=f.origin if f.origin != "initial" else origin))
    return out


def induce_library(
    game: Game,
    data: ContrastiveDataset,
    proposer: Proposer,
    *,
    initial: FeatureLibrary | None = None,
    rounds: int = 8,
    max_queries: int | None = None,
    r_star_threshold: float = 0.0,
    top_buckets: int = 3,
    workers: int = 2,
    progress: Callable[[str], None] | None = None,
) -> InducedLibrary:
    """Algorithm 1, lines 2-9: the initial library, then up to ``rounds`` repair rounds.

    ``initial`` skips the proposer's initial library (reusing a library on another task).
    Stops when no collision remains, R* falls to ``r_star_threshold`` or below, the rounds or
    the ``max_queries`` repair requests are used up, or a round's proposal is not accepted
    twice in a row. A proposer error ends the loop cleanly with what was accepted so far.
    """
    say = progress or log.info
    proposals = list(initial) if initial is not None else proposer.initial(game, data)
    current = featurize(
        game, data, proposals, workers=workers, values=proposer.values_of(proposals, data)
    )
    report = current.collisions
    say(
        f"initial library: {len(current.library)} of {len(proposals)} features kept, "
        f"R* = {report.r_star:.4f}, {report.n_mixed} mixed buckets"
    )
    verdicts = list(current.verdicts)
    result = InducedLibrary(current.library, current.X, verdicts, report)
    refusals = 0
    for k in range(1, rounds + 1):
        queries = k - 1
        if report.n_mixed == 0:
            result.stopped_because = "no collisions remain"
            break
        if report.r_star <= r_star_threshold:
            result.stopped_because = f"R* {report.r_star:.4f} <= threshold {r_star_threshold}"
            break
        if max_queries is not None and queries >= max_queries:
            result.stopped_because = f"query budget {max_queries} used"
            break
        t0 = time.perf_counter()
        request = RepairRequest(k, game, data, current.library, current.X, report, top_buckets)
        try:
            new = _unique_ids(proposer.repair(request), current.library, f"repair-{k}")
        except TwolipError as exc:
            result.stopped_because = f"proposer failed in round {k}: {exc}"
            say(result.stopped_because)
            break
        record = RoundRecord(
            round=k,
            proposed=[f.id for f in new],
            accepted=[],
            rejected={},
            r_star_before=report.r_star,
            r_star_after=report.r_star,
            mixed_before=report.n_mixed,
            mixed_after=report.n_mixed,
            pairs_before=report.n_pairs,
            pairs_after=report.n_pairs,
            library_size=len(current.library),
            seconds=0.0,
        )
        if new:
            offer = extend(
                current, game, data, new, workers=workers, values=proposer.values_of(new, data)
            )
            verdicts.extend(offer.verdicts)
            record.rejected = {v.feature_id: v.reason for v in offer.verdicts if not v.kept}
            trial = offer.extended
            if trial is not None:
                if trial.collisions.r_star < report.r_star:
                    current, report = trial, trial.collisions
                    record.accepted = offer.added
                else:
                    record.note = "rejected: the proposal does not lower R*"
                    for fid in offer.added:
                        record.rejected[fid] = "proposal did not lower R*"
        else:
            record.note = "the proposer had nothing to add"
        record.r_star_after = report.r_star
        record.mixed_after = report.n_mixed
        record.pairs_after = report.n_pairs
        record.library_size = len(current.library)
        record.seconds = round(time.perf_counter() - t0, 3)
        result.rounds.append(record)
        say(
            f"round {k}/{rounds}: {len(record.accepted)} of {len(new)} accepted, R* "
            f"{record.r_star_before:.4f} -> {record.r_star_after:.4f}, "
            f"{record.mixed_after} mixed buckets, {record.seconds:.1f} s"
        )
        refusals = 0 if record.accepted else refusals + 1
        if refusals >= 2:
            result.stopped_because = "two rounds in a row added nothing"
            break
    if not result.stopped_because:
        result.stopped_because = (
            "no collisions remain" if report.n_mixed == 0 else f"{rounds} rounds done"
        )
    result.library, result.X, result.collisions = current.library, current.X, report
    return result
