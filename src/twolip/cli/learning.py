"""``twolip learn`` and ``twolip run``: learning options, the proposer they choose, the run."""

from __future__ import annotations

import argparse
import hashlib
import json
import os
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal

from twolip import safe_io
from twolip.bounds import argparse_type
from twolip.cli.common import (
    Reporter,
    add_llm_options,
    check_strategies,
    literal_limit,
    llm_configured,
    seed,
    workers,
)
from twolip.cli.lists import add_ids_option, add_list_option
from twolip.errors import TwolipError, UsageError
from twolip.induction.strategies import DEFAULT_STRATEGIES, MANY_DEMO_STRATEGIES, STRATEGIES
from twolip.llm.config import DEFAULT_MODEL
from twolip.progress import log

if TYPE_CHECKING:
    from twolip.pipeline import ProposerName

DEFAULT_PROGRAMS = 2000


def add_learning_options(p: argparse.ArgumentParser) -> None:
    """Options shared by ``learn`` and ``run``."""
    demo = p.add_mutually_exclusive_group()
    add_ids_option(demo, "--demos", help="training instances, e.g. 0,1,2 or 0 1 2")
    demo.add_argument(
        "--num-demos", type=argparse_type("num_demos"), help="draw N of the training instances 0-9"
    )
    demo.add_argument(
        "--demos-file",
        type=Path,
        metavar="FILE",
        help="learn from the recorded episodes of an episode file (twolip record, or "
        "twolip.episodes.RecordEpisodes) instead of the expert's",
    )
    p.add_argument(
        "--seed", type=seed, default=0, help="seed of the run (demo draw, ties, sampling)"
    )
    p.add_argument(
        "--proposer",
        choices=["guided", "llm", "dsl", "lpp"],
        help="who writes the features: guided (offline grammar search, the default when no LLM "
        "is configured), llm, dsl (the oracle grammar's first --programs programs), or lpp (the "
        "LPP baseline: those programs, by default the LPP anchor's budget, through the original "
        "LPP code's learning and acting choices)",
    )
    src = p.add_mutually_exclusive_group()
    src.add_argument("--features", type=Path, help="start from a feature library JSON file")
    src.add_argument(
        "--programs", type=argparse_type("programs"), help="the first N programs of the oracle DSL"
    )
    p.add_argument("--rounds", type=argparse_type("rounds"), default=8, help="repair rounds R")
    p.add_argument("--queries", type=argparse_type("queries"), help="repair query budget Q")
    add_list_option(
        p,
        "--strategies",
        check=check_strategies,
        metavar="NAME",
        help=f"guided search strategies to run ({', '.join(STRATEGIES)}; default: "
        f"{','.join(DEFAULT_STRATEGIES)} with 1-5 demonstrations, else "
        f"{','.join(MANY_DEMO_STRATEGIES)}); with several, the library that best predicts "
        "held-out demonstrations is kept",
    )
    p.add_argument(
        "--pair-features-above",
        type=literal_limit,
        default=argparse.SUPPRESS,  # LearnSettings' own default when not given
        metavar="N|none",
        help="with more than 5 demonstrations, refit a guided or oracle-DSL MAP rule of more "
        "than N literals with its pair features, keeping the refit when it is shorter and "
        "predicts held-out demonstrations as well (default: 20; none: never)",
    )
    p.add_argument(
        "--particles", type=argparse_type("particles"), default=25, help="posterior particles K"
    )
    p.add_argument(
        "--negatives", choices=["all", "sampled"], default="all", help="negative examples"
    )
    p.add_argument(
        "--num-negatives",
        type=argparse_type("num_negatives"),
        default=40,
        help="K for sampled negatives",
    )
    p.add_argument(
        "--weights",
        choices=["uniform", "state-balanced"],
        default="uniform",
        help="example weights: uniform, or state-balanced (in each state the clicks weigh 1 in all, and so do the other cells)",
    )
    p.add_argument(
        "--symmetries",
        choices=["guided", "always", "never"],
        default="guided",
        help="also learn from every demonstration under each symmetry the game declares (the "
        "built-in games: its mirror image): for the guided proposer (guided, the default), "
        "for any proposer but lpp (always), or never",
    )
    p.add_argument("--workers", type=workers, default=2, help="sandbox worker processes (1-64)")
    add_llm_options(p, "LLM (any OpenAI-compatible endpoint)", budget=True)


