"""At most N requests in flight to one LLM endpoint, across every process that shares a folder.

A sweep's workers are separate processes (a process pool, Dask workers); each has its own
client, so a per-client limit cannot keep the endpoint under its rate limit. The limit here is
a set of N slot files per endpoint (keyed by a digest of its base URL) under
``<cache folder>/llm-slots/``: a request holds an exclusive ``flock`` on one slot while it is in
flight. The kernel drops the lock when its holder dies, so a killed worker never leaks a slot.
All workers of one machine share the limit; workers on several machines share it when the
folder is on a file system with working ``flock`` (local disks do; some network file systems
do not), which is why the folder is a setting (``LLMConfig.slots_dir``). Inside a Dask worker
the limit is instead a ``distributed.Semaphore`` named after the endpoint, held through the
scheduler, so it spans every machine of the cluster (:func:`dask_semaphore`).
"""

from __future__ import annotations

import hashlib
import os
import time
from collections.abc import Callable, Iterator
from contextlib import AbstractContextManager, contextmanager
from functools import cache
from pathlib import Path
from typing import Any

from twolip.errors import LLMConfigError, TwolipError

try:
    import fcntl
except ImportError:  # pragma: no cover - Windows: no flock; the limit is then per process only
    fcntl = None  # type: ignore[assignment]


class EndpointLimitError(TwolipError, ValueError):
    """A bad limit (not a positive number of concurrent requests)."""


class EndpointLimiter:
    """``with limiter.slot(): send()`` waits until fewer than ``limit`` requests are in flight."""

    def __init__(
        self,
        base_url: str,
        limit: int,
        folder: Path,
        *,
        poll_s: float = 0.05,
        sleep: Callable[[float], None] = time.sleep,
    ) -> None:
        if isinstance(limit, bool) or not isinstance(limit, int) or limit < 1:
            raise EndpointLimitError(
                f"expected a positive number of concurrent requests (--max-concurrent N), "
                f"got {limit!r}"
            )
        self.base_url = base_url
        self.limit = limit
        self.folder = folder / endpoint_key(base_url)
        self.poll_s = poll_s
        self._sleep = sleep

    def _try(self, index: int) -> int | None:
        """The open, locked slot file ``index``, or None when another holder has it."""
        path = self.folder / f"slot-{index}.lock"
        fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o600)
        if fcntl is None:  # pragma: no cover
            return fd
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            return None
        return fd

    def _unusable(self, exc: OSError) -> LLMConfigError:
        return LLMConfigError(
            f"cannot use {self.folder} as the folder of --max-concurrent's slot files: {exc}; "
            "expected a writable folder (it is made beside the LLM cache, llm-slots); make it "
            "writable or remove what is in the way, or set LLMConfig.slots_dir elsewhere"
        )

    @contextmanager
    def slot(self) -> Iterator[int]:
        """Hold one of the endpoint's slots (its index) for the duration of the block."""
        try:
            self.folder.mkdir(parents=True, exist_ok=True)
            (self.folder / "endpoint.txt").write_text(self.base_url + "\n")
        except OSError as exc:
            raise self._unusable(exc) from exc
        while True:
            for index in range(self.limit):
                try:
                    fd = self._try(index)
                except OSError as exc:
                    raise self._unusable(exc) from exc
                if fd is not None:
                    try:
                        yield index
                    finally:
                        os.close(fd)  # closing the descriptor releases the lock
                    return
            self._sleep(self.poll_s)


def endpoint_key(base_url: str) -> str:
    """A short, file- and name-safe key of an endpoint."""
    return hashlib.sha256(base_url.encode()).hexdigest()[:16]


@cache
def _semaphore(name: str, limit: int) -> Any:
    from distributed import Semaphore

    return Semaphore(max_leases=limit, name=name)


def dask_semaphore(base_url: str, limit: int) -> AbstractContextManager[Any] | None:
    """The cluster-wide limit of ``base_url`` when this code runs in a Dask worker, else None
    (not a worker, or Dask not installed). One semaphore per endpoint and limit per process."""
    try:
        from distributed import get_worker
    except ImportError:
        return None
    try:
        get_worker()
    except ValueError:  # not inside a Dask task
        return None
    cm: AbstractContextManager[Any] = _semaphore(
        f"twolip-llm-{endpoint_key(base_url)}-{limit}", limit
    )
    return cm
