"""Algorithm 1 end to end: demonstrations -> feature library -> posterior policy.

One function serves ``twolip learn``, ``twolip run`` and the experiment sweeps, so every entry
point learns the same way from the same recorded settings.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Literal

from twolip.bounds import check as check_bound
from twolip.bounds import check_optional as check_optional_bound
from twolip.data import ContrastiveDataset, DatasetSettings, Demonstration, collect_demonstrations
from twolip.errors import InvalidSettingsError
from twolip.features.featurize import Featurized, featurize
from twolip.features.filtering import Verdict
from twolip.features.library import FeatureLibrary
from twolip.games import Game, get_game
from twolip.induction import pairs as pair_refit
from twolip.induction.loop import InducedLibrary, Proposer, induce_library
from twolip.induction.portfolio import check_rounds, induce_validated
from twolip.induction.strategies import (
    STRATEGIES,
    check_strategies,
    default_strategies,
)
from twolip.learner import FEW_SHOT, PolicyLearner
from twolip.policy.learned import LearnedPolicy
from twolip.settings_checks import check_integer, check_number, check_optional_integer

log = logging.getLogger(__name__)

ProposerName = Literal["guided", "llm", "dsl"]


@dataclass
class LearnSettings:
    """Everything that shapes a learned policy besides the task and the demonstrations."""

    proposer: ProposerName = "guided"
    programs: int = 2000
    """Oracle DSL budget (``proposer="dsl"``)."""
    rounds: int = 8
    """Repair rounds R (guided: each adds a few programs; llm: one query each). 8, as in the
    authors' code; on generated instances it beats 25 (``studies/tune_guided.py --rounds 25``:
    longer repair over-specializes ReachForTheStar's library)."""
    queries: int | None = None
    guided_initial: int | None = None
    """None: each strategy's own start (the token library, what is clicked and what is
    present, unless the strategy names one); N: the grammar's first N, for every strategy."""
    guided_pool: int = 5000
    guided_allow_anchors: bool = False
    """Let the guided search propose coordinate anchors (for comparisons only)."""
    guided_strategies: tuple[str, ...] | None = None
    """Guided search strategies (:data:`twolip.induction.strategies.STRATEGIES`), run in turn; the
    library that best predicts held-out demonstrations is kept (ties: the earlier one). None:
    chosen by the number of demonstrations
    (:func:`~twolip.induction.strategies.default_strategies`)."""
    cv_folds: int = 5
    held_out_rollouts: bool = False
    """Choose among guided strategies first by how many held-out demonstrations' instances
    each library's fold policies solve when played out, then by held-out accuracy (False:
    accuracy alone)."""
    hold_out_states: bool = False
    """With a single demonstration, hold out its states for the strategy choice and the round
    check (False: nothing is held out; the first strategy runs unchecked). Chosen on generated
    instances by ``studies/study_fewshot.py`` (``studies/results/fewshot/``)."""
    top_buckets: int = 3
    r_star_threshold: float = 0.0
    repair: bool = True
    """False reuses a given library as it is (the transfer experiment)."""
    dataset: DatasetSettings = field(default_factory=DatasetSettings)
    workers: int = 2
    """Sandbox worker processes for source features."""
    learner: PolicyLearner = field(default_factory=PolicyLearner)
    """Level 2: the posterior over rules (its ``seed`` also drives sampled negatives)."""
    few_shot_max_demos: int = 5
    """With at most this many demonstrations, the learner's fields named in
    :data:`twolip.learner.FEW_SHOT` take those values, whatever ``learner`` says (0: never, so
    the learner is used as given, but for ``oracle_compress`` with the oracle DSL; set that to
    None too to use it exactly as given). Chosen on generated instances by
    ``studies/study_fewshot.py``: the few-shot values win at 2-5 demonstrations and lose at 10."""
    guided_symmetries: bool = True
    """The guided proposer also learns from every demonstration under each symmetry the game
    declares (:attr:`DatasetSettings.symmetries`; for the built-in games, the left-right mirror
    with the arrows swapped), whatever the number of demonstrations: chosen by leave-one-task-out
    at 10 demonstrations (``studies/results/symmetries10.md``: 0.987 on the tasks left out,
    against 0.969 with the images at 1-5 demonstrations only; Chase 0.77 -> 0.99). The oracle DSL, LPP
    reimplemented, and the LLM proposer learn from the demonstrations alone."""
    oracle_compress: int | None = 0
    """Clause re-induction for the oracle DSL with more than ``few_shot_max_demos``
    demonstrations, whatever ``learner`` says (None: the learner's own). 0, chosen on generated
    instances (``studies/results/fewshot/README.md``): re-induction picks each literal from
    the whole library, and among the oracle's 2000 programs it finds layout anchors again
    (oracle 440 vs 422 and 443 vs 427 of 500 at 10 demonstrations, Chase most; larger-board
    Chase 22 vs 14 of 30). The guided proposer's small libraries keep it (487 vs 484, 483 vs
    480 with it), as do the few-shot settings."""
    pair_features_above: int | None = 20
    """With the guided or the oracle DSL proposer repairing its library and more than
    ``few_shot_max_demos`` demonstrations, a MAP rule of more than this many literals is refit
    with its pair features (:func:`twolip.induction.pairs.refit_with_pairs`; None: never). 20,
    the readability target of 20 literals, chosen on generated instances
    (``studies/results/fewshot/README.md``): of the guided 10-demonstration rules only Chase's is longer (39 -> 19
    literals at equal success); refitting the shorter ones too costs StopTheFall and
    ReachForTheStar. The oracle DSL's rules too (Chase
    at the LPP budget of 1000 programs 51 -> 18 literals and 388 -> 441 of 600 generated
    wins; at 2000, 41 -> 18 and 440 -> 429; measured with scikit-learn's trees). The LLM proposer, unmeasured, is not refit."""

    def __post_init__(self) -> None:
        if self.guided_strategies is not None:
            check_strategies(self.guided_strategies)
        if self.proposer not in PROPOSERS:
            raise InvalidSettingsError(
                f"unknown proposer {self.proposer!r}: expected one of {', '.join(PROPOSERS)}"
            )
        check_integer("cv_folds", self.cv_folds, 2)
        check_bound("programs", self.programs)
        check_bound("rounds", self.rounds)
        check_optional_bound("queries", self.queries)
        check_optional_integer("guided_initial", self.guided_initial, 1)
        check_integer("guided_pool", self.guided_pool, 1)
        check_integer("top_buckets", self.top_buckets, 1)
        check_number("r_star_threshold", self.r_star_threshold, 0.0, 1.0, high_open=False)
        check_bound("workers", self.workers)
        check_integer("few_shot_max_demos", self.few_shot_max_demos, 0)
        self.learner.check_settings()
        check_optional_integer(
            "oracle_compress", self.oracle_compress, 0, " (particles to re-induce)"
        )
        check_optional_integer(
            "pair_features_above", self.pair_features_above, 0, " (MAP rule literals)"
        )

    def to_json(self) -> dict[str, Any]:
        return {
            "proposer": self.proposer,
            "programs": self.programs if self.proposer == "dsl" else None,
            "rounds": self.rounds,
            "queries": self.queries,
            "guided_initial": self.guided_initial,
            "guided_pool": self.guided_pool,
            "guided_allow_anchors": self.guided_allow_anchors,
            "guided_strategies": (  # what ran: none for the dsl and LLM proposers
                list(self.guided_strategies)
                if self.guided_strategies is not None and self.proposer == "guided"
                else None
            ),
            "cv_folds": self.cv_folds,
            "held_out_rollouts": self.held_out_rollouts,
            "hold_out_states": self.hold_out_states,
            "top_buckets": self.top_buckets,
            "r_star_threshold": self.r_star_threshold,
            "repair": self.repair,
            "few_shot_max_demos": self.few_shot_max_demos,
            "guided_symmetries": self.guided_symmetries,
            "oracle_compress": self.oracle_compress,
            "pair_features_above": self.pair_features_above,
        }


