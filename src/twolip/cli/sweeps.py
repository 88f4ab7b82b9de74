"""The sweep commands (curves, ablate, transfer): their options, running the units."""

from __future__ import annotations

import argparse
import os
import time
from collections.abc import Sequence
from typing import Any

from twolip.bounds import BOUNDS, argparse_type
from twolip.cli.common import (
    SCALE_HELP,
    Reporter,
    add_llm_options,
    distinct_tasks,
    llm_options,
    out_path,
    scale,
    seconds,
    task_item,
)
from twolip.cli.lists import add_ids_option, add_list_option
from twolip.progress import log

generated_count = argparse_type("generated")
"""``--generated N``: 0..MAX_GENERATED generated held-out instances, as a unit takes."""
max_rounds = argparse_type("rounds")
"""``--max-rounds R``: 0..MAX_ROUNDS repair rounds (R + 1 budgets are swept)."""


def add_sweep_options(
    p: argparse.ArgumentParser,
    demos: Sequence[int] | None = (1, 2, 3, 4, 5, 10),
    *,
    tasks: bool = True,
    llm: bool = True,
) -> None:
    """Options of the sweep commands; a command without ``--tasks``, ``--demos`` or LLM
    methods (transfer, ablate) is not offered them."""
    from twolip.experiments.dask_executor import EXECUTORS
    from twolip.games import PAPER_TASKS

    if tasks:
        add_list_option(
            p,
            "--tasks",
            item=task_item,
            check=distinct_tasks,
            default=list(PAPER_TASKS),
            metavar="TASK",
            help="tasks, e.g. Chase,TwoPileNim or Chase TwoPileNim: any registered games, in "
            "any case (default: the paper's five)",
        )
    if demos is not None:
        add_ids_option(
            p,
            "--num-demos",
            default=list(demos),
            help=f"numbers of demonstrations (default {','.join(map(str, demos))})",
        )
        # The spelling --demos is read too, with a warning: everywhere else --demos names
        # instances, not counts.
        add_ids_option(p, "--demos", dest="counts_as_demos", help=argparse.SUPPRESS)
    p.add_argument(
        "--seeds", type=argparse_type("seeds"), default=10, help="seeds per cell, 0..N-1"
    )
    p.add_argument(
        "--generated",
        type=generated_count,
        default=20,
        help="generated held-out instances per unit (0-100000)",
    )
    p.add_argument(
        "--scale",
        type=scale,
        metavar="LO,HI",
        help="the generated held-out instances: " + SCALE_HELP + " (default: the generator's "
        "own sizes; a unit with a scale is a unit of its own in --out)",
    )
    p.add_argument(
        "--jobs",
        type=argparse_type("jobs"),
        default=min(os.cpu_count() or 1, BOUNDS["jobs"].high),
        help="local worker processes (local pool, or the local Dask cluster), at most the "
        "number of units to run and 256",
    )
    p.add_argument(
        "--unit-timeout",
        type=seconds,
        help="seconds one unit may run, counted from its hand-off to a worker (a fresh "
        "worker's start-up included); a unit past it is stopped and left for a rerun",
    )
    p.add_argument(
        "--retry-errors",
        action="store_true",
        help="run again the units whose method failed (their error records are replaced)",
    )
    p.add_argument(
        "--out", type=out_path, required=True, help="results folder (results.sqlite inside)"
    )
    where = p.add_argument_group("where units run")
    where.add_argument(
        "--executor",
        choices=EXECUTORS,
        default="local",
        help="local: a process pool on this machine; dask: a Dask distributed cluster "
        "(pip install 'twolip[dask]')",
    )
    where.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        help="the Dask scheduler, e.g. tcp://host:8786 (default with --executor dask: a local "
        "cluster of --jobs workers)",
    )
    if llm:
        add_llm_options(p, "LLM methods (llm, cap, vlm)", budget=False)


