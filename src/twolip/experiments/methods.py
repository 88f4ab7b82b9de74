"""The methods of the experiment sweeps, and running one unit with its method.

Running a unit (:class:`twolip.experiments.unit.Unit`) is a pure function of its settings that
returns one JSON-able result record. Any executor can run units (the local process pool of
:mod:`twolip.experiments.sweep`, or another machine via ``twolip unit '<json>'``), and the
results are the same. Methods are :data:`METHODS`, or plug-ins found by entry point.
"""

from __future__ import annotations

import importlib.metadata
import time
import traceback
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

from twolip.data import choose_demonstrations
from twolip.errors import ENVIRONMENT_ERRORS, InvalidSettingsError
from twolip.evaluation import AbstainsFn, ActFn, FailureProbe, evaluate
from twolip.experiments.method_options import (
    LLM_OPTIONS,
    OPTION_CHECKS,
    check_budget,
)
from twolip.experiments.unit import Unit, canonical_method, settings_version
from twolip.games import get_game
from twolip.settings_checks import check_flag
from twolip.splits import evaluation_splits

if TYPE_CHECKING:
    from twolip.pipeline import LearnSettings


@dataclass
class MethodOutput:
    """What a method hands back: a way to act, and what it learned from."""

    act: ActFn
    abstains: AbstainsFn | None = None
    """For rule policies: whether the policy admits no cell in a state (recorded per split)."""
    features: int | None = None
    repair_rounds: int | None = None
    learn_seconds: float = 0.0
    usage: dict[str, Any] | Callable[[], dict[str, Any]] | None = None
    """The LLM's bill; a callable is read after the evaluation (for requests made while acting)."""
    extra: dict[str, Any] = field(default_factory=dict)
    close: Callable[[], None] = lambda: None
    failures: FailureProbe | None = None
    """Counts the method's failed feature evaluations while acting (see ``evaluate``)."""


def _settings(unit: Unit, **changes: Any) -> LearnSettings:
    """A unit's learning settings: its seed, one sandbox worker (units run in parallel)."""
    from twolip.learner import PolicyLearner
    from twolip.pipeline import LearnSettings

    return LearnSettings(workers=1, learner=PolicyLearner(seed=unit.seed), **changes)


def _twolip(unit: Unit, demo_ids: list[int]) -> MethodOutput:
    from twolip.pipeline import learn_policy

    method, _, budget = unit.method.partition(":")
    if method == "dsl":
        settings = _settings(unit, proposer="dsl", programs=int(budget or 2000))
    else:
        settings = _settings(unit, proposer="guided", rounds=unit.option("rounds", 8))
    result = learn_policy(unit.task, demo_ids, settings)
    # checked, not bool(): the string "false" would otherwise ask for MAP mode
    policy = result.policy.with_map(check_flag("use_map", unit.option("use_map", False)))
    induced = result.induced
    return MethodOutput(
        act=policy.act,
        abstains=policy.abstains,
        features=len(result.policy.library),
        repair_rounds=len(induced.rounds) if induced else 0,
        learn_seconds=result.seconds,
        extra={
            "r_star": result.policy.stats["r_star"],
            "mixed_buckets": result.policy.stats["mixed_buckets"],
            "collision_pairs": result.policy.stats["collision_pairs"],
            "rule": str(result.policy),
            "strategy": result.policy.stats.get("strategy"),
        },
        close=policy.close,
        failures=policy.feature_failures,
    )


def _lpp(unit: Unit, demo_ids: list[int]) -> MethodOutput:
    """LPP's own learning and acting choices on the oracle DSL (:mod:`twolip.baselines.lpp`);
    ``lpp:N`` sets the program budget (default: the LPP anchor's for the task)."""
    from twolip.baselines.lpp import lpp_programs, lpp_settings
    from twolip.pipeline import learn_policy

    budget = unit.method.partition(":")[2]
    programs = int(budget) if budget else lpp_programs(unit.task)
    result = learn_policy(unit.task, demo_ids, lpp_settings(unit.seed, programs, workers=1))
    policy = result.policy
    return MethodOutput(
        act=policy.act,
        abstains=policy.abstains,
        features=len(policy.library),
        learn_seconds=result.seconds,
        extra={"rule": str(policy), "programs": programs},
        close=policy.close,
        failures=policy.feature_failures,
    )


