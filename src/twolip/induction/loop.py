"""The collision-guided repair loop (paper Sections 3.5-3.6, Algorithm 1).

Featurize, find mixed-label buckets, ask a proposer for features that split the top buckets,
keep the proposal only if it lowers R* (Proposition 1), repeat. Every round is recorded, and so
is every refused proposal with its reason (:class:`Refusal`), shown in the progress output.
Proposers (LLM, guided search over the DSL) differ only in how they answer a request; a proposer
with ``judges_features = True`` (the LLM's) has each of its features judged on its own, greedily,
instead of the whole proposal at once, with at most :data:`MAX_ACCEPTED_PER_TEMPLATE` accepted
per template and round, so a template's many expansions cannot lower R* by memorizing.
"""

from __future__ import annotations

import logging
import time
from collections import Counter
from collections.abc import Callable, Iterable, Sequence
from dataclasses import asdict, dataclass, field, fields, replace
from typing import Any, Protocol

import numpy as np
import numpy.typing as npt

from twolip.data import ContrastiveDataset
from twolip.errors import OfflineCacheMissError, TwolipError
from twolip.features.collisions import CollisionReport, find_collisions
from twolip.features.featurize import Featurized, Values, extend, featurize
from twolip.features.filtering import Verdict
from twolip.features.library import Feature, FeatureLibrary
from twolip.games import Game

log = logging.getLogger(__name__)

MAX_ACCEPTED_PER_TEMPLATE = 3
"""Features of one template family (``name[...]``) a repair round may accept."""
MAX_REFUSALS_SHOWN = 20
"""Refusals listed one by one (under ``-v``, by ``twolip show``, open in the report); the rest
are counted and stored."""
"""Refusals listed per stage in the progress output (all are stored)."""

RefusalKind = str
"""shortcut, sandbox, constant, duplicate or repair rule."""


@dataclass(frozen=True)
class Refusal:
    """A proposed feature that did not enter the library, and why."""

    stage: str
    feature_id: str
    name: str
    kind: RefusalKind
    reason: str

    def __str__(self) -> str:
        return f"{self.stage}: {self.name} ({self.feature_id}) refused [{self.kind}]: {self.reason}"

    def to_json(self) -> dict[str, str]:
        return {
            "stage": self.stage,
            "feature_id": self.feature_id,
            "name": self.name,
            "kind": self.kind,
            "reason": self.reason,
        }


def verdict_kind(reason: str) -> RefusalKind:
    """The kind of a filtering verdict's reason (see :mod:`twolip.features.filtering`)."""
    if reason.startswith("constant"):
        return "constant"
    if reason.startswith("duplicates"):
        return "duplicate"
    return "sandbox"


