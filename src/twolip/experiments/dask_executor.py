"""Sweeps past one machine: units on a Dask distributed cluster (optional extra ``twolip[dask]``).

:func:`open_executor` hands :func:`twolip.experiments.sweep.run_sweep` a
``concurrent.futures.Executor``: none for the local process pool, or a Dask client's executor,
on the cluster at ``scheduler`` (``tcp://host:8786``; the same code runs on SLURM through
dask-jobqueue or on Kubernetes) or, with no address, on a ``LocalCluster`` of ``jobs`` worker
processes. Workers only compute records: the driver writes every record to the store, so a
sweep is resumable exactly as with the local pool. Workers must be able to import ``twolip``
and every plug-in method (see :mod:`twolip.experiments.methods`).
"""

from __future__ import annotations

from collections.abc import Iterator
from concurrent.futures import Executor
from contextlib import contextmanager
from typing import Any, Literal

from twolip.errors import TwolipError
from twolip.progress import log

ExecutorKind = Literal["local", "dask"]
EXECUTORS: tuple[str, ...] = ("local", "dask")

INSTALL_HINT = "pip install 'twolip[dask]' (or pip install 'dask[distributed]')"

WORKER_ENV = {"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
"""One BLAS / torch thread per worker process: the cluster already uses every core."""


class DaskUnavailableError(TwolipError, ImportError):
    """``--executor dask`` without Dask distributed installed."""


class SchedulerError(TwolipError, ConnectionError):
    """No Dask scheduler answered at the given address."""


def _distributed() -> Any:
    try:
        import distributed
    except ImportError:
        raise DaskUnavailableError(
            f"--executor dask needs Dask distributed, which is not installed; install it with "
            f"{INSTALL_HINT}, or use --executor local"
        ) from None
    return distributed


def check_executor(kind: str, scheduler: str | None) -> None:
    """Refuse an executor choice that cannot work, before anything is set up."""
    if kind not in EXECUTORS:
        raise TwolipError(f"unknown executor {kind!r}: expected one of {', '.join(EXECUTORS)}")
    if kind == "local" and scheduler is not None:
        raise TwolipError(
            f"--scheduler {scheduler} is only used with --executor dask; add --executor dask "
            "or drop --scheduler"
        )
    if scheduler is not None:
        _check_address(scheduler)


def _bad_address(scheduler: str, exc: Exception) -> SchedulerError:
    return SchedulerError(
        f"--scheduler {scheduler!r} is not a Dask scheduler address ({exc}); expected one such "
        "as tcp://host:8786 or tcp://[::1]:8786, or leave out --scheduler for a local cluster"
    )


def _check_address(scheduler: str) -> None:
    """Refuse a malformed address up front: a Client given one fails with a ValueError only
    after starting its event-loop thread, which outlives it."""
    try:
        from distributed.comm import get_address_host_port, parse_address
    except ImportError:
        return  # open_executor says how to install it
    try:
        if parse_address(scheduler)[0] != "inproc":  # an in-process address has no port
            get_address_host_port(scheduler)
    except ValueError as exc:  # "missing port number", "unknown address scheme"...
        raise _bad_address(scheduler, exc) from None


def check_scheduler_answers(scheduler: str, connect_timeout: str = "20s") -> None:
    """Connect to the Dask scheduler at ``scheduler`` and leave again: a sweep asks this before
    it creates its results folder, so a wrong address leaves nothing behind."""
    check_executor("dask", scheduler)
    _client(_distributed(), scheduler, scheduler, connect_timeout).close()


def _client(distributed: Any, address: Any, scheduler: str | None, connect_timeout: str) -> Any:
    """A ``distributed.Client`` of ``address``; the user's ``scheduler`` address refused with a
    message when it is malformed or nothing answers there."""
    try:
        return distributed.Client(address, timeout=connect_timeout)
    except ValueError as exc:  # one the address check let through (inproc://...)
        if scheduler is None:  # a local cluster's own address: not the user's input
            raise
        raise _bad_address(str(scheduler), exc) from None
    except (OSError, TimeoutError) as exc:
        if scheduler is None:
            raise
        raise SchedulerError(
            f"no Dask scheduler answered at {scheduler}: {exc}; expected the address of a "
            "running scheduler such as tcp://host:8786 (start one with `dask scheduler` and "
            "workers with `dask worker ADDRESS`), or leave out --scheduler for a local cluster"
        ) from None


@contextmanager
def open_executor(
    kind: str,
    *,
    scheduler: str | None = None,
    jobs: int = 2,
    processes: bool = True,
    connect_timeout: str = "20s",
    dashboard_address: str = ":8787",
) -> Iterator[Executor | None]:
    """The executor a sweep runs on, closed (with its local cluster) on the way out.

    ``local`` yields None (``run_sweep`` makes its own process pool). ``dask`` connects to
    ``scheduler`` or starts a ``LocalCluster`` with ``jobs`` single-threaded workers
    (``processes=False``: threads in this process, for tests).
    """
    check_executor(kind, scheduler)
    if kind == "local":
        yield None
        return
    distributed = _distributed()
    import dask

    cluster = None
    with dask.config.set({"distributed.worker.daemon": False}):
        # Units start processes of their own (the feature sandbox), which daemonic workers may
        # not; a remote cluster needs the same setting (DASK_DISTRIBUTED__WORKER__DAEMON=False).
        if scheduler is None:
            extra = {"env": WORKER_ENV} if processes else {}  # threads share this process
            cluster = distributed.LocalCluster(
                n_workers=jobs,
                threads_per_worker=1,
                processes=processes,
                dashboard_address=dashboard_address,
                **extra,
            )
            address = cluster
        else:
            address = scheduler
        try:
            client = _client(distributed, address, scheduler, connect_timeout)
        except BaseException:
            if cluster is not None:
                cluster.close()
            raise
    if cluster is not None:
        log.info("Dask dashboard: %s", cluster.dashboard_link)
    try:
        # pure=False: every submission runs (Dask would otherwise merge identical calls).
        yield client.get_executor(pure=False)
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


def describe(kind: str, scheduler: str | None, jobs: int) -> str:
    """Where the units run, for the progress line."""
    plural = "" if jobs == 1 else "es"
    if kind == "local":
        return f"the local process pool ({jobs} process{plural})"
    if scheduler is None:
        return f"a local Dask cluster ({jobs} worker{'' if jobs == 1 else 's'})"
    return f"the Dask cluster at {scheduler}"