def _llm_client(unit: Unit) -> Any:
    """The unit's LLM client: model, endpoint and cache come from the unit's options, the key
    from the environment (never stored in a record)."""
    from pathlib import Path

    from twolip.llm.client import LLMClient
    from twolip.llm.config import DEFAULT_MODEL, LLMConfig

    cache = unit.option("llm_cache", None)
    given = {
        field: unit.option(option, None)
        for option, field in (
            ("llm_timeout_s", "timeout_s"),
            ("llm_total_timeout_s", "total_timeout_s"),
            ("llm_retries", "max_retries"),
        )
    }
    return LLMClient(
        LLMConfig(
            **{k: v for k, v in given.items() if v is not None},
            model=str(unit.option("llm_model", DEFAULT_MODEL)),
            base_url=unit.option("llm_base_url", None),
            api_key_env=str(unit.option("llm_api_key_env", "OPENAI_API_KEY")),
            seed=unit.seed,
            cache_path=Path(cache) if cache else None,
            offline=bool(unit.option("llm_offline", False)),
            max_concurrent=unit.option("llm_max_concurrent", None),
        )
    )


def _twolip_llm(unit: Unit, demo_ids: list[int]) -> MethodOutput:
    from twolip.data import collect_demonstrations
    from twolip.induction.llm_proposer import LLMProposer
    from twolip.pipeline import learn_policy

    client = _llm_client(unit)
    try:
        demos = collect_demonstrations(get_game(unit.task), demo_ids)
        settings = _settings(unit, proposer="llm", rounds=unit.option("rounds", 8))
        result = learn_policy(
            unit.task, demo_ids, settings, proposer=LLMProposer(client, demos, seed=unit.seed)
        )
    finally:
        client.close()
    stopped = result.induced.stopped_by if result.induced else None
    if isinstance(stopped, ENVIRONMENT_ERRORS):  # a later round lost the server: no result
        raise stopped
    policy = result.policy
    return MethodOutput(
        act=policy.act,
        abstains=policy.abstains,
        features=len(policy.library),
        repair_rounds=len(result.induced.rounds) if result.induced else 0,
        learn_seconds=result.seconds,
        usage=client.usage.to_json(),
        extra={"rule": str(policy), "r_star": policy.stats["r_star"]},
        close=policy.close,
        failures=policy.feature_failures,
    )


def _cap(unit: Unit, demo_ids: list[int]) -> MethodOutput:
    from twolip.baselines.cap import CaPPolicy
    from twolip.data import collect_demonstrations
    from twolip.features.workers import SandboxLimits

    client = _llm_client(unit)
    policy: CaPPolicy | None = None

    def close() -> None:
        if policy is not None:
            policy.close()
        client.close()

    try:
        game = get_game(unit.task)
        t0 = time.perf_counter()
        policy = CaPPolicy(
            client,
            game,
            collect_demonstrations(game, demo_ids),
            seed=unit.seed,
            limits=SandboxLimits(wall_seconds_per_feature=0.5),
        )
        policy.fit()
    except BaseException:  # e.g. a lost server: the sandbox worker and client must not leak
        close()
        raise
    return MethodOutput(
        act=policy.act,
        learn_seconds=time.perf_counter() - t0,
        usage=client.usage.to_json(),
        extra={"policy_source": policy.source, "cap": policy.summary()},
        close=close,
    )


def _vlm(unit: Unit, demo_ids: list[int]) -> MethodOutput:
    from twolip.baselines.vlm import VLMPolicy
    from twolip.data import collect_demonstrations

    client = _llm_client(unit)
    try:
        game = get_game(unit.task)
        policy = VLMPolicy(client, game, collect_demonstrations(game, demo_ids), seed=unit.seed)
    except BaseException:
        client.close()
        raise
    # every request is made while acting: the bill is read after the evaluation
    return MethodOutput(act=policy.act, usage=lambda: client.usage.to_json(), close=client.close)


