"""The driver side of a sweep from the command line: where units run, progress, what to skip.

The driver alone writes records (``DIR/results.sqlite``); executors only compute them, so a
stopped sweep resumes where it stopped whichever executor ran it.
"""

from __future__ import annotations

import importlib.util
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from twolip.experiments.dask_executor import describe, open_executor
from twolip.experiments.sweep import ResultStore, run_sweep
from twolip.experiments.units import Unit
from twolip.progress import Progress, log

TORCH_METHODS = ("fcn",)
"""Methods that need PyTorch (the optional extra ``twolip[fcn]``)."""


def torch_available() -> bool:
    return importlib.util.find_spec("torch") is not None


def skip_unavailable(methods: Sequence[str]) -> list[str]:
    """``methods`` without those whose optional dependency is missing, each skip logged."""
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


def drive_sweep(
    units: Sequence[Unit],
    out_dir: Path,
    *,
    jobs: int,
    executor: str = "local",
    scheduler: str | None = None,
    show_progress: bool = True,
) -> list[dict[str, Any]]:
    """Run the units not yet in ``out_dir``'s store; returns every finished record there."""
    store = ResultStore(out_dir / "results.sqlite")
    done = store.done()
    todo = [u for u in units if u.key not in done]
    log.info(
        "%d units, %d already finished, %d to run on %s",
        len(units),
        len(units) - len(todo),
        len(todo),
        describe(executor, scheduler, jobs),
    )
    if not todo:
        return _finished(store)
    with (
        open_executor(executor, scheduler=scheduler, jobs=jobs) as pool,
        Progress(len(todo), "units", interval=0.0, enabled=show_progress) as bar,
    ):

        def on_result(unit: Unit, record: dict[str, Any]) -> None:
            failed = record.get("status") != "ok"
            if failed:
                log.warning("unit %s failed: %s", unit.key, record.get("error"))
            bar.update(1, failed=failed)

        run_sweep(todo, store, jobs=jobs, executor=pool, on_result=on_result)
    return _finished(store)


def _finished(store: ResultStore) -> list[dict[str, Any]]:
    return [r for r in store.records() if r.get("status") is not None]