@dataclass(frozen=True)
class ProposerChoice:
    """Who writes the features, and whether a given library is repaired (``--features`` alone
    reuses it as it is)."""

    name: ProposerName | Literal["lpp"]
    repair: bool = True


def _resolve_proposer(args: argparse.Namespace) -> ProposerChoice:
    if args.proposer is not None:
        if args.proposer in ("dsl", "lpp") and args.features is not None:
            raise UsageError(
                f"--proposer {args.proposer} enumerates the grammar; it cannot start from --features"
            )
        if args.proposer == "lpp":
            _check_lpp_options(args)
        return ProposerChoice(args.proposer)
    if args.programs is not None:
        return ProposerChoice("dsl")
    if args.features is not None:
        return ProposerChoice("guided", repair=False)
    return ProposerChoice("llm" if llm_configured(args) else "guided")


LPP_FIXED = {
    "--negatives": ("negatives", "all"),
    "--weights": ("weights", "uniform"),
    "--strategies": ("strategies", None),
}
"""Options the LPP baseline fixes (its own choices), with the value that leaves them alone."""


PAIR_OPTIONS = (("pair_features_above", "--pair-features-above"),)


def _check_pair_options(args: argparse.Namespace, choice: ProposerChoice) -> None:
    """The pair refit runs for the guided and oracle-DSL proposers repairing their library
    (``LearnSettings.pair_features_above``): refuse its options where they would be ignored."""
    given = [flag for name, flag in PAIR_OPTIONS if name in args]
    if not given or (choice.name in ("guided", "dsl") and choice.repair):
        return
    if choice.name == "lpp":
        raise UsageError(f"--proposer lpp keeps the LPP code's rules as learned; drop {given[0]}")
    what = (
        "a library reused as it is (--features without --proposer)"
        if not choice.repair
        else "the LLM proposer's library"
    )
    options = " and ".join(given)
    raise UsageError(
        f"{options}: {what} is never refit with pair features; drop {options}, or use "
        "--proposer guided or dsl"
    )


def _check_lpp_options(args: argparse.Namespace) -> None:
    """``--proposer lpp`` runs LPP's own choices: refuse an option that would change them."""
    for flag, (name, default) in LPP_FIXED.items():
        if getattr(args, name) != default:
            raise UsageError(
                f"--proposer lpp uses the LPP code's own choices; {flag} cannot change them "
                f"(drop {flag}, or use --proposer dsl for twolip's learner on the same programs)"
            )
    if args.symmetries == "always":
        raise UsageError(
            "--proposer lpp learns from the demonstrations alone, as LPP did; drop --symmetries "
            "always"
        )


@dataclass(frozen=True)
class Demonstrations:
    """What a learning command learns from: canonical instances the expert plays (``ids``), or
    the episodes of a ``--demos-file`` (``given``, whose ids ``ids`` then are)."""

    ids: list[int]
    given: Any = None

    def describe(self) -> str:
        if self.given is None:
            return f"demonstrations {self.ids}"
        return f"{len(self.ids)} episodes of {self.given.source}"


def _demonstrations(args: argparse.Namespace, default_count: int) -> Demonstrations:
    """The demonstrations the options name; an episode file is read and replayed whole here,
    before anything is learned or written."""
    if args.demos_file is not None:
        from twolip.episodes import load_episodes

        episodes = load_episodes(args.demos_file, args.task)
        return Demonstrations(episodes.ids, episodes)
    return Demonstrations(_demo_ids(args, default_count))


def _demo_ids(args: argparse.Namespace, default_count: int) -> list[int]:
    from twolip.data import choose_demonstrations
    from twolip.games import get_game

    if args.demos is not None:
        pool = get_game(args.task).num_canonical
        bad = [i for i in args.demos if not 0 <= i < pool]
        if bad:
            raise UsageError(
                f"--demos: no canonical instance {bad[0]}; expected numbers 0..{pool - 1}"
            )
        held_out = [i for i in args.demos if i >= 10]
        if held_out:
            log.warning(
                "--demos %s: instances 10-19 are the held-out test split; a policy trained on "
                "them is not evaluated fairly on --split test (use 0-9 for training)",
                ",".join(map(str, held_out)),
            )
        return sorted(args.demos)
    return choose_demonstrations(args.num_demos or default_count, args.seed)


@dataclass
class LearningSetup:
    settings: Any
    library: Any
    proposer: Any
    client: Any
    description: str