def _transfer(unit: Unit, demo_ids: list[int]) -> MethodOutput:
    """Figure 4a: induce a library on ``source`` (same demos and seed), reuse it without repair."""
    from twolip.pipeline import learn_policy

    source = str(unit.option("source", "ReachForTheStar"))
    library = learn_policy(source, demo_ids, _settings(unit, proposer="guided")).policy.library
    reuse = _settings(unit, proposer="guided", repair=False)
    result = learn_policy(unit.task, demo_ids, reuse, library=library)
    return MethodOutput(
        act=result.policy.act,
        abstains=result.policy.abstains,
        features=len(result.policy.library),
        repair_rounds=0,
        learn_seconds=result.seconds,
        extra={"rule": str(result.policy), "library_from": source, "library_size": len(library)},
        close=result.policy.close,
    )


def _fcn(unit: Unit, demo_ids: list[int]) -> MethodOutput:
    from twolip.baselines.fcn import FCNPolicy, FCNSettings
    from twolip.data import collect_demonstrations

    game = get_game(unit.task)
    t0 = time.perf_counter()
    policy = FCNPolicy(game.tokens, FCNSettings(seed=unit.seed)).fit(
        collect_demonstrations(game, demo_ids)
    )
    # a torch release may change the kernels, and with them the learned weights
    extra = {"torch_version": str(importlib.metadata.version("torch"))}
    return MethodOutput(act=policy.act, learn_seconds=time.perf_counter() - t0, extra=extra)


Runner = Callable[[Unit, list[int]], MethodOutput]


@dataclass(frozen=True)
class Method:
    """A sweep method: how it learns and acts from a unit and its demonstrations."""

    name: str
    run: Runner
    needs_llm: bool = False
    """It asks an LLM (its units carry the LLM options; skipped when none is configured)."""
    options: tuple[str, ...] | None = None
    """The unit options it reads, checked (with :data:`OPTION_CHECKS`) when a unit is parsed;
    None: not declared, any option is taken (plug-ins check their own)."""


METHODS: dict[str, Method] = {
    m.name: m
    for m in (
        # dsl shares the runner: it takes (and ignores) rounds, as stored units have it
        Method("guided", _twolip, options=("rounds", "use_map")),
        Method("dsl", _twolip, options=("rounds", "use_map")),
        Method("lpp", _lpp, options=()),
        Method("fcn", _fcn, options=()),
        Method("transfer", _transfer, options=("source",)),
        Method("llm", _twolip_llm, needs_llm=True, options=("rounds", *LLM_OPTIONS)),
        Method("cap", _cap, needs_llm=True, options=LLM_OPTIONS),
        Method("vlm", _vlm, needs_llm=True, options=LLM_OPTIONS),
    )
}
"""Every method a unit may name; ``dsl:N`` selects a program budget (default 2000), and
``lpp:N`` too (default: the LPP anchor's budget for the task)."""
LLM_METHODS = tuple(name for name, m in METHODS.items() if m.needs_llm)

# ENVIRONMENT_ERRORS (twolip.errors): run_unit raises them instead of recording them, so they
# never stick in a results folder; the sweep stops and a rerun, the problem fixed, runs those units.


def known_method(name: str) -> Method:
    """The method ``name`` (``dsl:N`` is ``dsl``) names, built in or an installed
    plug-in (loaded here, so one that cannot be imported is refused too); an unknown or empty
    name is an :class:`~twolip.errors.InvalidSettingsError` listing the known ones."""
    base = canonical_method(name).partition(":")[0] if isinstance(name, str) else ""
    found = METHODS.get(base)
    if found is None and base:
        try:
            found = plugin_method(base)
        except Exception as exc:  # a broken plug-in package: its import fails in any way
            raise InvalidSettingsError(
                f"the plug-in method {base!r} (entry point group twolip.methods) cannot be "
                f"loaded: {type(exc).__name__}: {exc}; fix or reinstall the package that "
                "declares it"
            ) from None
    if found is None:
        known = ", ".join(sorted({*METHODS, *plugin_names()}))
        raise InvalidSettingsError(f"unknown method {name!r:.80}; expected one of {known}")
    return found


def check_method(name: str, options: dict[str, Any]) -> None:
    """A unit's method budget and, for a built-in method, its options: known names of the right
    type (an unknown key would otherwise become part of the unit's key, silently)."""
    found = known_method(name)
    check_budget(name)
    if found.options is None:
        return
    unknown = sorted(set(options) - set(found.options))
    if unknown:
        raise InvalidSettingsError(
            f"option(s) {', '.join(map(repr, unknown))} unknown to method {name!r}; expected "
            f"{', '.join(found.options) or 'no options'} (drop the others)"
        )
    for key, value in options.items():
        OPTION_CHECKS[key](f"option {key!r}", value)


