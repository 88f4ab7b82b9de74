"""The whole learned-model file checked on load, so a bad field is one message, not a crash later.

A hand-written schema walk: every field a later step relies on (the format and its version, the
task, each feature, each literal's index, each weight, the demonstrations, the settings and stats)
is checked here, and the error names the file and the field (``weights[3]``, ``features[2].source``).
"""

from __future__ import annotations

import math
from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from twolip import safe_io
from twolip.bounds import BOUNDS
from twolip.bounds import check as check_bound
from twolip.errors import ModelFileError, TwolipError
from twolip.games import get_game, task_names
from twolip.policy.learned import FORMAT, FORMAT_VERSION
from twolip.policy.mixture import ACT_MODES, TIE_MODES


def check_model(data: Any, where: str) -> None:
    """Raise :class:`ModelFileError` naming ``where`` and the field for anything malformed."""

    def bad(field: str, expected: str, got: Any) -> ModelFileError:
        shown = f"{got!r}"
        if len(shown) > 60:
            shown = shown[:57] + "..."
        return ModelFileError(f"{where}: field {field}: expected {expected}, got {shown}")

    if not isinstance(data, dict) or data.get("format") != FORMAT:
        raise ModelFileError(f'{where}: not a twolip policy file (expected "format": "{FORMAT}")')
    problem = safe_io.json_problem(data)
    if problem is not None:
        raise ModelFileError(f"{where}: {problem}")
    version = data.get("format_version")
    if not _is_int(version) or version != FORMAT_VERSION:
        raise ModelFileError(
            f"{where}: field format_version: expected {FORMAT_VERSION} (this twolip reads format "
            f"version {FORMAT_VERSION} only), got {version!r}; re-learn the model with this version"
        )
    task = data.get("task")
    known = task_names()
    if task not in known:
        raise bad(
            "task",
            f"a registered task ({', '.join(known)}; a game of your own must be registered, "
            "e.g. by installing its package)",
            task,
        )
    features = data.get("features")
    if not isinstance(features, list) or not features:
        raise bad("features", "a non-empty list of feature objects", features)
    _check_features(features, str(task), bad, where)
    particles = data.get("particles")
    if not isinstance(particles, list) or not particles:
        raise bad("particles", "a non-empty list of rules", particles)
    for k, rule in enumerate(particles):
        _check_rule(rule, f"particles[{k}]", len(features), bad)
    weights = data.get("weights")
    if not isinstance(weights, list) or len(weights) != len(particles):
        raise bad("weights", f"a list of {len(particles)} numbers (one per particle)", weights)
    for k, w in enumerate(weights):
        if not _is_number(w) or not math.isfinite(w) or w < 0:
            raise bad(f"weights[{k}]", "a finite number >= 0", w)
    total = sum(float(w) for w in weights)  # floats: an int sum past 1e308 is not a float
    if not total > 0:
        raise bad("weights", "at least one weight above 0", weights)
    if not math.isfinite(total):  # the policy divides by the sum: inf would zero every weight
        raise bad("weights", "weights whose sum is finite (divide each by the largest)", weights)
    demos = data.get("demonstrations")
    if not isinstance(demos, list):
        raise bad("demonstrations", "a list of canonical instance numbers", demos)
    if "episodes" in data:
        ids = _check_episodes(data["episodes"], str(task), bad, where)
        if demos != ids:
            raise bad("demonstrations", f"the ids of the recorded episodes, {ids}", demos)
    else:
        pool = get_game(str(task)).num_canonical
        for k, i in enumerate(demos):
            if not _is_int(i) or not 0 <= i < pool:
                raise bad(f"demonstrations[{k}]", f"a canonical instance number 0..{pool - 1}", i)
    if len(set(demos)) != len(demos):
        raise bad("demonstrations", "distinct instance numbers", demos)
    if not BOUNDS["seed"].accepts(data.get("seed")):  # evaluation seeds numpy with it
        message = BOUNDS["seed"].message("seed", data.get("seed"))
        raise ModelFileError(f"{where}: field seed: {message}")
    for name in ("settings", "stats"):
        if name in data and not isinstance(data[name], dict):
            raise bad(name, "a JSON object", data[name])
    _check_refused(data.get("stats", {}).get("refused"), bad)
    act = data.get("settings", {}).get("act", ACT_MODES[0])
    if act not in ACT_MODES:
        raise bad("settings.act", f"one of {', '.join(ACT_MODES)}", act)
    if not isinstance(data.get("use_map", False), bool):
        raise bad("use_map", "true or false (act by the MAP particle alone)", data["use_map"])
    ties = data.get("settings", {}).get("ties", TIE_MODES[0])
    if ties not in TIE_MODES:
        raise bad("settings.ties", f"one of {', '.join(TIE_MODES)}", ties)
    check_schema(data, where)


