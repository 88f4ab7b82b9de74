"""Sweeps that survive being stopped: results go to SQLite as each unit finishes.

``run_sweep`` skips units already in ``DIR/results.sqlite`` and runs the rest on local cores
(a process pool). The executor is anything with ``submit(fn, arg) -> Future``, so another one
(a cluster's) can run the same units; ``twolip unit`` runs one unit from its JSON.

Only a method's own failure is a result (an error record, rerun on request with
``retry_errors``). A worker that dies (killed for memory, a segfaulting library: the pool
breaks) is the machine's failure, not the unit's: the unit is retried on a fresh pool, and when
it keeps failing it is left unfinished, so the next run does it. A problem of the environment
(no API key, an LLM server that does not answer) is neither: the sweep stops with
:class:`SweepStoppedError`, recording nothing for that unit. Each unit is claimed in the
store before it runs, so sweeps started at once into one folder share the units.
"""

from __future__ import annotations

import logging
import os
import threading
import time
from collections.abc import Callable, Iterable, Sequence
from concurrent.futures import FIRST_COMPLETED, Executor, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from typing import Any

from twolip.bounds import BOUNDS
from twolip.errors import ENVIRONMENT_ERRORS, InvalidSettingsError, SweepError, TwolipError
from twolip.experiments.method_options import BUDGETED, check_budget
from twolip.experiments.methods import known_method, run_unit_in_worker
from twolip.experiments.store import LEASE_SECONDS, ResultStore, ResultStoreError, new_owner
from twolip.experiments.unit import Unit, canonical_method
from twolip.games.registry import (
    game_spec,
    register_targets,
    registered_targets,
    unimportable_tasks,
)
from twolip.settings_checks import check_distinct

__all__ = [
    "BUDGETED",
    "INFRA_RETRIES",
    "MAX_JOBS",
    "ResultStore",
    "ResultStoreError",
    "SweepError",
    "SweepRecords",
    "SweepStoppedError",
    "check_generated",
    "check_methods",
    "check_scale",
    "grid_units",
    "run_sweep",
]

INFRA_RETRIES = 2
"""How often a unit whose worker died is tried again in the same run (then left unfinished)."""
MAX_JOBS = BOUNDS["jobs"].high
"""Upper bound of local worker processes, whatever ``jobs`` asks for."""
_RENEW_SECONDS = 60.0
_POLL_SECONDS = 1.0


class SweepStoppedError(TwolipError, RuntimeError):
    """A unit met a problem of its environment, not of its method (no API key, an endpoint that
    does not answer...: :data:`~twolip.errors.ENVIRONMENT_ERRORS`). The sweep
    stopped starting units and recorded none for it, so a rerun, the problem fixed, runs them."""


class SweepRecords(list[dict[str, Any]]):
    """The records of one ``run_sweep`` call, plus what it could not finish.

    ``unfinished``: (unit, why) for units whose worker kept dying or that ran past the unit
    timeout; they are not in the store, so a rerun runs them.
    """

    def __init__(self) -> None:
        super().__init__()
        self.unfinished: list[tuple[Unit, str]] = []


PARENT_POLL_SECONDS = 1.0
"""How often a pool worker checks that the sweep that started it is still alive."""


def exit_with_parent(poll_s: float = PARENT_POLL_SECONDS) -> None:
    """End this process soon after its parent dies. A pool worker waits for work on a pipe
    whose other ends its siblings hold open too, so a driver killed with SIGKILL would leave
    it blocked there for ever; a daemon thread notices the new parent (the orphan's reaper)
    and exits."""
    parent = os.getppid()

    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(poll_s)
        os._exit(1)

    threading.Thread(target=watch, name="twolip-parent-watch", daemon=True).start()


