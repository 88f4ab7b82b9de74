"""Pair features: the literals a long rule's clauses test together, as one symmetric test.

A tree over single programs says "a block beside the rabbit, and the agent's way on the other
side is not empty" (Chase) with one clause for each side, and each clause repeats the rest of
its tests. For every clause of a rule, every two of its literals on DSL base programs P and Q
(P holding, not the clause's "the clicked cell holds t") become ``any_mirror(both(P, Q))`` and
``any_rotation(both(P, Q))``, with ``not Q`` where that literal is negated: one test for the
pair seen from either side, or from any side. Refit on a library with them, the posterior can
fold the mirrored or turned clauses of a long rule into one, and the folded test also holds on
the side no demonstration showed. Where this runs, and why, is
:attr:`twolip.pipeline.LearnSettings.pair_features_above`; :func:`refit_with_pairs` does it.
"""

from __future__ import annotations

import re
from collections.abc import Callable, Iterable, Sequence
from itertools import permutations
from typing import Any

from twolip.data import ContrastiveDataset, Demonstration
from twolip.features.dsl.parser import parse_program, program_from_tree
from twolip.features.dsl.syntax import (
    AnyMirror,
    AnyRotation,
    AtActionCell,
    AtCellWithValue,
    BaseRoot,
    Both,
    Program,
    clicked_cell_test,
    variants,
)
from twolip.features.featurize import Featurized, extend
from twolip.features.filtering import Verdict
from twolip.features.library import Feature, dsl_feature
from twolip.games import Game
from twolip.learner import PolicyLearner
from twolip.policy.dnf import DNF
from twolip.validation import library_accuracy


def _base_programs(
    columns: Sequence[int], library: Sequence[Feature], tokens: Sequence[str]
) -> dict[int, BaseRoot]:
    """Those of the library's ``columns`` that are DSL base programs, not a click-token test."""
    out: dict[int, BaseRoot] = {}
    for j in columns:
        feature = library[j]
        if feature.kind != "dsl":
            continue
        tree = parse_program(feature.source, tokens).tree
        if isinstance(tree, AtCellWithValue | AtActionCell) and clicked_cell_test(tree) is None:
            out[j] = tree
    return out


def pair_programs(rule: DNF, library: Sequence[Feature], tokens: Sequence[str]) -> list[Program]:
    """The symmetric pairs of ``rule``'s clauses (indices into ``library``), each once, best
    prior first (ties: in the order the clauses give them)."""
    bases = _base_programs(rule.features, library, tokens)
    found: dict[str, Program] = {}
    for clause in rule.clauses:
        literals = [(j, holds) for j, holds in clause if j in bases]
        for (a, a_holds), (b, b_holds) in permutations(literals, 2):
            if not a_holds:  # both(P, not Q) negates the second program only
                continue
            pair = Both(bases[a], bases[b], negated=not b_holds)
            for node in (AnyMirror(pair), AnyRotation(pair)):
                if len(variants(node)) > 1:
                    program = program_from_tree(node, tokens)
                    found.setdefault(program.text, program)
    programs = list(found.values())
    order = sorted(range(len(programs)), key=lambda i: (-programs[i].log_prior, i))
    return [programs[i] for i in order]


PAIR_ROUNDS = 2
"""At most this many pair refits, each on the pairs of the last kept rule while it is longer
than the limit. With scikit-learn's trees the oracle's 1000-program Chase rule needed two (51
-> 31 -> 18 literals); with twolip's one does (51 -> 18), as for the oracle's 2000- and
500-program Chase rules and its ReachForTheStar rule, so a second round runs only where a
refit rule stays longer."""

_NUMBERED = re.compile(r"p([0-9]{1,9})")


def pair_features(
    rule: DNF,
    library: Sequence[Feature],
    tokens: Sequence[str],
    taken: Iterable[str] = (),
    origin: str = "pairs",
) -> list[Feature]:
    """:func:`pair_programs` as library features, numbered ``p<n>`` after every ``p`` id of the
    library and of ``taken`` (the ids of features offered before and refused: a report lists
    them, so no id means two features)."""
    numbers = [
        int(m.group(1)) for i in [*taken, *(f.id for f in library)] if (m := _NUMBERED.fullmatch(i))
    ]
    start = max(numbers, default=0) + 1
    return [
        dsl_feature(p.text, p.log_prior, start + k, origin=origin)
        for k, p in enumerate(pair_programs(rule, library, tokens))
    ]


