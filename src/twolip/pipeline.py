"""Algorithm 1 end to end: demonstrations -> feature library -> posterior policy.

One function serves ``twolip learn``, ``twolip run`` and the experiment sweeps, so every entry
point learns the same way from the same recorded settings.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any, Literal

from twolip.data import Demonstration, collect_demonstrations
from twolip.features.library import FeatureLibrary
from twolip.games import get_game
from twolip.induction.loop import InducedLibrary, Proposer, induce_library
from twolip.induction.portfolio import check_rounds, induce_validated
from twolip.learner import Featurized, PolicyLearner, featurize_and_filter
from twolip.policy.learned import LearnedPolicy

ProposerName = Literal["guided", "llm", "dsl"]


@dataclass
class LearnSettings:
    """Everything that shapes a learned policy besides the task and the demonstrations."""

    proposer: ProposerName = "guided"
    programs: int = 2000
    """Oracle DSL budget (``proposer="dsl"``)."""
    rounds: int = 8
    """Repair rounds R (guided: each adds a few programs; llm: one query each). 8, as in the
    authors' code; on generated instances it beats 25 (``scripts/tune_guided.py --rounds 25``:
    longer repair over-specializes ReachForTheStar's library)."""
    queries: int | None = None
    guided_initial: int | None = None
    """None: the token library (what is clicked, what is present); N: the grammar's first N."""
    guided_pool: int = 5000
    guided_allow_anchors: bool = False
    """Let the guided search propose coordinate anchors (for comparisons only)."""
    guided_strategies: tuple[str, ...] = ("split", "screen-map")
    """Guided search strategies (:data:`twolip.induction.guided.STRATEGIES`), run in turn; the
    library that best predicts held-out demonstrations is kept (ties: the earlier one)."""
    cv_folds: int = 5
    top_buckets: int = 3
    r_star_threshold: float = 0.0
    repair: bool = True
    """False reuses a given library as it is (the transfer experiment)."""
    learner: PolicyLearner = field(default_factory=PolicyLearner)

    def __post_init__(self) -> None:
        from twolip.induction.guided import check_strategies

        check_strategies(self.guided_strategies)
        if self.cv_folds < 2:
            raise ValueError(f"cv_folds must be >= 2, got {self.cv_folds}")

    def to_json(self) -> dict[str, Any]:
        return {
            "proposer": self.proposer,
            "programs": self.programs if self.proposer == "dsl" else None,
            "rounds": self.rounds,
            "queries": self.queries,
            "guided_initial": self.guided_initial,
            "guided_pool": self.guided_pool,
            "guided_allow_anchors": self.guided_allow_anchors,
            "guided_strategies": list(self.guided_strategies),
            "cv_folds": self.cv_folds,
            "top_buckets": self.top_buckets,
            "r_star_threshold": self.r_star_threshold,
            "repair": self.repair,
        }


@dataclass
class LearnResult:
    policy: LearnedPolicy
    demos: list[Demonstration]
    induced: InducedLibrary | None
    seconds: float


def learn_policy(
    task: str,
    demo_ids: Sequence[int],
    settings: LearnSettings,
    *,
    library: FeatureLibrary | None = None,
    proposer: Proposer | None = None,
    progress: Callable[[str], None] | None = None,
) -> LearnResult:
    """Learn ``task`` from the expert's demonstrations on canonical instances ``demo_ids``.

    ``library`` starts from a given library (``--features``): with ``settings.repair`` it is
    repaired by the proposer, without it is used as is. ``proposer`` overrides the one named in
    ``settings`` (the LLM proposer needs a configured client, so callers build it).
    """
    say = progress or (lambda _m: None)
    t0 = time.perf_counter()
    game = get_game(task)
    demos = collect_demonstrations(game, demo_ids)
    learner = settings.learner
    data = learner.build_dataset(game, demos)
    induced: InducedLibrary | None = None
    trials: list[dict[str, Any]] = []
    round_checks: list[dict[str, Any]] = []
    chosen: str | None = None
    if settings.proposer == "dsl" and library is None:
        from twolip.induction.oracle import oracle_library

        featurized = featurize_and_filter(
            game, data, oracle_library(game, settings.programs), workers=learner.workers
        )
        source = f"oracle DSL, first {settings.programs} programs"
    elif library is not None and not settings.repair:
        featurized = featurize_and_filter(game, data, library, workers=learner.workers)
        source = "given library, no repair"
    else:
        loop: dict[str, Any] = {
            "rounds": settings.rounds,
            "max_queries": settings.queries,
            "r_star_threshold": settings.r_star_threshold,
            "top_buckets": settings.top_buckets,
            "workers": learner.workers,
        }
        if proposer is None and settings.proposer != "guided":
            raise ValueError(
                f"proposer {settings.proposer!r} needs to be built by the caller "
                "(an LLM client is required)"
            )
        if proposer is None:
            validated = induce_validated(
                game,
                data,
                guided_strategies(settings),
                learner,
                folds=settings.cv_folds,
                initial=library,
                progress=say,
                **loop,
            )
            induced = validated.induced
            trials = [t.to_json() for t in validated.trials]
            trials += [
                {"strategy": n, "not_run": "an earlier one scored 1.0"} for n in validated.skipped
            ]
            chosen = validated.chosen
            name = f"guided proposer, strategy {chosen}"
        else:
            induced = induce_library(game, data, proposer, initial=library, progress=say, **loop)
            induced, checks = check_rounds(
                induced, data, learner, folds=settings.cv_folds, progress=say
            )
            round_checks = [c.to_json() for c in checks]
            name = f"{proposer.name} proposer"
        featurized = Featurized(induced.library, induced.X, induced.verdicts, induced.collisions)
        source = f"{name}, {len(induced.rounds)} repair rounds ({induced.stopped_because})"
    say(f"features: {source}")
    learner.fit(
        game,
        demos,
        featurized.library,
        dataset=data,
        featurized=featurized,
        progress=say,
        extra_stats={
            "feature_source": source,
            "repair_rounds": len(induced.rounds) if induced else 0,
            "rounds": [r.to_json() for r in induced.rounds] if induced else [],
            "strategy": chosen,
            "strategies": trials,
            "held_out_rounds": round_checks,
            "refused": [r.to_json() for r in induced.refusals] if induced else [],
        },
    )
    policy = learner.policy_
    assert policy is not None
    policy.settings["learning"] = settings.to_json()
    seconds = time.perf_counter() - t0
    policy.stats["learn_seconds"] = round(seconds, 3)
    return LearnResult(policy=policy, demos=demos, induced=induced, seconds=seconds)


def guided_strategies(settings: LearnSettings) -> list[tuple[str, Proposer]]:
    """A fresh guided proposer per strategy named in ``settings``, sharing the run's learner."""
    from twolip.induction.guided import STRATEGIES, GuidedProposer, ProgramPool

    pool = ProgramPool(max(settings.guided_pool, settings.guided_initial or 0))
    return [
        (
            name,
            GuidedProposer(
                initial_programs=settings.guided_initial,
                pool_size=settings.guided_pool,
                allow_anchors=settings.guided_allow_anchors,
                learner=settings.learner,
                pool=pool,
                name=f"guided[{name}]",
                **STRATEGIES[name],
            ),
        )
        for name in settings.guided_strategies
    ]