def _sweep(args: argparse.Namespace, units: list[Any], say: Reporter) -> list[dict[str, Any]]:
    from twolip.experiments.drive import drive_sweep

    outcome = drive_sweep(
        units,
        args.out,
        jobs=args.jobs,
        executor=args.executor,
        scheduler=args.scheduler,
        show_progress=not say.quiet,
        retry_errors=args.retry_errors,
        unit_timeout_s=args.unit_timeout,
    )
    args.unfinished = len(outcome.unfinished)
    return outcome.records


def _skip_llm_methods(methods: list[str], llm: dict[str, Any], say: Reporter) -> list[str]:
    from twolip.experiments.methods import LLM_METHODS

    wanted = [m for m in methods if m in LLM_METHODS]
    if wanted and not llm:
        say.warn(
            f"skipping {', '.join(wanted)}: no LLM is configured (give --model and/or --base-url)"
        )
        return [m for m in methods if m not in LLM_METHODS]
    return methods


def cmd_curves(args: argparse.Namespace) -> int:
    """Exit 0 when every unit has a record, 1 when some were left unfinished (the table shows
    the rest), 2 when none has one: an empty table would pass for results (as ablate, transfer).
    A unit stopped by its environment (no key, no server) stops the sweep: exit 2 too."""
    from twolip.experiments import definitions

    say = Reporter(args.quiet)
    from twolip.experiments.drive import skip_unavailable
    from twolip.experiments.method_names import canonical_method

    llm = llm_options(args)
    methods = [canonical_method(m) for m in args.methods]  # an alias reads as its method
    methods = skip_unavailable(_skip_llm_methods(methods, llm, say))
    units = definitions.curve_units(
        args.tasks,
        methods,
        _demo_counts(args),
        args.seeds,
        generated=args.generated,
        llm=llm,
        scale=args.scale,
    )
    t0 = time.perf_counter()
    records = definitions.records_of(units, _sweep(args, units, say))
    definitions.check_readable(args.out)
    definitions.check_finished(units, records, args.out)
    print(definitions.write_curves(records, args.out))
    print(
        f"\n{len(records)} records in {args.out}; this call took {time.perf_counter() - t0:.0f} s"
    )
    return 1 if args.unfinished else 0


def _demo_counts(args: argparse.Namespace) -> list[int]:
    """``--num-demos``, or the counts given as ``--demos`` (deprecated spelling)."""
    if args.counts_as_demos is None:
        return list(args.num_demos)
    log.warning("--demos of a sweep is spelt --num-demos (numbers of demonstrations)")
    return list(args.counts_as_demos)


def cmd_ablate(args: argparse.Namespace) -> int:
    from twolip.experiments import definitions

    say = Reporter(args.quiet)
    units = definitions.ablation_units(
        args.tasks,
        _demo_counts(args),
        args.seeds,
        generated=args.generated,
        repair_task=args.repair_task,
        max_rounds=args.max_rounds,
        scale=args.scale,
    )
    records = definitions.records_of(units, _sweep(args, units, say))
    definitions.check_readable(args.out)
    definitions.check_finished(units, records, args.out)
    print(definitions.write_ablation(records, args.out))
    return 1 if args.unfinished else 0


def cmd_records_import(args: argparse.Namespace) -> int:
    from twolip.experiments.records import import_records

    result = import_records(args.files, args.out)
    print(f"imported {result.added} record(s) from {result.files} file(s) into {args.out}")
    return 0


def cmd_transfer(args: argparse.Namespace) -> int:
    from twolip.experiments import definitions

    say = Reporter(args.quiet)
    units = definitions.transfer_units(
        args.num_demos, args.seeds, generated=args.generated, scale=args.scale
    )
    records = definitions.records_of(units, _sweep(args, units, say))
    definitions.check_readable(args.out)
    definitions.check_finished(units, records, args.out)
    print(definitions.write_transfer(records, args.out, args.num_demos))
    return 1 if args.unfinished else 0