def _init_worker(games: dict[str, str]) -> None:
    """One BLAS / torch thread per worker: the pool already uses every core. Workers log
    warnings only (a forked worker inherits the driver's handler; the driver reports units),
    know the tasks the driver registered (``games``), and exit when the driver dies."""
    exit_with_parent()
    for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ[var] = "1"
    logging.getLogger("twolip").setLevel(logging.WARNING)
    register_targets(games)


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
    unit_timeout_s: float | None = None,
    on_wait: Callable[[str], None] | None = None,
) -> SweepRecords:
    """Run every unit not yet in ``store``; returns the records of this call's units.

    ``jobs`` is clamped to ``1..min(len(units), MAX_JOBS)`` (with an ``executor``, to
    ``1..len(units)``: a cluster may take more). At most that many units are claimed and in
    flight at a time, so concurrent sweeps interleave; units another sweep holds are waited for
    (and taken over if it gives them up), so every sweep ends with every unit. A unit running
    longer than ``unit_timeout_s`` is stopped (with the local pool: its workers are killed and
    the other units in flight retried) and left unfinished. The clock starts when the unit is
    handed to the pool, so a fresh worker's start-up counts: leave a few seconds' margin.
    """
    out = SweepRecords()
    done = store.done(retry_errors=retry_errors)
    todo = [u for u in units if u.key not in done]
    if not todo:
        return out
    check_workers_know((u.task for u in todo), own_pool=executor is None)
    sweep = _Sweep(
        store,
        executor,
        max(1, min(int(jobs), len(todo), MAX_JOBS if executor is None else len(todo))),
        retry_errors=retry_errors,
        infra_retries=infra_retries,
        lease_s=lease_s,
        unit_timeout_s=unit_timeout_s,
    )
    said_wait = False
    try:
        pending = todo
        while pending and sweep.stopped is None:
            sweep.run(pending, out, on_result)
            # units another sweep holds: wait for its results, and take over a unit it releases
            # unfinished or whose claim expires (it died)
            finished = store.done()  # parses every record: once per poll, not per unit
            pending = [u for u in sweep.skipped if u.key not in finished]
            sweep.skipped = []
            if pending and sweep.stopped is None:
                if on_wait is not None and not said_wait:
                    on_wait(_waiting(store, pending))
                    said_wait = True
                time.sleep(_POLL_SECONDS)
    finally:
        sweep.close()
    if sweep.stopped is not None:
        unit, exc = sweep.stopped
        left = len(todo) - len(out) - len(out.unfinished)
        raise SweepStoppedError(
            f"sweep stopped: unit {unit.key} could not run, a problem of the environment and not "
            f"of its method ({type(exc).__name__}: {exc}); {left} unit(s) not run and not "
            f"recorded, {len(out)} finished and kept; fix that and rerun the same command"
        )
    return out


