"""The driver side of a sweep from the command line: where units run, progress, what to skip.

The driver alone writes records (``DIR/results.sqlite``); executors only compute them, so a
stopped sweep resumes where it stopped whichever executor ran it. Units a dead worker or the
unit timeout left unfinished are warned about and not recorded, so the rerun does them.
"""

from __future__ import annotations

import importlib.util
import os
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from twolip import safe_io
from twolip.experiments.dask_executor import (
    check_executor,
    check_scheduler_answers,
    describe,
    open_executor,
)
from twolip.experiments.method_options import check_budget
from twolip.experiments.methods import LLM_METHODS
from twolip.experiments.sweep import MAX_JOBS, ResultStore, check_workers_know, run_sweep
from twolip.experiments.unit import Unit
from twolip.progress import Progress, log

TORCH_METHODS = ("fcn",)
"""Methods that need PyTorch (the optional extra ``twolip[fcn]``)."""


def torch_available() -> bool:
    return importlib.util.find_spec("torch") is not None


def skip_unavailable(methods: Sequence[str]) -> list[str]:
    """``methods`` without those whose optional dependency is missing, each skip logged; a
    name that no installation could run (an impossible budget such as ``fcn:3``) is refused
    first, whatever is installed."""
    for name in methods:
        check_budget(name)
    if torch_available():
        return list(methods)
    skipped = [m for m in methods if m.partition(":")[0] in TORCH_METHODS]
    if skipped:
        log.warning(
            "skipping %s: the FCN baseline needs PyTorch, which is not installed; install it "
            "with pip install 'twolip[fcn]' (make test does) and rerun: finished units are kept",
            ", ".join(skipped),
        )
    return [m for m in methods if m not in skipped]


@dataclass
class SweepOutcome:
    """What a sweep from the command line left: every finished record in the folder, and the
    units of this run it could not finish (not recorded, so the same command runs them again)."""

    records: list[dict[str, Any]]
    unfinished: list[tuple[Unit, str]] = field(default_factory=list)


def drive_sweep(
    units: Sequence[Unit],
    out_dir: Path,
    *,
    jobs: int,
    executor: str = "local",
    scheduler: str | None = None,
    show_progress: bool = True,
    retry_errors: bool = False,
    unit_timeout_s: float | None = None,
) -> SweepOutcome:
    """Run the units not yet in ``out_dir``'s store (with ``retry_errors``, also those whose
    method failed); returns every finished record there and what this run left unfinished.

    ``jobs`` (clamped to the work) is the size of the local pool or local Dask cluster and the
    number of units claimed at a time; on a remote cluster every unit to run is in flight at
    once, as many as its workers take."""
    check_executor(executor, scheduler)  # before the results folder is created
    check_workers_know((u.task for u in units), own_pool=executor == "local")
    if executor == "dask" and scheduler is not None:
        check_scheduler_answers(scheduler)  # a wrong address leaves no folder behind
    safe_io.ensure_dir(out_dir, "results")  # an unwritable --out: refused before any unit
    store = ResultStore(out_dir / "results.sqlite")
    done = store.done(retry_errors=retry_errors)
    todo = [u for u in units if u.key not in done]
    jobs = max(1, min(jobs, len(todo), MAX_JOBS))
    log.info(
        "%d units, %d already finished, %d to run on %s",
        len(units),
        len(units) - len(todo),
        len(todo),
        describe(executor, scheduler, jobs),
    )
    if not todo:
        return SweepOutcome(_finished(store))
    if not (executor == "dask" and scheduler is not None):  # remote workers hold their own keys
        warn_missing_llm_keys(todo)
    in_flight = len(todo) if executor == "dask" and scheduler is not None else jobs
    with (
        open_executor(executor, scheduler=scheduler, jobs=jobs) as pool,
        Progress(len(todo), "units", interval=0.0, enabled=show_progress) as bar,
    ):

        def on_result(unit: Unit, record: dict[str, Any]) -> None:
            failed = record.get("status") != "ok"
            if failed:
                log.warning("unit %s failed: %s", unit.key, record.get("error"))
            bar.update(1, failed=failed)

        ran = run_sweep(
            todo,
            store,
            jobs=in_flight,
            executor=pool,
            on_result=on_result,
            retry_errors=retry_errors,
            unit_timeout_s=unit_timeout_s,
            on_wait=log.info,
        )
    for unit, why in ran.unfinished:
        log.warning("unit %s not finished: %s", unit.key, why)
    if ran.unfinished:
        log.warning(
            "%d unit(s) left unfinished (not recorded); rerun the same command to run them",
            len(ran.unfinished),
        )
    return SweepOutcome(_finished(store), list(ran.unfinished))


def warn_missing_llm_keys(units: Sequence[Unit]) -> None:
    """Warn, before any unit runs, when LLM units' API key variable is unset or empty here:
    replies in the cache need no key, but the first one that is not stops the sweep (a
    missing key is the environment's problem, never recorded). Not refused: a rerun the
    cache answers must still work, and ``--offline`` would give the units other keys."""
    missing: dict[str, set[str]] = {}
    for u in units:
        if u.method.partition(":")[0] in LLM_METHODS and u.option("llm_offline", False) is not True:
            env = str(u.option("llm_api_key_env", "OPENAI_API_KEY"))
            if not os.environ.get(env, "").strip():
                missing.setdefault(env, set()).add(u.method)
    for env, methods in missing.items():
        log.warning(
            "no API key in %s: the units of %s can only answer from the LLM cache, and the "
            "first request not in it stops the sweep; set it (export %s=sk-..., or any "
            "non-empty value for a local server)",
            env,
            ", ".join(sorted(methods)),
            env,
        )


def _finished(store: ResultStore) -> list[dict[str, Any]]:
    return [r for r in store.records() if r.get("status") is not None]
