"""Sweeps that survive being stopped: results go to SQLite as each unit finishes.

``run_sweep`` skips units already in ``DIR/results.sqlite`` and runs the rest on local cores
(a process pool). The executor is anything with ``submit(fn, arg) -> Future``, so another one
(a cluster's) can run the same units; ``twolip unit`` runs one unit from its JSON.

Only a method's own failure is a result (an error record, rerun on request with
``retry_errors``). A worker that dies (killed for memory, a segfaulting library: the pool
breaks) is the machine's failure, not the unit's: the unit is retried on a fresh pool, and when
it keeps failing it is left unfinished, so the next run does it. Each unit is claimed in the
store before it runs, so sweeps started at once into one folder share the units.
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable, Iterable, Sequence
from concurrent.futures import FIRST_COMPLETED, Executor, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from typing import Any

from twolip.errors import SweepError
from twolip.experiments.store import LEASE_SECONDS, ResultStore, ResultStoreError, new_owner
from twolip.experiments.units import METHODS, RUNNERS, Unit, run_unit

__all__ = [
    "INFRA_RETRIES",
    "MAX_JOBS",
    "ResultStore",
    "ResultStoreError",
    "SweepError",
    "SweepRecords",
    "check_methods",
    "grid_units",
    "run_sweep",
]

INFRA_RETRIES = 2
"""How often a unit whose worker died is tried again in the same run (then left unfinished)."""
MAX_JOBS = 256
"""Upper bound of local worker processes, whatever ``jobs`` asks for."""
_RENEW_SECONDS = 60.0


class SweepRecords(list[dict[str, Any]]):
    """The records of one ``run_sweep`` call, plus what it could not finish.

    ``unfinished``: (unit, why) for units whose worker kept dying; they are not in the store,
    so a rerun runs them. ``elsewhere``: units another live sweep had claimed.
    """

    def __init__(self) -> None:
        super().__init__()
        self.unfinished: list[tuple[Unit, str]] = []
        self.elsewhere: list[Unit] = []


def _init_worker() -> None:
    """One BLAS / torch thread per worker: the pool already uses every core."""
    for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ[var] = "1"


def _infra_reason(exc: BaseException) -> str:
    if isinstance(exc, BrokenProcessPool):
        return (
            "a worker process died (killed for memory, or a crash in a native library); "
            f"{type(exc).__name__}: {exc}"
        )
    return f"the executor failed: {type(exc).__name__}: {exc}"


def run_sweep(
    units: Sequence[Unit],
    store: ResultStore,
    *,
    jobs: int = 2,
    executor: Executor | None = None,
    on_result: Callable[[Unit, dict[str, Any]], None] | None = None,
    retry_errors: bool = False,
    infra_retries: int = INFRA_RETRIES,
    lease_s: float = LEASE_SECONDS,
) -> SweepRecords:
    """Run every unit not yet in ``store``; returns the records of this call's units.

    ``jobs`` is clamped to ``1..min(len(units), MAX_JOBS)``. At most that many units are
    claimed and in flight at a time, so concurrent sweeps interleave.
    """
    out = SweepRecords()
    done = store.done(retry_errors=retry_errors)
    todo = [u for u in units if u.key not in done]
    if not todo:
        return out
    jobs = max(1, min(int(jobs), len(todo), MAX_JOBS))
    owner = new_owner()
    own = executor is None
    pool: Executor = executor or _pool(jobs)
    queue = list(reversed(todo))
    failures: dict[str, int] = {}
    running: dict[Future[dict[str, Any]], tuple[Unit, Executor]] = {}
    skipped: list[Unit] = []
    renewed = time.monotonic()
    try:
        while queue or running:
            while queue and len(running) < jobs:
                unit = queue.pop()
                if not store.claim(unit.key, owner, retry_errors=retry_errors, lease_s=lease_s):
                    skipped.append(unit)
                    continue
                try:
                    fut = pool.submit(run_unit, unit)
                except BrokenProcessPool:  # broke before we saw a failed future: replace it
                    if not own:
                        raise
                    pool.shutdown(wait=False, cancel_futures=True)
                    pool = _pool(jobs)
                    fut = pool.submit(run_unit, unit)
                running[fut] = (unit, pool)
            if not running:
                break
            finished, _ = wait(running, timeout=_RENEW_SECONDS, return_when=FIRST_COMPLETED)
            if time.monotonic() - renewed > _RENEW_SECONDS:
                store.renew([u.key for u, _ in running.values()], owner, lease_s)
                renewed = time.monotonic()
            broken = False
            for fut in finished:
                unit, used = running.pop(fut)
                try:
                    record = fut.result()
                except Exception as exc:  # run_unit never raises: this is the machine's failure
                    broken |= isinstance(exc, BrokenProcessPool) and used is pool
                    failures[unit.key] = failures.get(unit.key, 0) + 1
                    if failures[unit.key] <= infra_retries:
                        queue.append(unit)  # try it again (keeps its claim)
                    else:
                        store.release(unit.key, owner)
                        out.unfinished.append((unit, _infra_reason(exc)))
                    continue
                store.put(unit, record)
                store.release(unit.key, owner)
                out.append(record)
                if on_result is not None:
                    on_result(unit, record)
            if broken and own:  # every future of a broken pool fails: start a fresh one
                pool.shutdown(wait=False, cancel_futures=True)
                pool = _pool(jobs)
    finally:
        for unit, _ in running.values():
            store.release(unit.key, owner)
        if own:
            pool.shutdown(cancel_futures=True)
    others = store.claimed_by_others([u.key for u in skipped], owner)
    out.elsewhere.extend(u for u in skipped if u.key in others)
    return out


def _pool(jobs: int) -> ProcessPoolExecutor:
    return ProcessPoolExecutor(max_workers=jobs, initializer=_init_worker)


def check_methods(methods: Iterable[str]) -> list[str]:
    """The method names, refused up front when one is unknown (``oracle-dsl:N``: N >= 1)."""
    names = list(methods)
    if not names:
        raise SweepError("expected at least one method")
    for name in names:
        base, colon, budget = name.partition(":")
        if base not in RUNNERS:
            known = ", ".join(sorted({*METHODS, *RUNNERS}))
            raise SweepError(f"unknown method {name!r}; expected one of {known}")
        if colon and (base != "oracle-dsl" or not budget.isdigit() or int(budget) < 1):
            raise SweepError(
                f"bad method {name!r}: only oracle-dsl takes a budget, as oracle-dsl:N with N >= 1"
            )
    if len(set(names)) != len(names):
        raise SweepError(f"a method is listed twice in {names}")
    return names


def check_demo_counts(demos: Iterable[int]) -> list[int]:
    """Numbers of demonstrations, each 1..10 (the training pool), distinct."""
    from twolip.data import TRAIN_POOL

    counts = list(demos)
    most = len(TRAIN_POOL)
    if not counts:
        raise SweepError("expected at least one number of demonstrations")
    for n in counts:
        if not 1 <= n <= most:
            raise SweepError(
                f"cannot learn from {n} demonstration(s): expected numbers 1..{most} (the "
                f"training pool is the canonical instances 0-{most - 1})"
            )
    if len(set(counts)) != len(counts):
        raise SweepError(f"a number of demonstrations is listed twice in {counts}")
    return counts


def grid_units(
    tasks: Iterable[str],
    methods: Iterable[str],
    demos: Iterable[int],
    seeds: int,
    *,
    generated: int,
    options: dict[str, Any] | None = None,
) -> list[Unit]:
    """The full product, ordered so the slowest tasks start early; bad methods or counts are
    refused here, before any unit runs."""
    methods = list(methods)
    if methods:
        check_methods(methods)
    counts = check_demo_counts(demos)
    if seeds < 1:
        raise SweepError(f"expected at least 1 seed, got {seeds}")
    if generated < 0:
        raise SweepError(f"expected 0 or more generated instances, got {generated}")
    opts = tuple(sorted((options or {}).items()))
    return [
        Unit(task, method, n, s, generated=generated, options=opts)
        for task in tasks
        for method in methods
        for n in counts
        for s in range(seeds)
    ]