def _check_episodes(value: Any, task: str, bad: Any, where: str) -> list[int]:
    """The recorded episodes a model was learned from, replayed as an episode file is; their
    ids."""
    from twolip.episodes import FORMAT, VERSION, parse_episodes

    if not isinstance(value, dict) or not isinstance(value.get("episodes"), list):
        raise bad("episodes", "an object with the recorded 'episodes' (a list)", value)
    for key in ("source", "sha256"):
        if value.get(key) is not None and not isinstance(value[key], str):
            raise bad(f"episodes.{key}", "a string or null", value[key])
    document = {"format": FORMAT, "version": VERSION, "task": task, "episodes": value["episodes"]}
    try:
        return parse_episodes(document, f"{where}: field episodes", warn_unfinished=False).ids
    except TwolipError as exc:
        raise ModelFileError(str(exc)) from None


def _check_features(features: list[Any], task: str, bad: Any, where: str) -> None:
    """Each feature's prior, and its source as the engine will read it (the kind inferred as the
    library infers it): a DSL program of the task, or Python the static check lets run (a
    refused one would only read False on every state; ``twolip learn`` never keeps one)."""
    from twolip.features.dsl.parser import parse_program
    from twolip.features.library import inferred_kind
    from twolip.features.source_check import check_source

    game = get_game(task)
    tokens = game.tokens
    for k, item in enumerate(features):
        if not isinstance(item, dict):
            raise bad(f"features[{k}]", "an object with 'id', 'name' and 'source'", item)
        prior = item.get("log_prior")
        if prior is not None and (not _is_number(prior) or math.isnan(prior) or prior > 0):
            raise bad(f"features[{k}].log_prior", "a number <= 0 (a log probability)", prior)
        source = item.get("source")
        if not isinstance(source, str) or not source.strip():
            continue  # the library's loader names it
        kind = item.get("kind")
        if kind is None:
            kind = inferred_kind(source)
        if kind == "dsl":
            try:
                parse_program(source, tokens, game.symmetry_group)
            except TwolipError as exc:
                raise ModelFileError(
                    f"{where}: field features[{k}].source: expected a DSL program of {task}: {exc}"
                ) from None
        elif kind == "source":
            check = check_source(source)
            if not check.ok:
                raise ModelFileError(
                    f"{where}: field features[{k}].source: expected a feature the sandbox may "
                    f"run, but feature {item.get('id')!r:.60} is refused: {check.reason}; fix its "
                    "source or re-learn the model (twolip learn never keeps such a feature)"
                )


REFUSAL_FIELDS = ("stage", "feature_id", "name", "kind", "reason")
"""What ``twolip show`` and the report print of each refused proposal (``stats.refused``)."""


def _check_refused(refused: Any, bad: Any) -> None:
    """``stats.refused``, the only statistic read back from a file: absent, or a list of
    objects whose printed fields are strings."""
    if refused is None:
        return
    if not isinstance(refused, list):
        raise bad("stats.refused", "a list of refused-proposal objects", refused)
    for k, item in enumerate(refused):
        if not isinstance(item, dict):
            raise bad(f"stats.refused[{k}]", f"an object with {', '.join(REFUSAL_FIELDS)}", item)
        for key in REFUSAL_FIELDS:
            if key in item and not isinstance(item[key], str):
                raise bad(f"stats.refused[{k}].{key}", "a string", item[key])


def _check_rule(rule: Any, field: str, n_features: int, bad: Any) -> None:
    if not isinstance(rule, list):
        raise bad(field, "a list of clauses [[[index, true|false], ...], ...]", rule)
    for ci, clause in enumerate(rule):
        if not isinstance(clause, list):
            raise bad(f"{field}[{ci}]", "a list of [index, true|false] pairs", clause)
        for li, lit in enumerate(clause):
            at = f"{field}[{ci}][{li}]"
            if not (isinstance(lit, list) and len(lit) == 2 and isinstance(lit[1], bool)):
                raise bad(at, "a pair [feature index, true|false]", lit)
            if not _is_int(lit[0]) or not 0 <= lit[0] < n_features:
                raise bad(f"{at}[0]", f"a feature index 0..{n_features - 1}", lit[0])