def for_demonstrations(settings: LearnSettings, num_demos: int) -> LearnSettings:
    """``settings`` as they apply to ``num_demos`` demonstrations: the few-shot learner fields
    (:data:`twolip.learner.FEW_SHOT`) when there are at most ``few_shot_max_demos``, else the
    oracle's ``oracle_compress``; for the guided proposer, the demonstrations' images under the
    game's symmetries (``guided_symmetries``); and the guided strategies for that many when
    none are named."""
    few = num_demos <= settings.few_shot_max_demos
    strategies = settings.guided_strategies
    if strategies is None:
        strategies = default_strategies(num_demos, settings.few_shot_max_demos)
    learner = replace(settings.learner, **FEW_SHOT) if few else settings.learner
    oracle_compress = settings.oracle_compress if settings.proposer == "dsl" else None
    if oracle_compress is not None and not few and learner.compress != oracle_compress:
        learner = replace(learner, compress=oracle_compress)
    dataset = settings.dataset
    moved = dataset.mirror or dataset.symmetries
    if settings.guided_symmetries and settings.proposer == "guided" and not moved:
        dataset = replace(dataset, symmetries=True)
    if (
        strategies == settings.guided_strategies
        and learner is settings.learner
        and dataset is settings.dataset
    ):
        return settings
    return replace(settings, learner=learner, guided_strategies=strategies, dataset=dataset)


