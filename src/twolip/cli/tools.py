"""Commands on a learned model or a library: evaluate, show, features check/export, unit."""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path
from typing import Any

from twolip import safe_io
from twolip.cli.common import Reporter
from twolip.errors import UnitError, UsageError


def cmd_features_export(args: argparse.Namespace) -> int:
    from twolip.policy.learned import LearnedPolicy

    if os.path.exists(args.out) and not args.force:  # e.g. -o the model itself
        raise UsageError(f"{args.out} exists; pass --force to overwrite it")
    policy = LearnedPolicy.load(args.model)
    policy.library.save(args.out)
    print(f"wrote {len(policy.library)} features of {args.model} to {args.out}")
    return 0


def _instances(args: argparse.Namespace, task: str) -> tuple[str, list[int], list[Any]]:
    from twolip.games import get_game, load_instances
    from twolip.splits import GENERATED_SEED, canonical_split, generated_split

    game = get_game(task)
    if args.generated is None:  # else they would be ignored silently
        ignored = ["--scale"] if args.scale is not None else []
        ignored += ["--gen-seed"] if args.gen_seed != GENERATED_SEED else []
        if ignored:
            raise UsageError(
                f"only generated instances use {' and '.join(ignored)}; add --generated N "
                "(in place of --split or --instances) or drop it"
            )
    if args.instances is not None:
        inst = load_instances(args.instances)
        if inst.task != task:
            raise UsageError(
                f"{args.instances} holds {inst.task} instances but the model is for {task}"
            )
        return str(args.instances), inst.ids, inst.codes
    if args.generated is not None:
        gen = generated_split(game, args.generated, args.gen_seed, args.scale)
        where = f"generated(n={args.generated}, seed={args.gen_seed}"
        if args.scale is not None:
            lo, hi = game.side_range(args.scale)
            where += f", longer side {lo}..{hi}"
        return where + ")", gen.ids, gen.codes
    split = canonical_split(game, args.split)
    return args.split, split.ids, split.codes


def cmd_generate(args: argparse.Namespace) -> int:
    from twolip import __version__
    from twolip.games import get_game, save_instances

    if os.path.exists(args.out) and not args.force:
        raise UsageError(f"{args.out} exists; pass --force to overwrite it")
    game = get_game(args.task)
    grids = game.generate(args.n, args.seed, args.scale)
    about = {"generator_seed": args.seed, "scale": args.scale, "twolip": __version__}
    save_instances(args.out, args.task, grids, about=about)
    sides = sorted(max(g.shape) for g in grids)
    print(
        f"wrote {len(grids)} {args.task} instances (seed {args.seed}, longer side "
        f"{sides[0]}..{sides[-1]}; largest canonical {game.canonical_max_side}) to {args.out}"
    )
    return 0


def cmd_evaluate(args: argparse.Namespace) -> int:
    from twolip.evaluation import evaluate
    from twolip.games import get_game
    from twolip.policy.learned import LearnedPolicy

    say = Reporter(args.quiet or args.json)
    loaded = LearnedPolicy.load(args.model)
    policy = loaded.with_map(args.map or loaded.use_map)  # a model saved acting by its MAP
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
                abstains=policy.abstains,
                failures=policy.feature_failures,
            )
    finally:
        policy.close()
    if args.json:
        print(json.dumps(report.to_json()))
    else:
        for e in report.episodes:
            status = "success" if e.success else "failure"
            extra = f" ({e.error})" if e.error else ""
            if e.feature_failures:
                extra += f" [{e.feature_failures} feature evaluation(s) failed]"
            print(f"instance {e.instance:>3}: {status:<7} in {e.steps:>3} steps{extra}")
        print(f"{policy.task} on {split}: {report.success}/{report.total} = {report.rate:.2f}")
    return 0