PLUGIN_GROUP = "twolip.methods"
"""Entry-point group of plug-in methods: a package declaring
``[project.entry-points."twolip.methods"] my-method = "my_pkg.module:runner"`` and installed
where units run (every cluster worker) is found there by name, with no import to arrange; an
entry in :data:`METHODS` alone exists only in the process that added it."""


def plugin_method(name: str) -> Method | None:
    """The method an installed package declares under :data:`PLUGIN_GROUP` as ``name`` (a
    :class:`Method`, or a runner ``(unit, demo_ids) -> MethodOutput``), or None."""
    from importlib.metadata import entry_points

    for ep in entry_points(group=PLUGIN_GROUP, name=name):
        loaded = ep.load()
        method = loaded if isinstance(loaded, Method) else Method(name, loaded)
        METHODS[name] = method
        return method
    return None


def plugin_names() -> list[str]:
    """Names of the installed plug-in methods (not loaded)."""
    from importlib.metadata import entry_points

    return sorted({ep.name for ep in entry_points(group=PLUGIN_GROUP)})


def run_unit(unit: Unit) -> dict[str, Any]:
    """Learn and evaluate one unit; never raises for a method's failure (the record says why),
    only for a problem of the environment (:data:`ENVIRONMENT_ERRORS`), raised without its
    cause chain: a worker's exception reaches the driver pickled, with its causes where Dask
    (tblib) is loaded, and a library's cause (the OpenAI SDK's errors) may not unpickle, which
    breaks the pool. Its message already names the cause."""
    try:
        return _run_unit(unit)
    except ENVIRONMENT_ERRORS as exc:
        problem: Exception = exc
    problem.__cause__ = problem.__context__ = None
    raise problem.with_traceback(None)


def run_unit_in_worker(unit: Unit, games: dict[str, str]) -> dict[str, Any]:
    """:func:`run_unit` in a worker process, after registering there the tasks the driver's
    process registered (``games``: :func:`twolip.games.registry.registered_targets`)."""
    from twolip.games.registry import register_targets

    register_targets(games)
    return run_unit(unit)


def _run_unit(unit: Unit) -> dict[str, Any]:
    record: dict[str, Any] = {
        **unit.to_json(),
        "status": "ok",
        "settings_version": settings_version(),
    }
    method = unit.method.partition(":")[0]
    found = METHODS.get(method) or plugin_method(method)
    if found is None:
        return {**record, "status": "error", "error": f"unknown method {unit.method!r}"}
    game = get_game(unit.task)
    demo_ids = choose_demonstrations(unit.num_demos, unit.seed)
    record["demonstrations"] = demo_ids
    try:
        out = found.run(unit, demo_ids)
    except ENVIRONMENT_ERRORS:
        raise  # not the method's result: recorded, it would stick (see ENVIRONMENT_ERRORS)
    except Exception as exc:  # a unit's failure is a result, never the end of a sweep
        return {
            **record,
            "status": "error",
            "error": f"{type(exc).__name__}: {exc}",
            "traceback": traceback.format_exc(limit=8),
        }
    t0 = time.perf_counter()
    try:
        for split in evaluation_splits(game, unit.generated, unit.gen_seed, unit.scale):
            rep = evaluate(
                game,
                out.act,
                split.codes,
                split.ids,
                split=split.name,
                horizon=unit.horizon,
                seed=unit.seed,
                abstains=out.abstains,
                failures=out.failures,
            )
            record[f"{split.name}_success"] = rep.success
            record[f"{split.name}_feature_failures"] = sum(e.feature_failures for e in rep.episodes)
            record[f"{split.name}_total"] = rep.total
            record[f"{split.name}_rate"] = rep.rate
            if out.abstains is not None:
                record[f"{split.name}_abstain_rate"] = round(rep.abstain_rate, 4)
    finally:
        out.close()
    record.update(
        features=out.features,
        repair_rounds=out.repair_rounds,
        learn_seconds=round(out.learn_seconds, 3),
        eval_seconds=round(time.perf_counter() - t0, 3),
        llm_usage=out.usage() if callable(out.usage) else out.usage,
        **out.extra,
    )
    return record
