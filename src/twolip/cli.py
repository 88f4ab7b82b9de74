"""The ``twolip`` command line. Bad arguments and bad files exit with status 2 and one message."""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from twolip.errors import TwolipError

DEFAULT_PROGRAMS = 2000


class CliError(TwolipError):
    """A command-line usage problem found after parsing."""


def _parse_ids(text: str) -> list[int]:
    try:
        ids = [int(part) for part in text.split(",") if part.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected comma-separated instance numbers such as 0,1,2; got {text!r}"
        ) from None
    if not ids:
        raise argparse.ArgumentTypeError("expected at least one instance number")
    return ids


def _parse_strategies(text: str) -> tuple[str, ...]:
    from twolip.induction.guided import check_strategies

    try:
        return check_strategies([part.strip() for part in text.split(",") if part.strip()])
    except ValueError as exc:
        raise argparse.ArgumentTypeError(f"{exc} (comma-separated)") from None


def _positive(text: str) -> int:
    try:
        n = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}") from None
    if n < 1:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {n}")
    return n


class Reporter:
    """Progress messages on stderr unless ``--quiet``."""

    def __init__(self, quiet: bool) -> None:
        self.quiet = quiet

    def __call__(self, msg: str) -> None:
        if not self.quiet:
            print(msg, file=sys.stderr, flush=True)

    def bar(self, total: int, desc: str) -> Any:
        from tqdm import tqdm

        return tqdm(
            total=total,
            desc=desc,
            disable=True if self.quiet else None,
            file=sys.stderr,
            leave=False,
        )


# ---------------------------------------------------------------------- learn
def add_learning_options(p: argparse.ArgumentParser) -> None:
    """Options shared by ``learn`` and ``run``."""
    demo = p.add_mutually_exclusive_group()
    demo.add_argument("--demos", type=_parse_ids, help="training instances, e.g. 0,1,2")
    demo.add_argument("--num-demos", type=_positive, help="draw N of the training instances 0-9")
    p.add_argument(
        "--seed", type=int, default=0, help="seed of the run (demo draw, ties, sampling)"
    )
    p.add_argument(
        "--proposer",
        choices=["guided", "llm", "dsl"],
        help="who writes the features: guided (offline grammar search, the default when no LLM "
        "is configured), llm, or dsl (the oracle grammar's first --programs programs)",
    )
    src = p.add_mutually_exclusive_group()
    src.add_argument("--features", type=Path, help="start from a feature library JSON file")
    src.add_argument("--programs", type=_positive, help="the first N programs of the oracle DSL")
    p.add_argument("--rounds", type=_positive, default=8, help="repair rounds R")
    p.add_argument("--queries", type=_positive, help="repair query budget Q")
    p.add_argument(
        "--strategies",
        type=_parse_strategies,
        help="guided search strategies to run, comma-separated (split, screen-map, "
        "screen-top3; default split,screen-map); the library that best predicts held-out "
        "demonstrations is kept",
    )
    p.add_argument("--particles", type=_positive, default=25, help="posterior particles K")
    p.add_argument(
        "--negatives", choices=["all", "sampled"], default="all", help="negative examples"
    )
    p.add_argument("--num-negatives", type=_positive, default=40, help="K for sampled negatives")
    p.add_argument("--weights", choices=["uniform", "state-balanced"], default="uniform")
    p.add_argument("--workers", type=_positive, default=2, help="sandbox worker processes")
    llm = p.add_argument_group("LLM (any OpenAI-compatible endpoint)")
    llm.add_argument("--base-url", help="endpoint, e.g. http://localhost:8000/v1 (vLLM, Ollama...)")
    llm.add_argument("--model", help="model name (default gpt-4.1 when --proposer llm)")
    llm.add_argument("--api-key-env", default="OPENAI_API_KEY", help="variable holding the key")
    llm.add_argument("--llm-cache", type=Path, help="SQLite response cache (default: user cache)")
    llm.add_argument("--offline", action="store_true", help="answer only from the LLM cache")
    llm.add_argument("--max-requests", type=_positive, help="budget of real LLM requests")
    p.add_argument("--quiet", action="store_true", help="no progress output")


def _llm_configured(args: argparse.Namespace) -> bool:
    return bool(args.base_url or args.model or args.offline)