@dataclass
class LearnResult:
    policy: LearnedPolicy
    demos: list[Demonstration]
    induced: InducedLibrary | None
    seconds: float
    verdicts: list[Verdict] = field(default_factory=list)
    """Every feature a repairing proposer offered, kept or not (none for the oracle DSL's
    programs and for a library reused as it is), and the pair features of the kept refits."""


def learn_policy(
    task: str,
    demo_ids: Sequence[int] | None,
    settings: LearnSettings,
    *,
    demonstrations: Sequence[Demonstration] | None = None,
    library: FeatureLibrary | None = None,
    proposer: Proposer | None = None,
    progress: Callable[[str], None] | None = None,
) -> LearnResult:
    """Learn ``task`` from the expert's demonstrations on canonical instances ``demo_ids``, or
    from ``demonstrations`` given whole (recorded episodes, :mod:`twolip.episodes`; then
    ``demo_ids`` is None or their ids).

    ``library`` starts from a given library (``--features``): with ``settings.repair`` it is
    repaired by the proposer, without it is used as is. ``proposer`` overrides the one named in
    ``settings`` (the LLM proposer needs a configured client, so callers build it).
    """
    say = progress or log.info
    t0 = time.perf_counter()
    game = get_game(task)
    if demonstrations is not None:
        given = [d.instance_id for d in demonstrations]
        if demo_ids is not None and list(demo_ids) != given:
            raise InvalidSettingsError(
                f"demo_ids {list(demo_ids)} are not the ids of the demonstrations given ({given})"
            )
        demo_ids = given
    elif demo_ids is None:
        raise InvalidSettingsError("expected demo_ids (canonical instances) or demonstrations")
    settings = for_demonstrations(settings, len(demo_ids))
    if settings.dataset.mirror and not game.mirror_symmetric:
        say(f"{task}: the game declares no left-right mirror; learning without mirror images")
        settings = replace(settings, dataset=replace(settings.dataset, mirror=False))
    if settings.dataset.symmetries and len(game.symmetry_group) == 1:
        settings = replace(settings, dataset=replace(settings.dataset, symmetries=False))
    demos = (
        list(demonstrations)
        if demonstrations is not None
        else collect_demonstrations(game, demo_ids)
    )
    learner = settings.learner
    data = settings.dataset.build(game, demos, seed=learner.seed)
    say(
        f"dataset: {len(data)} examples ({data.num_positive} positive) from {len(data.states)} states"
    )
    if library is not None and not settings.repair:
        got = FeatureSourcing(
            featurize(game, data, library, workers=settings.workers), "given library, no repair"
        )
    else:
        run = SourcingRequest(game, data, settings, library, say)
        got = _induce(run, proposer) if proposer is not None else PROPOSERS[settings.proposer](run)
    induced, source, chosen = got.induced, got.source, got.chosen
    say(f"features: {source}")
    extra_stats = {
        "feature_source": source,
        "repair_rounds": len(induced.rounds) if induced else 0,
        "rounds": [r.to_json() for r in induced.rounds] if induced else [],
        "strategy": chosen,
        "strategies": got.trials,
        "held_out_rounds": got.held_out_rounds,
        "refused": [r.to_json() for r in induced.refusals] if induced else [],
    }
    learner.fit(game, demos, data, got.featurized, progress=say, extra_stats=extra_stats)
    pairs: dict[str, Any] | None = None
    pair_verdicts: list[Verdict] = []
    assert learner.policy_ is not None
    if _pairs_apply(settings, len(demos), learner.policy_.map_particle.num_literals):
        pairs, pair_verdicts = pair_refit.refit_with_pairs(
            game,
            demos,
            data,
            learner,
            got.featurized,
            rounds=pair_refit.PAIR_ROUNDS,
            limit=settings.pair_features_above or 0,
            taken=[r.feature_id for r in induced.refusals] if induced else [],
            folds=settings.cv_folds,
            workers=settings.workers,
            extra_stats=extra_stats,
            progress=say,
        )
    policy = learner.policy_
    assert policy is not None
    if demonstrations is not None:
        policy.episodes = given_episodes(game, demos, demonstrations)
    policy.settings.update(settings.dataset.to_json())
    policy.settings["learning"] = settings.to_json()
    if pairs is not None:
        policy.stats["pairs"] = pairs
    seconds = time.perf_counter() - t0
    policy.stats["learn_seconds"] = round(seconds, 3)
    verdicts = [*induced.verdicts, *pair_verdicts] if induced else pair_verdicts
    return LearnResult(policy, demos, induced, seconds, verdicts)