def _setup_learning(
    args: argparse.Namespace, demos_in: Demonstrations, out_dir: Path | None
) -> LearningSetup:
    """Settings, starting library and proposer from the command line."""
    from twolip.data import DatasetSettings, collect_demonstrations
    from twolip.features.engine import check_programs
    from twolip.features.library import FeatureLibrary
    from twolip.games import get_game
    from twolip.learner import PolicyLearner
    from twolip.pipeline import LearnSettings

    choice = _resolve_proposer(args)
    _check_pair_options(args, choice)
    learner = PolicyLearner(num_particles=args.particles, seed=args.seed)
    dataset = DatasetSettings(
        negatives=args.negatives,
        num_negatives=args.num_negatives,
        weights=args.weights,
        symmetries=args.symmetries == "always",
    )
    if choice.name == "lpp":
        from dataclasses import replace

        from twolip.baselines.lpp import lpp_programs, lpp_settings

        base = lpp_settings(
            args.seed, args.programs or lpp_programs(args.task), workers=args.workers
        )
        base = replace(base, learner=replace(base.learner, num_particles=args.particles))
        return LearningSetup(
            base,
            None,
            None,
            None,
            f"lpp (the LPP baseline: oracle grammar, first {base.programs} programs, "
            "LPP's learning and acting)",
        )
    settings = LearnSettings(
        proposer=choice.name,
        programs=args.programs or DEFAULT_PROGRAMS,
        rounds=args.rounds,
        queries=args.queries,
        repair=choice.repair,
        guided_strategies=args.strategies or None,
        dataset=dataset,
        workers=args.workers,
        learner=learner,
        guided_symmetries=args.symmetries == "guided",
        **{name: getattr(args, name) for name, _ in PAIR_OPTIONS if name in args},
    )
    library = FeatureLibrary.load(args.features) if args.features is not None else None
    if library is not None:
        check_programs(library, get_game(args.task), str(args.features))
    proposer = client = None
    if not choice.repair:
        description = f"the library in {args.features}, without repair"
    elif choice.name == "llm":
        from twolip.induction.llm_proposer import LLMProposer
        from twolip.llm.client import LLMClient
        from twolip.llm.config import LLMConfig

        client = LLMClient(
            LLMConfig(
                model=args.model or DEFAULT_MODEL,
                base_url=args.base_url,
                api_key_env=args.api_key_env,
                seed=args.seed,
                cache_path=args.llm_cache,
                offline=args.offline,
                max_requests=args.max_requests,
                max_concurrent=args.max_concurrent,
                timeout_s=args.llm_timeout,
                total_timeout_s=args.llm_total_timeout,
                max_retries=args.llm_retries,
            )
        )
        demos = demos_in.given or collect_demonstrations(get_game(args.task), demos_in.ids)
        proposer = LLMProposer(
            client,
            demos,
            transcript_dir=None if out_dir is None else out_dir / "llm",
            seed=args.seed,
        )
        description = f"llm ({client.config.model})"
    elif choice.name == "guided":
        description = "guided (offline grammar search; no LLM configured)"
        if args.proposer == "guided":
            description = "guided (offline grammar search)"
    else:
        description = f"dsl (oracle grammar, first {settings.programs} programs)"
    return LearningSetup(settings, library, proposer, client, description)


def cmd_learn(args: argparse.Namespace) -> int:
    from twolip.pipeline import learn_policy

    say = Reporter(args.quiet)
    demos = _demonstrations(args, 3)
    out = args.out or Path("runs") / f"{args.task}-policy.json"
    safe_io.ensure_dir(out.parent, "model")  # an unwritable --out fails now, not after learning
    setup = _setup_learning(args, demos, out.parent / (out.stem + "-llm"))
    learned_by = _learned_by(args, setup, demos)
    try:
        if out.exists() and not args.force:
            _refuse_overwrite(out, args.task, demos.ids, args.seed, setup.settings, learned_by)
        say(f"{args.task}: {demos.describe()}; proposer: {setup.description}")
        result = learn_policy(
            args.task,
            demos.ids,
            setup.settings,
            demonstrations=demos.given,
            library=setup.library,
            proposer=setup.proposer,
            progress=say,
        )
    finally:
        if setup.client is not None:
            setup.client.close()
    policy = result.policy
    if setup.client is not None:
        policy.stats["llm_usage"] = setup.client.usage.to_json()
    policy.stats["learned_by"] = learned_by
    policy.save(out)
    print(f"proposer: {setup.description}")
    print("learned rule:\n" + "\n".join(f"  {line}" for line in policy.rule.splitlines()))
    print(f"saved {out} ({len(policy.library)} features, {policy.stats['learn_seconds']} s)")
    return 0