def _resolve_proposer(args: argparse.Namespace) -> str:
    if args.proposer is not None:
        if args.proposer == "dsl" and args.features is not None:
            raise CliError("--proposer dsl enumerates the grammar; it cannot start from --features")
        return str(args.proposer)
    if args.programs is not None:
        return "dsl"
    if args.features is not None:
        return "none"
    return "llm" if _llm_configured(args) else "guided"


def _demo_ids(args: argparse.Namespace, default_count: int) -> list[int]:
    from twolip.data import choose_demonstrations

    if args.demos is not None:
        bad = [i for i in args.demos if not 0 <= i < 20]
        if bad:
            raise CliError(f"--demos: no canonical instance {bad[0]}; expected numbers 0..19")
        return sorted(set(args.demos))
    return choose_demonstrations(args.num_demos or default_count, args.seed)


@dataclass
class LearningSetup:
    settings: Any
    library: Any
    proposer: Any
    client: Any
    description: str


def _setup_learning(
    args: argparse.Namespace, demo_ids: list[int], out_dir: Path | None
) -> LearningSetup:
    """Settings, starting library and proposer from the command line."""
    from twolip.data import collect_demonstrations
    from twolip.features.library import FeatureLibrary
    from twolip.games import get_game
    from twolip.learner import PolicyLearner
    from twolip.pipeline import LearnSettings

    which = _resolve_proposer(args)
    learner = PolicyLearner(
        num_particles=args.particles,
        negatives=args.negatives,
        num_negatives=args.num_negatives,
        weights=args.weights,
        seed=args.seed,
        workers=args.workers,
    )
    settings = LearnSettings(
        proposer="guided" if which == "none" else which,  # type: ignore[arg-type]
        programs=args.programs or DEFAULT_PROGRAMS,
        rounds=args.rounds,
        queries=args.queries,
        repair=which != "none",
        guided_strategies=args.strategies or LearnSettings.guided_strategies,
        learner=learner,
    )
    library = FeatureLibrary.load(args.features) if args.features is not None else None
    proposer = client = None
    if which == "llm":
        from twolip.induction.llm import LLMClient, LLMConfig
        from twolip.induction.llm_proposer import LLMProposer

        client = LLMClient(
            LLMConfig(
                model=args.model or "gpt-4.1",
                base_url=args.base_url,
                api_key_env=args.api_key_env,
                seed=args.seed,
                cache_path=args.llm_cache,
                offline=args.offline,
                max_requests=args.max_requests,
            )
        )
        demos = collect_demonstrations(get_game(args.task), demo_ids)
        proposer = LLMProposer(
            client,
            demos,
            transcript_dir=None if out_dir is None else out_dir / "llm",
            seed=args.seed,
        )
        description = f"llm ({client.config.model})"
    elif which == "guided":
        description = "guided (offline grammar search; no LLM configured)"
        if args.proposer == "guided":
            description = "guided (offline grammar search)"
    elif which == "dsl":
        description = f"dsl (oracle grammar, first {settings.programs} programs)"
    else:
        description = f"the library in {args.features}, without repair"
    return LearningSetup(settings, library, proposer, client, description)