def given_episodes(
    game: Game, demos: Sequence[Demonstration], given: Sequence[Demonstration]
) -> dict[str, Any]:
    """What a model learned from given demonstrations records of them (see
    :attr:`LearnedPolicy.episodes`): the episodes themselves, and the file they came from."""
    from twolip.episodes import EpisodeSet, episode_record

    source = given if isinstance(given, EpisodeSet) else None
    return {
        "source": Path(source.source).name if source is not None else None,
        "sha256": source.sha256 or None if source is not None else None,
        "episodes": [episode_record(game, d) for d in demos],
    }


def _pairs_apply(settings: LearnSettings, num_demos: int, rule_literals: int) -> bool:
    """Whether the pair refit runs (:attr:`LearnSettings.pair_features_above`)."""
    above = settings.pair_features_above
    return (
        above is not None
        and settings.proposer in ("guided", "dsl")
        and settings.repair  # not for a library reused as it is (the transfer experiment)
        and num_demos > settings.few_shot_max_demos
        and rule_literals > above
    )


@dataclass
class FeatureSourcing:
    """What level 1 hands the learner: the featurized library and how it was made."""

    featurized: Featurized
    source: str
    """One line for the model's stats, e.g. "oracle DSL, first 2000 programs"."""
    induced: InducedLibrary | None = None
    """The repair loop's result and history, when a loop ran."""
    trials: list[dict[str, Any]] = field(default_factory=list)
    chosen: str | None = None
    """The guided strategy kept by held-out validation."""
    held_out_rounds: list[dict[str, Any]] = field(default_factory=list)
    """A single proposer's library scored held out after each round (the LLM's check)."""


@dataclass
class SourcingRequest:
    """What a proposer gets to source the features: the run's game, dataset and settings, the
    library to start from (None: the proposer's own), and where progress goes."""

    game: Game
    data: ContrastiveDataset
    settings: LearnSettings
    library: FeatureLibrary | None
    say: Callable[[str], None]


Sourcing = Callable[[SourcingRequest], FeatureSourcing]


def _loop_options(settings: LearnSettings) -> dict[str, Any]:
    return {
        "rounds": settings.rounds,
        "max_queries": settings.queries,
        "r_star_threshold": settings.r_star_threshold,
        "top_buckets": settings.top_buckets,
        "workers": settings.workers,
    }