def refit_with_pairs(
    game: Game,
    demos: Sequence[Demonstration],
    data: ContrastiveDataset,
    learner: PolicyLearner,
    featurized: Featurized,
    *,
    rounds: int = 1,
    limit: int = 0,
    taken: Sequence[str] = (),
    folds: int = 5,
    workers: int = 2,
    extra_stats: dict[str, Any] | None = None,
    progress: Callable[[str], None] | None = None,
) -> tuple[dict[str, Any], list[Verdict]]:
    """Fit ``learner`` (fitted on ``featurized``) again with the pair features of its MAP rule,
    and keep the refit when its MAP rule is shorter and its held-out accuracy (``folds``
    demonstration folds) no lower; else the learner is left as the last kept fit left it. A
    kept refit whose rule still has more than ``limit`` literals is refit with the pairs of its
    own rule, up to ``rounds`` refits in all.

    Returns what was tried: features offered and added over every round tried, the first
    fit's and the final rule's lengths and held-out accuracies (the final one is the first's
    when no refit was kept), whether one was, and each round's record under ``rounds``; and
    the verdicts on the pair features of the kept refits. ``taken``: ids of features refused
    before."""
    say = progress or (lambda _m: None)
    assert learner.policy_ is not None
    before = learner.policy_.map_particle.num_literals
    records: list[dict[str, Any]] = []
    verdicts: list[Verdict] = []
    scored: tuple[float | None, ...] = ()  # the current library's held-out accuracy, once known
    for _ in range(rounds):
        record, grown = _refit_round(
            game, demos, data, learner, featurized, scored, taken, folds, workers, extra_stats, say
        )
        records.append(record)
        if grown is None:
            break
        scored = (record["held_out_after"],)
        verdicts.extend(grown.verdicts[len(featurized.verdicts) :])
        featurized = grown
        if record["literals_after"] <= limit:
            break
    kept = [r for r in records if r["kept"]]
    first_score = records[0].get("held_out_before")
    summary = {
        "offered": sum(r["offered"] for r in records),
        "added": sum(r["added"] for r in records),
        "literals_before": before,
        "literals_after": learner.policy_.map_particle.num_literals,
        "kept": bool(kept),
        "held_out_before": first_score,
        "held_out_after": kept[-1]["held_out_after"] if kept else first_score,
        "rounds": records,
    }
    return summary, verdicts


def _refit_round(
    game: Game,
    demos: Sequence[Demonstration],
    data: ContrastiveDataset,
    learner: PolicyLearner,
    featurized: Featurized,
    scored: tuple[float | None, ...],
    taken: Sequence[str],
    folds: int,
    workers: int,
    extra_stats: dict[str, Any] | None,
    say: Callable[[str], None],
) -> tuple[dict[str, Any], Featurized | None]:
    """One refit: its record, and the grown library when the refit is kept (None: the learner
    is put back as it was). ``scored``: ``featurized``'s held-out accuracy when a kept round
    already computed it, else empty."""
    first, first_featurized = learner.policy_, learner.featurized_
    assert first is not None
    before = first.map_particle.num_literals
    used = [*taken, *(v.feature_id for v in featurized.verdicts)]
    offered = pair_features(first.map_particle, featurized.library, game.tokens, used)
    grown = extend(featurized, game, data, offered, workers=workers)
    record: dict[str, Any] = {"offered": len(offered), "added": len(grown.added)}
    record.update(literals_before=before, literals_after=before, kept=False)
    if grown.extended is None:
        return record, None
    learner.fit(game, demos, data, grown.extended, progress=say, extra_stats=extra_stats)
    second = learner.policy_
    assert second is not None
    after = second.map_particle.num_literals

    def accuracy(lib: Featurized) -> float | None:
        return library_accuracy(learner, data, lib.library, lib.X, game.tokens, folds=folds)

    scores = (
        (scored[0] if scored else accuracy(featurized), accuracy(grown.extended))
        if after < before
        else (None, None)
    )
    kept = after < before and (None in scores or scores[1] >= scores[0])  # type: ignore[operator]
    record.update(held_out_before=scores[0], held_out_after=scores[1])
    record.update(literals_after=after, kept=kept)
    say(
        f"pair features: {len(grown.added)} of {len(offered)} added; MAP rule {before} -> "
        f"{after} literals, held-out accuracy {scores[0]} -> {scores[1]}; "
        + ("refit kept" if kept else "the previous fit kept")
    )
    if not kept:
        learner.policy_, learner.featurized_ = first, first_featurized
        return record, None
    return record, grown.extended