def _is_int(value: Any) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def _is_number(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)


# ---------------------------------------------------------------------- the whole file's schema
class _Strict(BaseModel):
    """JSON as written: no coercion ("5" is not 5, true is not 1), no field beyond these."""

    model_config = ConfigDict(strict=True, extra="forbid")


class _Open(BaseModel):
    """Records of a learning run's history (rounds, strategy trials): typed where read back,
    open to the fields of the version that wrote them."""

    model_config = ConfigDict(strict=True, extra="allow")


Count = Annotated[int, Field(ge=0)]
Share = Annotated[float, Field(ge=0.0, le=1.0)]
Seconds = Annotated[float, Field(ge=0.0)]


class _DatasetRecord(_Strict):
    negatives: str
    num_negatives: int | None = None
    weights: str
    equivalent: str | None = None
    reordered: str | None = None


RETIRED_LEARNING = frozenset({"pair_rounds"})
"""Learning settings older models record that are no longer settings (the pair refit's round
limit is :data:`twolip.induction.pairs.PAIR_ROUNDS`): read and ignored."""


class _Settings(_Strict):
    """``settings``: the learner's fields (:meth:`PolicyLearner.settings`), the dataset's
    (:class:`DatasetSettings`), the dataset built and the learning settings; every value is
    checked by the checks those classes run themselves, so a file accepts what a run accepts."""

    num_particles: int | None = None
    eps_fn: float | None = None
    eps_fp: float | None = None
    alpha: float | None = None
    feature_prior_weight: float | None = None
    likelihood: str | None = None
    beta: float | None = None
    act: str | None = None
    ties: str | None = None
    require_consistent: bool | None = None
    tree_seeds: list[int] | None = None
    prefix_sizes: list[int] | None = None
    prefix_step: int | None = None
    max_depth: int | None = None
    cut_depth: int | None = None
    simplify: int | None = None
    compress: int | None = None
    token_trees: bool | None = None
    compress_split: int | None = None
    compress_tolerance: float | None = None
    backoff: float | None = None
    balance: str | None = None
    tree_learner: str | None = None
    seed: int | None = None
    dataset: _DatasetRecord | None = None
    negatives: str | None = None
    num_negatives: int | None = None
    weights: str | None = None
    equivalent: str | None = None
    mirror: bool | None = None
    symmetries: bool | None = None
    reordered: str | None = None
    learning: dict[str, Any] | None = None

    @model_validator(mode="after")
    def _as_a_run_accepts(self) -> _Settings:
        from dataclasses import fields, replace

        from twolip.data import DatasetSettings
        from twolip.learner import PolicyLearner
        from twolip.pipeline import LearnSettings

        given = self.model_dump(exclude_none=True)
        learner_names = {f.name for f in fields(PolicyLearner) if f.init}
        learner = {k: v for k, v in given.items() if k in learner_names}
        for name in ("tree_seeds", "prefix_sizes"):
            if name in learner:
                learner[name] = tuple(learner[name])
        PolicyLearner(**learner).check_settings()
        dataset_names = {f.name for f in fields(DatasetSettings)}
        dataset = DatasetSettings(**{k: v for k, v in given.items() if k in dataset_names})
        dataset.check()
        if self.learning is not None:
            learn_names = {f.name for f in fields(LearnSettings) if f.init}
            unknown = sorted(set(self.learning) - learn_names - RETIRED_LEARNING)
            if unknown:
                raise ValueError(f"unknown learning setting(s) {', '.join(unknown)}")
            learning = {
                k: v
                for k, v in self.learning.items()
                if v is not None and k not in RETIRED_LEARNING
            }
            if "guided_strategies" in learning:
                learning["guided_strategies"] = tuple(learning["guided_strategies"])
            replace(LearnSettings(), **learning)  # its own checks, as a run's
        return self