def _repaired(induced: InducedLibrary, name: str) -> str:
    return f"{name}, {len(induced.rounds)} repair rounds ({induced.stopped_because})"


def _induce(run: SourcingRequest, proposer: Proposer) -> FeatureSourcing:
    """The repair loop with a proposer the caller built."""
    options = _loop_options(run.settings)
    induced = induce_library(
        run.game, run.data, proposer, initial=run.library, progress=run.say, **options
    )
    induced, checks = check_rounds(
        induced,
        run.data,
        run.settings.learner,
        folds=run.settings.cv_folds,
        by_states=run.settings.hold_out_states,
        tokens=run.game.tokens,
        progress=run.say,
    )
    return FeatureSourcing(
        induced,
        _repaired(induced, f"{proposer.name} proposer"),
        induced,
        held_out_rounds=[c.to_json() for c in checks],
    )


def _guided(run: SourcingRequest) -> FeatureSourcing:
    """The repair loop once per guided strategy; the library that best predicts held-out
    demonstrations is kept."""
    validated = induce_validated(
        run.game,
        run.data,
        guided_strategies(run.settings),
        run.settings.learner,
        folds=run.settings.cv_folds,
        by_states=run.settings.hold_out_states,
        rollouts=run.settings.held_out_rollouts,
        initial=run.library,
        progress=run.say,
        **_loop_options(run.settings),
    )
    trials = [t.to_json() for t in validated.trials]
    trials += [{"strategy": n, "not_run": validated.skip_reason} for n in validated.skipped]
    induced = validated.induced
    name = f"guided proposer, strategy {validated.chosen}"
    return FeatureSourcing(induced, _repaired(induced, name), induced, trials, validated.chosen)


def _oracle(run: SourcingRequest) -> FeatureSourcing:
    """The grammar's first ``settings.programs`` programs, filtered; no repair loop."""
    from twolip.induction.oracle import oracle_library

    if run.library is not None:
        raise InvalidSettingsError(
            "the oracle DSL enumerates the grammar; it cannot start from a given library "
            "(pass repair=False to use the library as it is)"
        )
    n = run.settings.programs
    programs = oracle_library(run.game, n)
    featurized = featurize(run.game, run.data, programs, workers=run.settings.workers)
    return FeatureSourcing(featurized, f"oracle DSL, first {n} programs")


def _built_by_caller(run: SourcingRequest) -> FeatureSourcing:
    raise InvalidSettingsError(
        f"proposer {run.settings.proposer!r} needs to be built by the caller "
        "(an LLM client is required): pass proposer=..."
    )


PROPOSERS: dict[str, Sourcing] = {"guided": _guided, "llm": _built_by_caller, "dsl": _oracle}
"""How each named proposer gets the learner its features (``learn_policy``'s ``proposer``
argument, when given, runs the repair loop with it instead)."""


def guided_strategies(settings: LearnSettings) -> list[tuple[str, Proposer]]:
    """A fresh guided proposer per strategy named in ``settings`` (as resolved by
    :func:`for_demonstrations`), sharing the run's learner."""
    from twolip.induction.guided import GuidedProposer, ProgramPool

    def initial(name: str) -> int | None:
        given = settings.guided_initial
        return given if given is not None else STRATEGIES[name].initial

    names = settings.guided_strategies
    if names is None:
        raise InvalidSettingsError(
            "guided_strategies is None: which strategies run depends on the number of "
            "demonstrations; pass the settings through for_demonstrations(settings, n) first"
        )
    biggest = max((initial(n) or 0 for n in names), default=0)
    families = tuple(dict.fromkeys(f for n in names for f in STRATEGIES[n].families))
    pool = ProgramPool(max(settings.guided_pool, biggest), families)
    return [
        (
            name,
            GuidedProposer(
                initial_programs=initial(name),
                pool_size=settings.guided_pool,
                allow_anchors=settings.guided_allow_anchors,
                learner=settings.learner,
                pool=pool,
                name=f"guided[{name}]",
                per_round=STRATEGIES[name].per_round,
                screen_particles=STRATEGIES[name].screen_particles,
                families=STRATEGIES[name].families,
            ),
        )
        for name in names
    ]