class _Sweep:
    """The state of one ``run_sweep`` call: the pool, the claimed units in flight, retries."""

    def __init__(
        self,
        store: ResultStore,
        executor: Executor | None,
        jobs: int,
        *,
        retry_errors: bool,
        infra_retries: int,
        lease_s: float,
        unit_timeout_s: float | None,
    ) -> None:
        self.store = store
        self.own = executor is None
        self.jobs = jobs
        self.pool: Executor = executor or _pool(jobs)
        self.games = registered_targets()
        self.retry_errors = retry_errors
        self.infra_retries = infra_retries
        self.lease_s = lease_s
        self.timeout = unit_timeout_s
        self.owner = new_owner()
        self.running: dict[Future[dict[str, Any]], tuple[Unit, Executor, float]] = {}
        self.failures: dict[str, int] = {}
        self.skipped: list[Unit] = []
        self.stopped: tuple[Unit, Exception] | None = None  # the first environment problem

    def run(
        self,
        todo: list[Unit],
        out: SweepRecords,
        on_result: Callable[[Unit, dict[str, Any]], None] | None,
    ) -> None:
        queue = list(reversed(todo))
        renewed = time.monotonic()
        while queue or self.running:
            while queue and len(self.running) < self.jobs and self.stopped is None:
                self.submit(queue.pop())
            if self.stopped is not None:  # no new unit; those in flight finish and are kept
                for unit in queue:
                    self.store.release(unit.key, self.owner)  # a retried unit keeps its claim
                queue.clear()
            if not self.running:
                break
            finished, _ = wait(self.running, timeout=self.wait_s(), return_when=FIRST_COMPLETED)
            if time.monotonic() - renewed > _RENEW_SECONDS:
                keys = [u.key for u, _, _ in self.running.values()]
                self.store.renew(keys, self.owner, self.lease_s)
                renewed = time.monotonic()
            broken = False
            for fut in finished:
                unit, used, _ = self.running.pop(fut)
                try:
                    record = fut.result()
                except ENVIRONMENT_ERRORS as exc:  # no result: released, for a rerun
                    self.store.release(unit.key, self.owner)
                    self.stopped = self.stopped or (unit, exc)
                    continue
                except Exception as exc:  # run_unit never raises: this is the machine's failure
                    broken |= isinstance(exc, BrokenProcessPool) and used is self.pool
                    self.failed(unit, _infra_reason(exc), queue, out)
                    continue
                self.store.put(unit, record)
                self.store.release(unit.key, self.owner)
                out.append(record)
                if on_result is not None:
                    on_result(unit, record)
            if self.stop_overdue(out):
                broken = True
            if broken and self.own:  # every future of a broken pool fails: start a fresh one
                self.replace_pool()

    def submit(self, unit: Unit) -> None:
        if not self.store.claim(
            unit.key, self.owner, retry_errors=self.retry_errors, lease_s=self.lease_s
        ):
            self.skipped.append(unit)
            return
        try:
            fut = self.pool.submit(run_unit_in_worker, unit, self.games)
        except BrokenProcessPool:  # broke before we saw a failed future: replace it
            if not self.own:
                raise
            self.replace_pool()
            fut = self.pool.submit(run_unit_in_worker, unit, self.games)
        self.running[fut] = (unit, self.pool, time.monotonic())

    def failed(self, unit: Unit, why: str, queue: list[Unit], out: SweepRecords) -> None:
        """An infrastructure failure: try the unit again, or leave it unfinished (unrecorded)."""
        self.failures[unit.key] = self.failures.get(unit.key, 0) + 1
        if self.failures[unit.key] <= self.infra_retries:
            queue.append(unit)  # keeps its claim
        else:
            self.store.release(unit.key, self.owner)
            out.unfinished.append((unit, why))

    def wait_s(self) -> float:
        if self.timeout is None:
            return _RENEW_SECONDS
        first = min(started for _, _, started in self.running.values())
        return max(0.0, min(_RENEW_SECONDS, first + self.timeout - time.monotonic()))

    def stop_overdue(self, out: SweepRecords) -> bool:
        """Units past the timeout are left unfinished (not retried: they would time out again);
        True when the pool's workers were killed to stop them."""
        if self.timeout is None:
            return False
        now = time.monotonic()
        overdue = [f for f, (_, _, t0) in self.running.items() if now - t0 > self.timeout]
        for fut in overdue:
            unit, _, _ = self.running.pop(fut)
            fut.cancel()
            self.store.release(unit.key, self.owner)
            out.unfinished.append((unit, f"ran longer than the unit timeout of {self.timeout:g} s"))
        if not overdue or not self.own:
            return False
        for proc in list(getattr(self.pool, "_processes", {}).values()):
            proc.kill()  # the others in flight fail with BrokenProcessPool and are retried
        return True

    def replace_pool(self) -> None:
        self.pool.shutdown(wait=False, cancel_futures=True)
        self.pool = _pool(self.jobs)

    def close(self) -> None:
        for unit, _, _ in self.running.values():
            self.store.release(unit.key, self.owner)
        if self.own:
            self.pool.shutdown(cancel_futures=True)


