"""Sweeps that survive being stopped: results go to SQLite as each unit finishes.

``run_sweep`` skips units already in ``DIR/results.sqlite`` and runs the rest on local cores
(a process pool). The executor is anything with ``submit(fn, arg) -> Future``, so another one
(a cluster's) can run the same units; ``twolip unit`` runs one unit from its JSON.
"""

from __future__ import annotations

import json
import logging
import os
import sqlite3
import time
from collections.abc import Callable, Iterable, Iterator, Sequence
from concurrent.futures import Executor, Future, ProcessPoolExecutor, as_completed
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from twolip.experiments.units import Unit, run_unit

SCHEMA = """
CREATE TABLE IF NOT EXISTS results (
    key TEXT PRIMARY KEY,
    task TEXT, method TEXT, num_demos INTEGER, seed INTEGER,
    record TEXT NOT NULL,
    finished_at REAL NOT NULL
)
"""


class ResultStore:
    """One row per finished unit; safe to open from several processes."""

    def __init__(self, path: Path) -> None:
        self.path = path

    @contextmanager
    def _connect(self) -> Iterator[sqlite3.Connection]:
        self.path.parent.mkdir(parents=True, exist_ok=True)
        con = sqlite3.connect(self.path, timeout=60)
        try:
            con.execute("PRAGMA journal_mode=WAL")
            con.execute(SCHEMA)
            yield con
            con.commit()
        finally:
            con.close()

    def done(self) -> set[str]:
        with self._connect() as con:
            return {row[0] for row in con.execute("SELECT key FROM results")}

    def put(self, unit: Unit, record: dict[str, Any]) -> None:
        with self._connect() as con:
            con.execute(
                "INSERT OR REPLACE INTO results VALUES (?, ?, ?, ?, ?, ?, ?)",
                (
                    unit.key,
                    unit.task,
                    unit.method,
                    unit.num_demos,
                    unit.seed,
                    json.dumps(record, default=str),
                    time.time(),
                ),
            )

    def records(self) -> list[dict[str, Any]]:
        with self._connect() as con:
            rows = con.execute("SELECT record FROM results ORDER BY task, method, num_demos, seed")
            return [json.loads(r[0]) for r in rows]


def _init_worker() -> None:
    """One BLAS / torch thread per worker: the pool already uses every core. Workers log
    warnings only (a forked worker inherits the driver's handler; the driver reports units)."""
    for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ[var] = "1"
    logging.getLogger("twolip").setLevel(logging.WARNING)


def run_sweep(
    units: Sequence[Unit],
    store: ResultStore,
    *,
    jobs: int = 2,
    executor: Executor | None = None,
    on_result: Callable[[Unit, dict[str, Any]], None] | None = None,
) -> list[dict[str, Any]]:
    """Run every unit not yet in ``store``; returns the records of this call's units."""
    done = store.done()
    todo = [u for u in units if u.key not in done]
    fresh: list[dict[str, Any]] = []
    if not todo:
        return fresh
    own = executor is None
    pool: Executor = executor or ProcessPoolExecutor(max_workers=jobs, initializer=_init_worker)
    try:
        futures: dict[Future[dict[str, Any]], Unit] = {pool.submit(run_unit, u): u for u in todo}
        for fut in as_completed(futures):
            unit = futures[fut]
            try:
                record = fut.result()
            except Exception as exc:  # a dead worker loses one unit, not the sweep
                record = {**unit.to_json(), "status": "error", "error": f"worker failed: {exc}"}
            store.put(unit, record)
            fresh.append(record)
            if on_result is not None:
                on_result(unit, record)
    finally:
        if own:
            pool.shutdown(cancel_futures=True)
    return fresh


def grid_units(
    tasks: Iterable[str],
    methods: Iterable[str],
    demos: Iterable[int],
    seeds: int,
    *,
    generated: int,
    options: dict[str, Any] | None = None,
) -> list[Unit]:
    """The full product, ordered so the slowest tasks start early."""
    opts = tuple(sorted((options or {}).items()))
    return [
        Unit(task, method, n, s, generated=generated, options=opts)
        for task in tasks
        for method in methods
        for n in demos
        for s in range(seeds)
    ]
