"""The paper's experiments as sweeps: which units each one runs, and what it writes.

``twolip curves`` (Figures 3, A.2 and 2), ``twolip ablate`` (Figures 4b and A.3) and
``twolip transfer`` (Figure 4a) are each a list of units and a function of their records; the
command line only parses arguments and runs the units.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

from twolip import safe_io
from twolip.errors import TwolipError
from twolip.experiments import outputs
from twolip.experiments.method_options import MAX_ROUNDS
from twolip.experiments.methods import LLM_METHODS
from twolip.experiments.sweep import (
    check_demo_counts,
    check_generated,
    check_methods,
    check_scale,
    grid_units,
)
from twolip.experiments.unit import Unit
from twolip.games import get_game
from twolip.settings_checks import check_integer

TRANSFER_SOURCE = "ReachForTheStar"
TRANSFER_TARGET = "ReachTheCorner"


class NoRecordsError(TwolipError, RuntimeError):
    """A sweep with no finished record to show. No table or figure is written, and the command
    exits 2 rather than 0: nothing was computed, and a script must not take the folder for
    results (nor an empty figure for a finding)."""


def check_finished(units: Sequence[Unit], records: list[dict[str, Any]], out: Path) -> None:
    """Refuse to write the tables and figures of a sweep none of whose units has a finished
    record: no record at all, or only error records (a table of dashes and empty figures would
    pass for results as well)."""
    if any(r.get("status") == "ok" for r in records):
        return
    if records:
        first = str(records[0].get("error") or "no message")[:200]
        why = (
            f"all {len(records)} of its record(s) are error records (the method failed; the "
            f"first says: {first}); fix the cause and rerun the same command with "
            "--retry-errors to run them again"
        )
    elif not units:
        why = "it has no unit to run (every method asked for was skipped, see the warnings)"
    else:
        why = (
            f"none of its {len(units)} unit(s) finished (see the warnings); rerun the same "
            "command to run them"
        )
    raise NoRecordsError(f"no finished record to show in {out}: {why}; no table or figure written")


def curve_units(
    tasks: Sequence[str],
    methods: Sequence[str],
    demos: Sequence[int],
    seeds: int,
    *,
    generated: int,
    llm: dict[str, Any],
    scale: tuple[float, float] | None = None,
) -> list[Unit]:
    """Success against the number of demonstrations; LLM methods carry the ``llm`` options;
    ``scale`` sizes the generated instances. Unknown methods, impossible demonstration counts
    and scales a task cannot draw are refused here, before any run."""
    if methods:  # none is fine: e.g. LLM methods skipped for want of an LLM
        methods = check_methods(methods)
    check_demo_counts(demos)
    check_scale(tasks, scale, generated)
    offline = [m for m in methods if m not in LLM_METHODS]
    online = [m for m in methods if m in LLM_METHODS]
    return [
        *grid_units(tasks, offline, demos, seeds, generated=generated, scale=scale),
        *grid_units(tasks, online, demos, seeds, generated=generated, options=llm, scale=scale),
    ]


def write_curves(records: list[dict[str, Any]], out: Path) -> str:
    """summary.csv, results.md and Figures 3, A.2 and 2 in ``out``; the test-split table."""
    rows = outputs.summarize(records)
    outputs.write_summary_csv(rows, out / "summary.csv")
    safe_io.write_text(
        out / "results.md",
        "## Held-out success (canonical test instances 10-19)\n\n"
        + outputs.markdown_table(rows, "test")
        + "\n\n## Generated instances\n\n"
        + outputs.markdown_table(rows, "generated")
        + "\n\n## Training instances\n\n"
        + outputs.markdown_table(rows, "train")
        + "\n",
        "results table",
    )
    if rows:  # matplotlib cannot lay out a figure of no task
        outputs.plot_curves(
            rows, out / "fig3_test_success.png", "test", "Held-out success (Figure 3)"
        )
        outputs.plot_curves(
            rows, out / "figA2_train_success.png", "train", "Training success (Figure A.2)"
        )
        outputs.plot_features(rows, out / "fig2_features.png")
    return outputs.markdown_table(rows, "test")


def ablation_units(
    tasks: Sequence[str],
    demos: Sequence[int],
    seeds: int,
    *,
    generated: int,
    repair_task: str,
    max_rounds: int,
    scale: tuple[float, float] | None = None,
) -> list[Unit]:
    """MAP against mixture on every task, and 0..max_rounds repair rounds on one task;
    ``scale`` sizes the generated instances. Bad counts, an unknown repair task or a round
    budget past MAX_ROUNDS are refused here, before any unit runs."""
    check_demo_counts(demos)
    check_generated(generated, seeds)
    get_game(repair_task)  # an UnknownTaskError, not a failure in every worker
    check_integer("--max-rounds", max_rounds, 0, maximum=MAX_ROUNDS, meaning=" (repair rounds)")
    check_scale([*tasks, repair_task], scale, generated)
    units = [
        Unit(
            task,
            "guided",
            n,
            s,
            generated=generated,
            options=(("use_map", m),),
            scale=scale,
        )
        for task in tasks
        for n in demos
        for s in range(seeds)
        for m in (False, True)
    ]
    units += [
        Unit(
            repair_task,
            "guided",
            10,
            s,
            generated=generated,
            options=(("rounds", r),),
            scale=scale,
        )
        for r in range(max_rounds + 1)
        for s in range(seeds)
    ]
    return units


def write_ablation(records: list[dict[str, Any]], out: Path) -> str:
    """Figures 4b and A.3 and ablation.md in ``out``; the MAP/mixture table."""
    mixture = [r for r in records if "use_map" in (r.get("options") or {})]
    rows = outputs.summarize(mixture)
    if rows:  # a figure only of what finished (a sweep stopped early may lack either part)
        outputs.plot_curves(
            rows, out / "fig4b_map_vs_mixture.png", "test", "MAP vs mixture (Figure 4b)"
        )
    rounds = [r for r in records if "rounds" in (r.get("options") or {})]
    if any(r.get("status") == "ok" for r in rounds):
        outputs.plot_rounds(rounds, out / "figA3_repair_rounds.png")
    table = outputs.markdown_table(rows, "test")
    safe_io.write_text(out / "ablation.md", table + "\n", "ablation table")
    return table


def transfer_units(
    num_demos: int, seeds: int, *, generated: int, scale: tuple[float, float] | None = None
) -> list[Unit]:
    """A ReachForTheStar library reused on ReachTheCorner, against learning it there;
    ``scale`` sizes the generated ReachTheCorner instances."""
    check_demo_counts([num_demos])
    check_generated(generated, seeds)
    check_scale([TRANSFER_TARGET], scale, generated)
    return [
        Unit(
            TRANSFER_TARGET,
            m,
            num_demos,
            s,
            generated=generated,
            options=(("source", TRANSFER_SOURCE),) if m == "transfer" else (),
            scale=scale,
        )
        for m in ("transfer", "guided")
        for s in range(seeds)
    ]


def write_transfer(records: list[dict[str, Any]], out: Path, num_demos: int) -> str:
    """Figure 4a and transfer.md in ``out``; the test-split table."""
    rows = outputs.summarize(records, method_key="method")
    groups: dict[str, dict[str, tuple[float, float]]] = {}
    for split in ("train", "test", "generated"):
        groups[split] = {r["method"]: (r[f"{split}_mean"], r[f"{split}_se"]) for r in rows}
    outputs.plot_bars(
        groups,
        out / "fig4a_transfer.png",
        "success",
        f"{TRANSFER_TARGET}, {num_demos} demos (Figure 4a)",
    )
    table = outputs.markdown_table(rows, "test")
    safe_io.write_text(out / "transfer.md", table + "\n", "transfer table")
    return table


def check_readable(out: Path) -> None:
    """Refuse a sweep whose folder holds a stored record that is not its row's unit's (a JSON
    object without its fields, or of another unit): see
    :meth:`~twolip.experiments.store.ResultStore.check_rows`, which names the rows to delete."""
    from twolip.experiments.store import ResultStore

    ResultStore(out / "results.sqlite").check_rows()


def records_of(units: Sequence[Unit], records: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """The records (of a store that may hold other sweeps too) that belong to ``units``."""
    keys = {u.key for u in units}
    return [r for r in records if _key_of(r) in keys]


def _key_of(record: dict[str, Any]) -> str:
    try:  # a record of some older, impossible unit belongs to no sweep asked for now
        return Unit.of_record(record).key
    except (KeyError, TwolipError):
        return ""