def _waiting(store: ResultStore, units: list[Unit]) -> str:
    held = store.holders(u.key for u in units)
    owners = sorted({owner for owner, _ in held.values()})
    until = max((expires for _, expires in held.values()), default=time.time())
    when = time.strftime("%H:%M:%S", time.localtime(until))
    return (
        f"waiting for {len(units)} unit(s) another sweep is running ({', '.join(owners) or '?'}; "
        f"its claims hold until {when} unless renewed)"
    )


def _pool(jobs: int) -> ProcessPoolExecutor:
    return ProcessPoolExecutor(
        max_workers=jobs, initializer=_init_worker, initargs=(registered_targets(),)
    )


def check_workers_know(tasks: Iterable[str], own_pool: bool) -> None:
    """Refuse, before anything runs, tasks that workers in other processes cannot find: a
    game registered as a class defined in ``__main__`` or in a function reaches a forked
    local worker only, never a Dask worker or a spawned one."""
    import multiprocessing

    stranded = unimportable_tasks(list(dict.fromkeys(tasks)))
    if not stranded or (own_pool and multiprocessing.get_start_method() == "fork"):
        return
    spec = game_spec(stranded[0])
    raise SweepError(
        f"task {spec.name} was registered from {spec.target}, which worker processes cannot "
        "import; define the class in a module of its own and register it there (or by "
        "'module:Class'), or install it as an entry point of the group 'twolip.games'"
    )


def check_methods(methods: Iterable[str]) -> list[str]:
    """The method names (aliases read as their methods, :data:`~twolip.experiments.method_names.METHOD_ALIASES`),
    refused up front when one is unknown (``dsl:N``, ``lpp:N``:
    N in 1..MAX_PROGRAMS). A plug-in method (entry point group ``twolip.methods``) is known: it is loaded here, so one
    that cannot be imported is refused too."""
    names = [canonical_method(m) if isinstance(m, str) else m for m in methods]
    if not names:
        raise SweepError("expected at least one method")
    for name in names:
        try:
            known_method(name)
            check_budget(name)
        except InvalidSettingsError as exc:
            raise SweepError(str(exc)) from None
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


def check_generated(generated: int, seeds: int) -> None:
    """The generated instances per unit and the seeds of a sweep (:data:`twolip.bounds.BOUNDS`,
    as a unit's JSON takes them); every sweep's units are checked by this before any runs."""
    for name, value in (("seeds", seeds), ("generated", generated)):
        if not BOUNDS[name].accepts(value):
            raise SweepError(BOUNDS[name].message(name, value))


def check_scale(
    tasks: Iterable[str], scale: tuple[float, float] | None, generated: int
) -> tuple[float, float] | None:
    """The generated instances' ``scale``, refused up front (an InvalidSettingsError naming the
    task) where a task cannot draw boards of that size, or where no instance is generated."""
    from twolip.games import get_game

    if scale is None:
        return None
    if generated <= 0:
        raise SweepError(
            f"a scale ({scale[0]:g}, {scale[1]:g}) sizes the generated instances, but none are "
            "generated; expected generated > 0 (--generated N) with it"
        )
    for task in dict.fromkeys(tasks):
        get_game(task).side_range(scale)
    return scale


def grid_units(
    tasks: Iterable[str],
    methods: Iterable[str],
    demos: Iterable[int],
    seeds: int,
    *,
    generated: int,
    options: dict[str, Any] | None = None,
    scale: tuple[float, float] | None = None,
) -> list[Unit]:
    """The full product, ordered so the slowest tasks start early; bad methods, counts or
    scales are refused here, before any unit runs. ``scale`` sizes the generated instances
    (None: the generator's own sizes)."""
    tasks = check_distinct("task", tasks)
    methods = list(methods)
    if methods:
        check_methods(methods)
    counts = check_demo_counts(demos)
    check_generated(generated, seeds)
    check_scale(tasks, scale, generated)
    opts = tuple(sorted((options or {}).items()))
    return [
        Unit(task, method, n, s, generated=generated, options=opts, scale=scale)
        for task in tasks
        for method in methods
        for n in counts
        for s in range(seeds)
    ]