def family(name: str) -> str:
    """The template a feature was expanded from: ``near[token=empty]`` -> ``near``."""
    return name.partition("[")[0]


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

    def values_of(self, features: list[Feature], data: ContrastiveDataset) -> Values | None:
        """The features' values on ``data`` when the proposer already computed them (the
        guided search evaluates its whole program pool), as a matrix or packed by column,
        else None: the loop evaluates."""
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
    seconds: float | None = None
    """Wall-clock time of the round (None: read back from a model file, which keeps no
    timings)."""
    note: str = ""

    def to_json(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_json(cls, data: Any) -> RoundRecord | None:
        """The round a model's ``stats["rounds"]`` entry records, or None when it is not one."""
        if not isinstance(data, dict):
            return None
        names = {f.name for f in fields(cls)}
        try:
            return cls(**{k: v for k, v in data.items() if k in names})
        except TypeError:  # a field missing
            return None


@dataclass
class InducedLibrary(Featurized):
    """The loop's result: the accepted library featurized on the dataset (``verdicts`` holds
    every feature offered in any round), and its history."""

    rounds: list[RoundRecord] = field(default_factory=list)
    stopped_because: str = ""
    stopped_by: Exception | None = field(default=None, repr=False, compare=False)
    """The proposer's error that ended the repair rounds, if one did: learning goes on with the
    rounds done, and a sweep can tell a server gone away from the method's own result."""
    refusals: list[Refusal] = field(default_factory=list)
    """Every proposal that did not enter the library: the proposer's own refusals (shortcuts,
    duplicates in a reply), filtering (sandbox, constant, duplicate), the repair rule and (for a
    single proposer) the held-out check."""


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


def _proposer_refusals(proposer: Proposer, stage: str) -> list[Refusal]:
    """What the proposer refused itself since it was last asked (the LLM's shortcut checks)."""
    take = getattr(proposer, "take_refusals", None)
    return list(take(stage)) if take is not None else []


def _filter_refusals(
    stage: str, features: Sequence[Feature], verdicts: Sequence[Verdict]
) -> list[Refusal]:
    names = {f.id: f.name for f in features}
    return [
        Refusal(
            stage,
            v.feature_id,
            names.get(v.feature_id, v.feature_id),
            verdict_kind(v.reason),
            v.reason,
        )
        for v in verdicts
        if not v.kept
    ]


def _log_refusals(refusals: Sequence[Refusal]) -> None:
    """One debug line per refused feature, shown by ``-v`` (the progress line counts them by
    kind, and the model stores them all)."""
    for r in refusals[:MAX_REFUSALS_SHOWN]:
        log.debug(f"  refused {r.name} ({r.feature_id}) [{r.kind}]: {r.reason}")
    if len(refusals) > MAX_REFUSALS_SHOWN:
        log.debug(
            f"  and {len(refusals) - MAX_REFUSALS_SHOWN} more refused (all are stored with the model)"
        )


def kinds_text(kinds: Iterable[str]) -> str:
    """``10 constant, 2 duplicate``: how many of each refusal kind, most common first."""
    return ", ".join(f"{n} {kind}" for kind, n in Counter(kinds).most_common())


def _refused_text(refusals: Sequence[Refusal]) -> str:
    """`` (12 refused: 10 constant, 2 duplicate)``; empty for none."""
    if not refusals:
        return ""
    return f" ({len(refusals)} refused: {kinds_text(r.kind for r in refusals)})"


def _kept_text(kept: int, offered: int, refusals: Sequence[Refusal]) -> str:
    return f"{kept} of {offered} kept{_refused_text(refusals)}"


def select_features(
    X: npt.NDArray[np.bool_],
    X_new: npt.NDArray[np.bool_],
    y: npt.NDArray[np.bool_],
    report: CollisionReport,
    families: Sequence[str],
    cap: int = MAX_ACCEPTED_PER_TEMPLATE,
) -> tuple[list[int], CollisionReport]:
    """Greedy forward selection: repeatedly add the new column that lowers R* the most (ties:
    the earlier one), at most ``cap`` per family; stop when none lowers it."""
    chosen: list[int] = []
    per_family: Counter[str] = Counter()
    current, best = X, report
    while True:
        pick: tuple[int, CollisionReport, npt.NDArray[np.bool_]] | None = None
        for j in range(X_new.shape[1]):
            if j in chosen or per_family[families[j]] >= cap:
                continue
            trial_X = np.concatenate([current, X_new[:, [j]]], axis=1)
            trial = find_collisions(trial_X, y)
            target = pick[1].r_star if pick is not None else best.r_star
            if trial.r_star < target - 1e-12:
                pick = (j, trial, trial_X)
        if pick is None:
            return chosen, best
        j, best, current = pick
        chosen.append(j)
        per_family[families[j]] += 1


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
    twice in a row. A proposer error ends the loop cleanly with what was accepted so far, but
    for a reply missing from the cache of an offline run: that is raised, so an offline run
    learns the model its cache holds or none.
    """
    say = progress or log.info
    proposals = list(initial) if initial is not None else proposer.initial(game, data)
    refused = [] if initial is not None else _proposer_refusals(proposer, "initial")
    offered = len(proposals) + len(refused)
    current = featurize(
        game, data, proposals, workers=workers, values=proposer.values_of(proposals, data)
    )
    refused += _filter_refusals("initial", proposals, current.verdicts)
    report = current.collisions
    say(
        f"initial library: {_kept_text(len(current.library), offered, refused)}, "
        f"R* = {report.r_star:.4f}, {report.n_mixed} mixed buckets"
    )
    _log_refusals(refused)
    verdicts = list(current.verdicts)
    result = InducedLibrary(current.library, current.X, verdicts, report, refusals=refused)
    per_feature = bool(getattr(proposer, "judges_features", False))
    misses = 0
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
        stage = f"round {k}"
        try:
            new = _unique_ids(proposer.repair(request), current.library, f"repair-{k}")
        except OfflineCacheMissError:  # offline means offline: no other model than the cache's
            raise
        except TwolipError as exc:
            result.stopped_because = f"proposer failed in round {k}: {exc}"
            result.stopped_by = exc
            say(result.stopped_because)
            break
        round_refused = _proposer_refusals(proposer, stage)
        offered_k = len(new) + len(round_refused)
        record = RoundRecord(
            round=k,
            proposed=[f.id for f in new],
            accepted=[],
            rejected={r.feature_id: r.reason for r in round_refused},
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
            round_refused += _filter_refusals(stage, new, offer.verdicts)
            record.rejected.update({v.feature_id: v.reason for v in offer.verdicts if not v.kept})
            picked, current, report, why = _judge_offer(
                current, offer.extended, offer.added, data, report, per_feature
            )
            record.accepted = picked
            if offer.added and not picked and not per_feature:
                record.note = "rejected: the proposal does not lower R*"
            by_id = {f.id: f for f in new}
            for fid in offer.added:
                if fid not in picked:
                    record.rejected[fid] = why
                    round_refused.append(Refusal(stage, fid, by_id[fid].name, "repair rule", why))
        else:
            record.note = "the proposer had nothing to add"
        record.r_star_after = report.r_star
        record.mixed_after = report.n_mixed
        record.pairs_after = report.n_pairs
        record.library_size = len(current.library)
        record.seconds = round(time.perf_counter() - t0, 3)
        result.rounds.append(record)
        result.refusals.extend(round_refused)
        refused_text = _refused_text(round_refused)
        say(
            f"round {k}/{rounds}: {len(record.accepted)} of {offered_k} accepted{refused_text}, R* "
            f"{record.r_star_before:.4f} -> {record.r_star_after:.4f}, "
            f"{record.mixed_after} mixed buckets, {record.seconds:.1f} s"
        )
        _log_refusals(round_refused)
        misses = 0 if record.accepted else misses + 1
        if misses >= 2:
            result.stopped_because = "two rounds in a row added nothing"
            break
    if not result.stopped_because:
        result.stopped_because = (
            "no collisions remain" if report.n_mixed == 0 else f"{rounds} rounds done"
        )
    result.library, result.X, result.collisions = current.library, current.X, report
    result.verdicts = verdicts
    return result


def _judge_offer(
    current: Featurized,
    extended: Featurized | None,
    added: list[str],
    data: ContrastiveDataset,
    report: CollisionReport,
    per_feature: bool,
) -> tuple[list[str], Featurized, CollisionReport, str]:
    """The repair rule: (accepted ids, library, its collisions, why the rest were refused).

    The whole proposal is accepted when it lowers R*; with ``per_feature`` each new feature is
    judged on its own (:func:`select_features`)."""
    if extended is None or not added:
        return [], current, report, ""
    if not per_feature:
        if extended.collisions.r_star < report.r_star:
            return added, extended, extended.collisions, ""
        return [], current, report, "proposal did not lower R*"
    why = (
        "did not lower R* (judged per feature, at most "
        f"{MAX_ACCEPTED_PER_TEMPLATE} per template and round)"
    )
    n = len(current.library)
    new_lib = list(extended.library)[n:]
    chosen, _ = select_features(
        current.X, extended.X[:, n:], data.y, report, [family(f.name) for f in new_lib]
    )
    if not chosen:
        return [], current, report, why
    keep = sorted(chosen)
    library = FeatureLibrary([*current.library, *(new_lib[j] for j in keep)])
    X = np.concatenate([current.X, extended.X[:, [n + j for j in keep]]], axis=1)
    accepted = Featurized(library, X, extended.verdicts, find_collisions(X, data.y))
    return [new_lib[j].id for j in keep], accepted, accepted.collisions, why
