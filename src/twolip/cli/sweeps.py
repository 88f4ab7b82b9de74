"""The sweep commands (curves, ablate, transfer): their options, running the units."""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path
from typing import Any

from twolip.cli.common import Reporter, add_llm_options, llm_options, parse_ids, positive


def add_sweep_options(p: argparse.ArgumentParser, demos: str = "1,2,3,4,5,10") -> None:
    from twolip.games import PAPER_TASKS

    p.add_argument(
        "--tasks", nargs="+", default=list(PAPER_TASKS), choices=(*PAPER_TASKS, "ReachTheCorner")
    )
    p.add_argument("--demos", type=parse_ids, default=parse_ids(demos))
    p.add_argument("--seeds", type=positive, default=10)
    p.add_argument(
        "--generated", type=int, default=20, help="generated held-out instances per unit"
    )
    p.add_argument("--jobs", type=positive, default=os.cpu_count() or 1)
    p.add_argument("--out", type=Path, required=True, help="results folder (results.sqlite inside)")
    p.add_argument("--quiet", action="store_true")
    add_llm_options(p, "LLM methods (twolip-llm, cap, vlm)", budget=False)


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


def _skip_llm_methods(methods: list[str], llm: dict[str, Any], say: Reporter) -> list[str]:
    from twolip.experiments.units import LLM_METHODS

    wanted = [m for m in methods if m in LLM_METHODS]
    if wanted and not llm:
        say(f"skipping {', '.join(wanted)}: no LLM is configured (give --model and/or --base-url)")
        return [m for m in methods if m not in LLM_METHODS]
    return methods


def cmd_curves(args: argparse.Namespace) -> int:
    from twolip.experiments import definitions

    say = Reporter(args.quiet)
    llm = llm_options(args)
    methods = _skip_llm_methods(args.methods, llm, say)
    units = definitions.curve_units(
        args.tasks, methods, args.demos, args.seeds, generated=args.generated, llm=llm
    )
    t0 = time.perf_counter()
    records = definitions.records_of(units, _sweep(args, units, say))
    print(definitions.write_curves(records, args.out))
    print(
        f"\n{len(records)} records in {args.out}; this call took {time.perf_counter() - t0:.0f} s"
    )
    return 0


def cmd_ablate(args: argparse.Namespace) -> int:
    from twolip.experiments import definitions

    say = Reporter(args.quiet)
    units = definitions.ablation_units(
        args.tasks,
        args.demos,
        args.seeds,
        generated=args.generated,
        repair_task=args.repair_task,
        max_rounds=args.max_rounds,
    )
    records = definitions.records_of(units, _sweep(args, units, say))
    print(definitions.write_ablation(records, args.out))
    return 0


def cmd_transfer(args: argparse.Namespace) -> int:
    from twolip.experiments import definitions

    say = Reporter(args.quiet)
    units = definitions.transfer_units(args.num_demos, args.seeds, generated=args.generated)
    records = definitions.records_of(units, _sweep(args, units, say))
    print(definitions.write_transfer(records, args.out, args.num_demos))
    return 0