class _Round(_Open):
    """One repair round (:class:`twolip.induction.loop.RoundRecord`)."""

    round: Count
    proposed: list[str]
    accepted: list[str]
    rejected: dict[str, str]
    r_star_before: Share | None
    r_star_after: Share | None
    mixed_before: Count
    mixed_after: Count
    pairs_before: Count
    pairs_after: Count
    library_size: Count
    note: str = ""


class _Trial(_Open):
    """One guided strategy tried (:class:`twolip.induction.portfolio.StrategyTrial`), or one
    not run (``not_run`` says why)."""

    strategy: str
    features: Count | None = None
    r_star: Share | None = None
    rounds: Count | None = None
    held_out_accuracy: Share | None = None
    held_out_success: Share | None = None
    not_run: str | None = None


class _HeldOutRound(_Open):
    """The library after one round scored held out (:class:`twolip.induction.portfolio.RoundCheck`)."""

    after_round: Count
    features: Count
    held_out_accuracy: Share | None


class _Pairs(_Open):
    """The pair refit (:func:`twolip.induction.pairs.refit_with_pairs`)."""

    offered: Count
    added: Count
    literals_before: Count
    literals_after: Count
    kept: bool
    held_out_before: Share | None = None
    held_out_after: Share | None = None
    rounds: list[dict[str, Any]]


class _Refusal(_Open):
    stage: str | None = None
    feature_id: str | None = None
    name: str | None = None
    kind: str | None = None
    reason: str | None = None


class _Stats(_Strict):
    """``stats``: what the learning run measured (never a wall-clock time: those go to the log
    and sweep records, so one seed and one set of settings give one file)."""

    examples: Count | None = None
    positives: Count | None = None
    states: Count | None = None
    equivalent_dropped: Count | None = None
    reordered_dropped: Count | None = None
    features_offered: Count | None = None
    features_kept: Count | None = None
    r_star: Share | None = None
    mixed_buckets: Count | None = None
    collision_pairs: Count | None = None
    candidates: Count | None = None
    feature_source: str | None = None
    repair_rounds: Count | None = None
    rounds: list[_Round] | None = None
    strategy: str | None = None
    strategies: list[_Trial] | None = None
    held_out_rounds: list[_HeldOutRound] | None = None
    refused: list[_Refusal] | None = None
    pairs: _Pairs | None = None
    learned_by: str | None = None
    llm_usage: dict[str, Count] | None = None
    learn_seconds: Seconds | None = None
    """Written by versions before timings left the file; read, never written."""


class _Feature(_Strict):
    """A library feature (:class:`twolip.features.library.Feature`); its source is parsed or
    statically checked by ``_check_features``."""

    id: str
    name: str | None = None
    kind: Literal["dsl", "source"] | None = None
    source: str
    description: str = ""
    origin: str = "initial"
    log_prior: float | None = None


class _ModelFile(_Strict):
    format: Literal["twolip-policy"]
    format_version: Literal[1]
    task: str
    features: list[_Feature]
    particles: list[list[list[list[Any]]]]
    """Each literal an [index, true|false] pair, its index in the library (``_check_rule``)."""
    weights: list[float]
    demonstrations: list[int]
    seed: int
    settings: _Settings = Field(default_factory=_Settings)
    stats: _Stats = Field(default_factory=_Stats)
    use_map: bool = False
    episodes: dict[str, Any] | None = None
    versions: dict[str, str] | None = None

    @model_validator(mode="after")
    def _seed_in_bounds(self) -> _ModelFile:
        check_bound("seed", self.seed)
        return self


def check_schema(data: dict[str, Any], where: str) -> None:
    """Every field of a model file against :class:`_ModelFile`: its type, and every setting
    and statistic in the range a run accepts; :class:`ModelFileError` names the first bad one."""
    try:
        _ModelFile.model_validate(data)
    except ValidationError as exc:
        first = exc.errors()[0]
        at = ".".join(str(part) for part in first["loc"]) or "the document"
        message = str(first["msg"]).removeprefix("Value error, ")
        if first["type"] == "value_error":  # a run's own check: its message names the value
            raise ModelFileError(f"{where}: field {at}: {message}") from None
        shown = repr(first.get("input"))
        if len(shown) > 60:
            shown = shown[:57] + "..."
        raise ModelFileError(f"{where}: field {at}: {message} (got {shown})") from None
    except TwolipError as exc:  # a check a run applies, raised as itself
        raise ModelFileError(f"{where}: {exc}") from None