def cmd_report(args: argparse.Namespace) -> int:
    from twolip.experiments.main_job import format_table, report_saved_policy, result_rows
    from twolip.policy.learned import LearnedPolicy

    say = Reporter(args.quiet)
    policy = LearnedPolicy.load(args.model)
    out = args.out or Path(args.model).with_name(Path(args.model).stem + "-report.html")
    if out.exists() and not args.force:
        raise UsageError(f"{out} exists; pass --out NEW.html, or --force to overwrite it")
    evaluations = report_saved_policy(
        policy, out, generated=args.generated, gen_seed=args.gen_seed, scale=args.scale, bar=say.bar
    )
    print(format_table(result_rows(evaluations)))
    print(f"report: {out}")
    return 0


def cmd_show(args: argparse.Namespace) -> int:
    from collections import Counter

    from twolip.induction.loop import MAX_REFUSALS_SHOWN, kinds_text
    from twolip.policy.learned import LearnedPolicy

    policy = LearnedPolicy.load(args.model)
    print(policy.explain(top=args.top))
    origins = Counter(f.origin for f in policy.library)
    summary = ", ".join(f"{n} {o}" for o, n in origins.items())
    print(f"library: {len(policy.library)} features ({summary})")
    if args.all:
        for f in policy.library:
            print(f"  {f.id:<8} {f.origin:<12} {f.kind:<6} {f.name}")
    if policy.settings:  # everything that shaped the model, so a reader can learn it again
        print("settings: " + json.dumps(policy.settings, sort_keys=True, default=str))
    stats = dict(policy.stats)
    refused = stats.pop("refused", None) or []
    if stats and args.all:
        print("stats: " + ", ".join(f"{k}={v}" for k, v in stats.items()))
    if refused:
        by_kind = kinds_text(str(r.get("kind", "?")) for r in refused)
        print(f"refused proposals: {len(refused)} ({by_kind})")
        shown = refused if args.all else refused[:MAX_REFUSALS_SHOWN]
        for r in shown:
            print(
                f"  {r.get('stage', '?'):<14} {r.get('feature_id', '?'):<8} "
                f"{r.get('kind', '?'):<14} {r.get('name', '?')}: {r.get('reason', '')}"
            )
        if len(shown) < len(refused):
            print(f"  and {len(refused) - len(shown)} more (twolip show --all lists them)")
    if not args.all:
        print("(twolip show --all also lists the library, every refusal and the statistics)")
    return 0


def cmd_features_check(args: argparse.Namespace) -> int:
    from twolip.data import build_dataset, collect_demonstrations
    from twolip.features.engine import check_programs
    from twolip.features.featurize import featurize
    from twolip.features.library import FeatureLibrary
    from twolip.games import get_game

    game = get_game(args.task)
    library = FeatureLibrary.load(args.file)
    check_programs(library, game, str(args.file))
    demos = collect_demonstrations(game, args.demos)
    data = build_dataset(game, demos)
    result = featurize(game, data, library, workers=args.workers)
    for v in result.verdicts:
        print(v)
    from twolip.features.behaviour import expert_clicks, shortcut_flags

    features = [f for f in library if f.kind == "source"]
    sources = [f.source for f in features]
    expert = expert_clicks(data)
    flags = shortcut_flags(game, data.states, sources, expert=expert) if sources else []
    for f, found in zip(features, flags, strict=True):
        for flag in found:
            print(f"{f.id}\tshortcut\t{flag}")
    c = result.collisions
    print(
        f"kept {len(result.library)} of {len(library)}; mixed buckets {c.n_mixed}; "
        f"pairs {c.n_pairs}; R* = {c.r_star:.6f} on {c.n_examples} examples"
    )
    return 0


def cmd_unit(args: argparse.Namespace) -> int:
    from twolip.experiments.methods import run_unit
    from twolip.experiments.unit import Unit

    try:
        unit = Unit.from_json(safe_io.loads(args.unit, UsageError, "the unit JSON"))
    except (UsageError, UnitError) as exc:
        raise UsageError(
            f"{exc}; expected a unit as a JSON object with task, method, num_demos and seed "
            "(and optionally generated, gen_seed, horizon, options, scale), e.g. "
            '\'{"task": "TwoPileNim", "method": "guided", "num_demos": 2, "seed": 0}\''
        ) from None
    record = safe_io.finite(run_unit(unit))  # strict JSON, as in results.sqlite
    print(json.dumps(record, default=str, allow_nan=False))
    return 0