def _learned_by(args: argparse.Namespace, setup: LearningSetup, demos: Demonstrations) -> str:
    """What wrote the features, beyond the settings: the proposer (with the LLM's model and
    endpoint), the digest of a ``--features`` file and of a ``--demos-file``."""
    parts = []
    if setup.client is not None:
        config = setup.client.config
        parts += [f"llm {config.model}", f"endpoint {config.resolved_base_url()}"]
    if args.features is not None:
        digest = hashlib.sha256(Path(args.features).read_bytes()).hexdigest()[:16]
        parts.append(f"library sha256 {digest}")
    if demos.given is not None:
        parts.append(f"episodes sha256 {demos.given.sha256[:16]}")
    return "; ".join(parts) or "offline (no LLM, no library file)"


def _refuse_overwrite(
    out: Path, task: str, demo_ids: list[int], seed: int, settings: Any, learned_by: str
) -> None:
    """Raise unless ``out`` holds the model these very inputs learn (a rerun, e.g. from the
    LLM cache): a different model is never overwritten silently."""
    from twolip.pipeline import for_demonstrations

    applied = for_demonstrations(settings, len(demo_ids))  # what the model records
    wanted = json.loads(json.dumps(applied.to_json()))
    learner = applied.learner
    try:
        old = safe_io.load(out, UsageError, "model")  # --out may be anything, e.g. a FIFO
        same = (
            old["task"] == task
            and old.get("stats", {}).get("learned_by") == learned_by
            and old["demonstrations"] == demo_ids
            and old["seed"] == seed
            and old["settings"]["learning"] == wanted
            and all(
                old["settings"].get(k) == v
                for part in (learner.settings(), settings.dataset.to_json())
                for k, v in json.loads(json.dumps(part)).items()
            )
        )
    except (TwolipError, KeyError, TypeError, AttributeError):
        same = False
    if not same:
        raise UsageError(
            f"{out} already holds a different model (or another file); expected a new file: "
            "pass --out NEW.json to keep both, or --force to overwrite it"
        )


def _refuse_run_overwrite(out_dir: Path) -> None:
    """Raise if ``out_dir`` already holds a run's model or report: an earlier run (perhaps of
    another task) is never replaced silently."""
    from twolip.experiments.main_job import RUN_FILES

    found = [name for name in RUN_FILES if os.path.exists(out_dir / name)]  # never raises
    if found:
        raise UsageError(
            f"{out_dir} already holds a run ({' and '.join(found)}); expected a new folder: "
            "pass --out NEW to keep both, or --force to overwrite it"
        )


def cmd_run(args: argparse.Namespace) -> int:
    from twolip.experiments.main_job import default_out_dir, format_table, run_main_job

    say = Reporter(args.quiet)
    if args.scale is not None:
        from twolip.games import get_game

        if args.generated <= 0:
            raise UsageError("--scale applies to generated instances; add --generated N (N > 0)")
        get_game(args.task).side_range(args.scale)  # a size the task cannot draw: stop now
    demos = _demonstrations(args, 3)
    out_dir = args.out or default_out_dir(args.task)
    if not args.force:
        _refuse_run_overwrite(out_dir)
    setup = _setup_learning(args, demos, out_dir)
    say(f"{args.task}: {demos.describe()}; proposer: {setup.description}")
    client = setup.client
    try:
        result = run_main_job(
            args.task,
            demos.ids,
            setup.settings,
            seed=args.seed,
            demonstrations=demos.given,
            out_dir=out_dir,
            generated=args.generated,
            gen_seed=args.gen_seed,
            scale=args.scale,
            library=setup.library,
            proposer=setup.proposer,
            usage=(lambda: client.usage.to_json()) if client is not None else None,
            progress=say,
            bar=say.bar,
        )
    finally:
        if client is not None:
            client.close()
    policy = result.learned.policy
    print(f"{args.task}: learned from {demos.describe()} with the {setup.description} proposer")
    print(f"features: {len(policy.library)}; learning took {policy.stats['learn_seconds']} s")
    print()
    print(policy.explain(top=3))
    print()
    print(format_table(result.table()))
    print()
    print(f"report: {result.report_path}")
    print(f"model:  {result.policy_path}")
    return 0