def cmd_learn(args: argparse.Namespace) -> int:
    from twolip.pipeline import learn_policy

    say = Reporter(args.quiet)
    demo_ids = _demo_ids(args, 3)
    out = args.out or Path("runs") / f"{args.task}-policy.json"
    setup = _setup_learning(args, demo_ids, out.parent / (out.stem + "-llm"))
    say(f"{args.task}: demonstrations {demo_ids}; proposer: {setup.description}")
    try:
        result = learn_policy(
            args.task,
            demo_ids,
            setup.settings,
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
    policy.save(out)
    print(f"proposer: {setup.description}")
    print(f"learned rule: {policy}")
    print(f"saved {out} ({len(policy.library)} features, {policy.stats['learn_seconds']} s)")
    return 0


def cmd_run(args: argparse.Namespace) -> int:
    from twolip.experiments.main_job import default_out_dir, format_table, run_main_job

    say = Reporter(args.quiet)
    demo_ids = _demo_ids(args, 3)
    out_dir = args.out or default_out_dir(args.task)
    setup = _setup_learning(args, demo_ids, out_dir)
    say(f"{args.task}: demonstrations {demo_ids}; proposer: {setup.description}")
    client = setup.client
    try:
        result = run_main_job(
            args.task,
            demo_ids,
            setup.settings,
            seed=args.seed,
            out_dir=out_dir,
            generated=args.generated,
            gen_seed=args.gen_seed,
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
    print(
        f"{args.task}: learned from demonstrations {demo_ids} with the {setup.description} proposer"
    )
    print(f"features: {len(policy.library)}; learning took {policy.stats['learn_seconds']} s")
    print()
    print(policy.explain(top=3))
    print()
    print(format_table(result.table()))
    print()
    print(f"report: {result.report_path}")
    print(f"model:  {result.policy_path}")
    return 0


def cmd_features_export(args: argparse.Namespace) -> int:
    from twolip.policy.learned import LearnedPolicy

    policy = LearnedPolicy.load(args.model)
    policy.library.save(args.output)
    print(f"wrote {len(policy.library)} features of {args.model} to {args.output}")
    return 0


# ---------------------------------------------------------------------- evaluate
def _instances(args: argparse.Namespace, task: str) -> tuple[str, list[int], list[Any]]:
    from twolip.data import TEST_SPLIT, TRAIN_POOL
    from twolip.games import get_game, load_instances

    game = get_game(task)
    if args.instances is not None:
        inst = load_instances(args.instances)
        if inst.task != task:
            raise CliError(
                f"{args.instances} holds {inst.task} instances but the model is for {task}"
            )
        return str(args.instances), inst.ids, inst.codes
    if args.generated is not None:
        rng = np.random.default_rng(args.gen_seed)
        generated = game.generate_codes(args.generated, rng)
        return (
            f"generated(n={args.generated}, seed={args.gen_seed})",
            list(range(args.generated)),
            generated,
        )
    canonical = game.canonical_codes()
    ids = list(TEST_SPLIT if args.split == "test" else TRAIN_POOL)
    return args.split, ids, [canonical[i] for i in ids]


def cmd_evaluate(args: argparse.Namespace) -> int:
    from twolip.evaluation import evaluate
    from twolip.games import get_game
    from twolip.policy.learned import LearnedPolicy

    say = Reporter(args.quiet or args.json)
    policy = LearnedPolicy.load(args.model).with_map(args.map)
    game = get_game(policy.task)
    split, ids, codes = _instances(args, policy.task)
    try:
        with say.bar(len(ids), f"evaluating on {split}") as bar:
            report = evaluate(
                game,
                policy.act,
                codes,
                ids,
                split=split,
                horizon=args.horizon,
                seed=policy.seed,
                progress=bar.update,
            )
    finally:
        policy.close()
    if args.json:
        print(json.dumps(report.to_json()))
    else:
        for e in report.episodes:
            status = "success" if e.success else "failure"
            extra = f" ({e.error})" if e.error else ""
            print(f"instance {e.instance:>3}: {status:<7} in {e.steps:>3} steps{extra}")
        print(f"{policy.task} on {split}: {report.success}/{report.total} = {report.rate:.2f}")
    return 0


# ---------------------------------------------------------------------- show
def cmd_show(args: argparse.Namespace) -> int:
    from twolip.policy.learned import LearnedPolicy

    policy = LearnedPolicy.load(args.model)
    print(policy.explain(top=args.top))
    origins: dict[str, int] = {}
    for f in policy.library:
        origins[f.origin] = origins.get(f.origin, 0) + 1
    summary = ", ".join(f"{n} {o}" for o, n in origins.items())
    print(f"library: {len(policy.library)} features ({summary})")
    for f in policy.library:
        print(f"  {f.id:<8} {f.origin:<12} {f.kind:<6} {f.name}")
    stats = dict(policy.stats)
    refused = stats.pop("refused", None) or []
    if stats:
        print("stats: " + ", ".join(f"{k}={v}" for k, v in stats.items()))
    if refused:
        print(f"refused proposals: {len(refused)}")
        for r in refused:
            print(
                f"  {r.get('stage', '?'):<14} {r.get('feature_id', '?'):<8} "
                f"{r.get('kind', '?'):<14} {r.get('name', '?')}: {r.get('reason', '')}"
            )
    return 0


# ---------------------------------------------------------------------- features check
def cmd_features_check(args: argparse.Namespace) -> int:
    from twolip.data import build_dataset, collect_demonstrations
    from twolip.features.library import FeatureLibrary
    from twolip.games import get_game
    from twolip.learner import featurize_and_filter

    game = get_game(args.task)
    library = FeatureLibrary.load(args.file)
    demos = collect_demonstrations(game, args.demos)
    data = build_dataset(game, demos)
    result = featurize_and_filter(game, data, library, workers=args.workers)
    for v in result.verdicts:
        print(v)
    c = result.collisions
    print(
        f"kept {len(result.library)} of {len(library)}; mixed buckets {c.n_mixed}; "
        f"pairs {c.n_pairs}; R* = {c.r_star:.6f} on {c.n_examples} examples"
    )
    return 0


# ---------------------------------------------------------------------- experiments
def _sweep(args: argparse.Namespace, units: list[Any], say: Reporter) -> list[dict[str, Any]]:
    from twolip.experiments.sweep import ResultStore, run_sweep

    store = ResultStore(args.out / "results.sqlite")
    done = store.done()
    todo = [u for u in units if u.key not in done]
    say(f"{len(units)} units, {len(units) - len(todo)} already finished, {len(todo)} to run")
    with say.bar(len(todo), "units") as bar:

        def on_result(unit: Any, record: dict[str, Any]) -> None:
            bar.update(1)
            if record.get("status") != "ok":
                say(f"unit {unit.key} failed: {record.get('error')}")

        run_sweep(todo, store, jobs=args.jobs, on_result=on_result)
    return [r for r in store.records() if r.get("status") is not None]


def _llm_options(args: argparse.Namespace) -> dict[str, Any]:
    """Unit options naming the LLM (the key stays in the environment)."""
    if not (args.base_url or args.model or args.offline):
        return {}
    opts: dict[str, Any] = {
        "llm_model": args.model or "gpt-4.1",
        "llm_api_key_env": args.api_key_env,
    }
    if args.base_url:
        opts["llm_base_url"] = args.base_url
    if args.llm_cache:
        opts["llm_cache"] = str(args.llm_cache.resolve())
    if args.offline:
        opts["llm_offline"] = True
    return opts


def _skip_llm_methods(methods: list[str], llm: dict[str, Any], say: Reporter) -> list[str]:
    from twolip.experiments.units import LLM_METHODS

    wanted = [m for m in methods if m in LLM_METHODS]
    if wanted and not llm:
        say(f"skipping {', '.join(wanted)}: no LLM is configured (give --model and/or --base-url)")
        return [m for m in methods if m not in LLM_METHODS]
    return methods


def cmd_curves(args: argparse.Namespace) -> int:
    from twolip.experiments import outputs
    from twolip.experiments.sweep import grid_units
    from twolip.experiments.units import LLM_METHODS

    say = Reporter(args.quiet)
    llm = _llm_options(args)
    methods = _skip_llm_methods(args.methods, llm, say)
    units = grid_units(
        args.tasks,
        [m for m in methods if m not in LLM_METHODS],
        args.demos,
        args.seeds,
        generated=args.generated,
    )
    units += grid_units(
        args.tasks,
        [m for m in methods if m in LLM_METHODS],
        args.demos,
        args.seeds,
        generated=args.generated,
        options=llm,
    )
    keys = {u.key for u in units}
    t0 = time.perf_counter()
    records = [r for r in _sweep(args, units, say) if _unit_key(r) in keys]
    rows = outputs.summarize(records)
    outputs.write_summary_csv(rows, args.out / "summary.csv")
    (args.out / "results.md").write_text(
        "## Held-out success (canonical test instances 10-19)\n\n"
        + outputs.markdown_table(rows, "test")
        + "\n\n## Generated instances\n\n"
        + outputs.markdown_table(rows, "generated")
        + "\n\n## Training instances\n\n"
        + outputs.markdown_table(rows, "train")
        + "\n"
    )
    outputs.plot_curves(
        rows, args.out / "fig3_test_success.png", "test", "Held-out success (Figure 3)"
    )
    outputs.plot_curves(
        rows, args.out / "figA2_train_success.png", "train", "Training success (Figure A.2)"
    )
    outputs.plot_features(rows, args.out / "fig2_features.png")
    print(outputs.markdown_table(rows, "test"))
    print(
        f"\n{len(records)} records in {args.out}; this call took {time.perf_counter() - t0:.0f} s"
    )
    return 0


def _unit_key(record: dict[str, Any]) -> str:
    from twolip.experiments.units import Unit

    fields = ("task", "method", "num_demos", "seed", "generated", "gen_seed", "horizon", "options")
    return Unit.from_json({k: record[k] for k in fields}).key


def cmd_ablate(args: argparse.Namespace) -> int:
    from twolip.experiments import outputs
    from twolip.experiments.units import Unit

    say = Reporter(args.quiet)
    units = [
        Unit(task, "twolip-guided", n, s, generated=args.generated, options=(("use_map", m),))
        for task in args.tasks
        for n in args.demos
        for s in range(args.seeds)
        for m in (False, True)
    ]
    units += [
        Unit(
            args.repair_task,
            "twolip-guided",
            10,
            s,
            generated=args.generated,
            options=(("rounds", r),),
        )
        for r in range(args.max_rounds + 1)
        for s in range(args.seeds)
    ]
    keys = {u.key for u in units}
    records = [r for r in _sweep(args, units, say) if _unit_key(r) in keys]
    mixture = [r for r in records if "use_map" in (r.get("options") or {})]
    rows = outputs.summarize(mixture)
    outputs.plot_curves(
        rows, args.out / "fig4b_map_vs_mixture.png", "test", "MAP vs mixture (Figure 4b)"
    )
    rounds = [r for r in records if "rounds" in (r.get("options") or {})]
    outputs.plot_rounds(rounds, args.out / "figA3_repair_rounds.png")
    table = outputs.markdown_table(rows, "test")
    (args.out / "ablation.md").write_text(table + "\n")
    print(table)
    return 0


def cmd_transfer(args: argparse.Namespace) -> int:
    from twolip.experiments import outputs
    from twolip.experiments.units import Unit

    say = Reporter(args.quiet)
    units = [
        Unit(
            "ReachTheCorner",
            m,
            args.num_demos,
            s,
            generated=args.generated,
            options=(("source", "ReachForTheStar"),) if m == "twolip-transfer" else (),
        )
        for m in ("twolip-transfer", "twolip-guided")
        for s in range(args.seeds)
    ]
    keys = {u.key for u in units}
    records = [r for r in _sweep(args, units, say) if _unit_key(r) in keys]
    rows = outputs.summarize(records, method_key="method")
    groups: dict[str, dict[str, tuple[float, float]]] = {}
    for split in ("train", "test", "generated"):
        groups[split] = {r["method"]: (r[f"{split}_mean"], r[f"{split}_se"]) for r in rows}
    outputs.plot_bars(
        groups,
        args.out / "fig4a_transfer.png",
        "success",
        f"ReachTheCorner, {args.num_demos} demos (Figure 4a)",
    )
    table = outputs.markdown_table(rows, "test")
    (args.out / "transfer.md").write_text(table + "\n")
    print(table)
    return 0


def cmd_unit(args: argparse.Namespace) -> int:
    from twolip.experiments.units import Unit, run_unit

    try:
        unit = Unit.from_json(json.loads(args.unit))
    except (json.JSONDecodeError, TypeError) as exc:
        raise CliError(
            f"expected a unit as JSON (see `twolip curves --list-units`), got: {exc}"
        ) from None
    print(json.dumps(run_unit(unit), default=str))
    return 0


def add_sweep_options(p: argparse.ArgumentParser, demos: str = "1,2,3,4,5,10") -> None:
    from twolip.games import PAPER_TASKS

    p.add_argument(
        "--tasks", nargs="+", default=list(PAPER_TASKS), choices=(*PAPER_TASKS, "ReachTheCorner")
    )
    p.add_argument("--demos", type=_parse_ids, default=_parse_ids(demos))
    p.add_argument("--seeds", type=_positive, default=10)
    p.add_argument(
        "--generated", type=int, default=20, help="generated held-out instances per unit"
    )
    p.add_argument("--jobs", type=_positive, default=os.cpu_count() or 1)
    p.add_argument("--out", type=Path, required=True, help="results folder (results.sqlite inside)")
    p.add_argument("--quiet", action="store_true")
    llm = p.add_argument_group("LLM methods (twolip-llm, cap, vlm)")
    llm.add_argument("--base-url", help="OpenAI-compatible endpoint")
    llm.add_argument("--model", help="model name (default gpt-4.1 once an LLM is configured)")
    llm.add_argument("--api-key-env", default="OPENAI_API_KEY")
    llm.add_argument("--llm-cache", type=Path, help="SQLite response cache")
    llm.add_argument("--offline", action="store_true", help="answer only from the LLM cache")


# ---------------------------------------------------------------------- parser
def build_parser() -> argparse.ArgumentParser:
    from twolip.games import TASKS

    parser = argparse.ArgumentParser(
        prog="twolip", description="Few-shot imitation by programmatic feature induction (TwoLIP)."
    )
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("learn", help="learn a policy from expert demonstrations")
    p.add_argument("task", choices=TASKS)
    add_learning_options(p)
    p.add_argument("--out", type=Path, help="where to write the model (JSON)")
    p.set_defaults(func=cmd_learn)

    p = sub.add_parser("run", help="the main job: learn, evaluate, print the rule, write a report")
    p.add_argument("task", nargs="?", default="StopTheFall", choices=TASKS)
    add_learning_options(p)
    p.add_argument("--generated", type=int, default=100, help="generated held-out instances")
    p.add_argument("--gen-seed", type=int, default=2026)
    p.add_argument("--out", type=Path, help="output folder (default runs/<task>-<time>)")
    p.set_defaults(func=cmd_run)

    p = sub.add_parser("curves", help="success vs demonstrations for several methods (Figure 3)")
    add_sweep_options(p)
    p.add_argument("--methods", nargs="+", default=["twolip-guided", "oracle-dsl", "fcn"])
    p.set_defaults(func=cmd_curves)

    p = sub.add_parser("ablate", help="MAP vs mixture (Figure 4b) and repair rounds (Figure A.3)")
    add_sweep_options(p, demos="1,2,3,5,10")
    p.add_argument("--repair-task", default="ReachForTheStar")
    p.add_argument("--max-rounds", type=int, default=8)
    p.set_defaults(func=cmd_ablate)

    p = sub.add_parser(
        "transfer", help="reuse a ReachForTheStar library on ReachTheCorner (Fig. 4a)"
    )
    add_sweep_options(p, demos="10")
    p.add_argument("--num-demos", type=_positive, default=10)
    p.set_defaults(func=cmd_transfer)

    p = sub.add_parser("unit", help="run one sweep unit given as JSON (for other executors)")
    p.add_argument("unit")
    p.set_defaults(func=cmd_unit)

    p = sub.add_parser("evaluate", help="roll a learned policy out on instances")
    p.add_argument("model", type=Path)
    where = p.add_mutually_exclusive_group()
    where.add_argument("--split", choices=["test", "train"], default="test")
    where.add_argument("--instances", type=Path, help="an instance file (JSON)")
    where.add_argument("--generated", type=_positive, help="N freshly generated instances")
    p.add_argument("--gen-seed", type=int, default=0)
    p.add_argument("--horizon", type=_positive, default=200)
    p.add_argument("--map", action="store_true", help="act by the MAP particle alone")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--quiet", action="store_true")
    p.set_defaults(func=cmd_evaluate)

    p = sub.add_parser("show", help="print a learned policy: the MAP rule, particles, features")
    p.add_argument("model", type=Path)
    p.add_argument("--top", type=_positive, default=5)
    p.set_defaults(func=cmd_show)

    p = sub.add_parser("features", help="feature library tools")
    fsub = p.add_subparsers(dest="features_command", required=True)
    c = fsub.add_parser("check", help="filter a library on demonstrations and report collisions")
    c.add_argument("file", type=Path)
    c.add_argument("--task", required=True, choices=TASKS)
    c.add_argument("--demos", type=_parse_ids, default=[0, 1, 2])
    c.add_argument("--workers", type=_positive, default=2)
    c.set_defaults(func=cmd_features_check)
    e = fsub.add_parser("export", help="write a learned policy's feature library to a file")
    e.add_argument("model", type=Path)
    e.add_argument("-o", "--output", type=Path, required=True)
    e.set_defaults(func=cmd_features_export)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        code: int = args.func(args)
        return code
    except TwolipError as exc:
        print(f"twolip: error: {exc}", file=sys.stderr)
        return 2
    except ValueError as exc:
        if os.environ.get("TWOLIP_DEBUG"):
            raise
        print(f"twolip: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("twolip: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
