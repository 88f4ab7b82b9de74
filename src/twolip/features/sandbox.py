"""Running untrusted feature source: a static check, then worker processes with hard limits.

A source feature is Python of the form ``def f(s, a): ... return <bool>`` written by an LLM or a
user. ``s`` is the grid (a read-only 2-D numpy object array of token strings, row 0 at the top;
``s[r][c]``, ``s[r, c]``, ``len(s)``, ``s.shape`` all work) and ``a`` is the click ``(row, col)`` as
a tuple of ints. Besides its own locals a feature sees only:

* the builtins in :data:`~twolip.features.sandbox_worker.SAFE_BUILTIN_NAMES` and the exception
  classes in :data:`~twolip.features.sandbox_worker.SAFE_EXCEPTION_NAMES`;
* three helpers: ``out_of_bounds(r, c, s)`` (True when the cell is off the grid),
  ``neighbors4(r, c, s)`` and ``neighbors8(r, c, s)`` (lists of on-grid neighbour cells);
* attributes named in :data:`~twolip.features.sandbox_worker.SAFE_ATTRIBUTES` (read only).

A source *policy* (:meth:`FeatureSandbox.call_policy`, for the CAP+Demo baseline) is
``def policy(s): ... return (row, col)`` under the same rules and limits; what it returns must
be a pair of ints on the grid.

Two layers keep it contained. The static check (:mod:`twolip.features.source_check`) refuses,
before anything runs, every construct that could reach the interpreter's internals. What passes
runs in a worker process (:mod:`twolip.features.sandbox_worker`, started by
:mod:`twolip.features.workers`, driven by :mod:`twolip.features.dispatch`) under an
address-space limit, a per-feature CPU limit, no file writes (``RLIMIT_FSIZE`` 0), no child
processes, a lowered recursion limit, restricted builtins and a fresh empty working directory;
the parent kills a worker whose feature overruns its wall-clock budget and starts a new one.
Results come back as raw bytes and JSON, never as objects.

Known limits: the static check is the real barrier (rlimits do not stop reading files or opening
sockets if a feature ever escaped to ``os``; there is no seccomp or namespace isolation); a
feature may recurse at most :data:`~twolip.features.sandbox_worker.RECURSION_LIMIT` frames; the
limits are Linux rlimits (``/proc`` is read for the worker's footprint); the grid a feature sees is
read-only but attributes are checked by name, not by the type of the object they are read from.
"""

from __future__ import annotations

import json
import os
import pickle
import selectors
import struct
import threading
import time
import weakref
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from twolip.errors import InvalidSettingsError, SandboxError
from twolip.features.batches import Batch, as_grid, check_sources, frame, pack, prepare_batch
from twolip.features.dispatch import Call, CostTable, Dispatch, Result
from twolip.features.source_check import check_policy_source, check_source
from twolip.features.workers import SandboxLimits, Worker, WorkerPool, death_reason


@dataclass
class FeatureOutcome:
    """One feature's values over the requested pairs, or why it was rejected."""

    values: npt.NDArray[np.bool_] | None
    error: str | None


class FeatureSandbox:
    """Evaluates untrusted source features in worker processes (see the module docstring).

    Workers start on first use and stay alive between calls; use the sandbox as a context manager
    or call :meth:`close`. Each call sends its states to each worker once, then shares the
    features out among them; a worker that dies or overruns is replaced at once, so one feature
    never costs the others their results. Calls are serialised by a lock.
    """

    def __init__(self, limits: SandboxLimits | None = None, workers: int = 2) -> None:
        if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
            raise InvalidSettingsError(f"workers must be a positive integer, got {workers!r}")
        limits = limits if limits is not None else SandboxLimits()
        self.limits = limits
        self.workers = workers
        self._pool = WorkerPool(limits)
        self._lock = threading.Lock()
        self._closed = False
        self._costs = CostTable()
        self._finalizer = weakref.finalize(self, self._pool.shutdown)

    # -------------------------------------------------------------------------- lifecycle
    def __enter__(self) -> FeatureSandbox:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        """Stop the workers and remove their directory; the sandbox cannot be used afterwards."""
        with self._lock:
            self._closed = True
            self._finalizer()

    def start(self) -> None:
        """Start every worker now and wait until they are ready (else the first call waits)."""
        with self._lock:
            self._check_open()
            self._pool.reap()
            while len(self._pool.procs) < self.workers:
                self._pool.spawn()
            self._loop(list(self._pool.procs), None)

    @property
    def worker_pids(self) -> list[int]:
        """Process ids of the live workers (for monitoring and tests)."""
        return [w.proc.pid for w in self._pool.procs if w.proc.poll() is None]

    def _check_open(self) -> None:
        if self._closed:
            raise SandboxError("the sandbox is closed; create a new FeatureSandbox")

    # -------------------------------------------------------------------------- evaluation
    def evaluate(
        self,
        sources: Sequence[str],
        states: Sequence[np.ndarray],
        actions: Sequence[np.ndarray],
    ) -> list[FeatureOutcome]:
        """Each feature's values on ``(states[i], actions[i][j])``, concatenated over ``i``.

        Errors of a feature end up in its outcome; only bad arguments raise.
        """
        self._check_open()
        check_sources(sources)
        return self._evaluate(sources, prepare_batch(states, actions))

    def evaluate_grid(self, sources: Sequence[str], grid: np.ndarray) -> list[FeatureOutcome]:
        """Each feature on a click on every cell of ``grid``; values have the grid's shape."""
        self._check_open()
        check_sources(sources)
        g = as_grid(grid, "grid")
        h, w = g.shape
        cells = np.indices((h, w), dtype=np.int32).reshape(2, -1).T
        batch = pack([g], np.array([[h, w]], dtype=np.int64), cells, np.array([h * w]))
        outcomes = self._evaluate(sources, batch)
        for out in outcomes:
            if out.values is not None:
                out.values = out.values.reshape(h, w)
        return outcomes

    def call_policy(
        self, source: str, grid: np.ndarray
    ) -> tuple[tuple[int, int] | None, str | None]:
        """The cell ``policy(grid)`` returns, or None and why: refused by
        :func:`check_policy_source`, raised, timed out, not a pair of ints, or off the grid.

        The policy runs in one worker under the features' limits (``wall_seconds_per_feature``
        per call); the worker keeps it defined, so each step of an episode is one round trip.
        Only bad arguments raise.
        """
        self._check_open()
        if not isinstance(source, str):
            raise InvalidSettingsError(f"source must be a str, got {type(source).__name__}")
        g = as_grid(grid, "grid")
        check = check_policy_source(source, self.limits.max_source_chars)
        if not check.ok:
            return None, check.reason
        h, w = g.shape
        packed = pack(
            [g],
            np.array([[h, w]], dtype=np.int64),
            np.zeros((0, 2), np.int32),
            np.zeros(1, np.int64),
        )
        body = ("policy", source, str(check.function_name), packed.vocab, packed.codes, (h, w))
        payload = frame(pickle.dumps(body, protocol=5))
        with self._lock:
            self._check_open()
            self._pool.reap()
            worker = next((p for p in self._pool.procs if p.ready), None)
            if worker is None:
                worker = self._pool.procs[0] if self._pool.procs else self._pool.spawn()
                self._loop([worker], None)
            return self._ask_policy(worker, payload, (h, w))

    def _ask_policy(
        self, w: Worker, payload: bytes, shape: tuple[int, int]
    ) -> tuple[tuple[int, int] | None, str | None]:
        """One policy exchange with ``w``; a worker that overruns, dies or garbles is killed (the
        next call starts another)."""
        wall = self.limits.wall_seconds_per_feature
        if not w.send(payload):
            reason = death_reason(w, self.limits)
            self._pool.discard(w)
            return None, reason
        deadline = time.monotonic() + wall
        sel = selectors.DefaultSelector()
        try:
            sel.register(w.fd, selectors.EVENT_READ)
            while True:
                if len(w.buf) >= 8:
                    head_len, body_len = struct.unpack(">II", w.buf[:8])
                    if head_len > 65536 or body_len:
                        self._pool.discard(w)
                        return None, "worker broke the protocol"
                    if len(w.buf) >= 8 + head_len:
                        break
                left = deadline - time.monotonic()
                if left <= 0:
                    self._pool.discard(w)
                    return None, f"timed out after {wall:g} s"
                if not sel.select(left):
                    continue
                try:
                    data = os.read(w.fd, 1 << 16)
                except OSError:
                    data = b""
                if not data:
                    reason = death_reason(w, self.limits)
                    self._pool.discard(w)
                    return None, reason
                w.buf += data
        except BaseException:
            self._pool.discard(w)  # interrupted mid-exchange: out of step
            raise
        finally:
            sel.close()
        try:
            header = json.loads(bytes(w.buf[8 : 8 + head_len]))
        except ValueError:
            header = None
        del w.buf[: 8 + head_len]
        return self._policy_answer(w, header, shape)

    def _policy_answer(
        self, w: Worker, header: Any, shape: tuple[int, int]
    ) -> tuple[tuple[int, int] | None, str | None]:
        """Check the worker's answer again here, where nothing untrusted runs."""
        if isinstance(header, dict) and header.get("t") == "perr":
            return None, str(header.get("error"))[:500]
        if isinstance(header, dict) and header.get("t") == "act":
            r, c = header.get("r"), header.get("c")
            if type(r) is int and type(c) is int and 0 <= r < shape[0] and 0 <= c < shape[1]:
                return (r, c), None
        self._pool.discard(w)
        return None, "worker broke the protocol"

    def _evaluate(self, sources: Sequence[str], batch: Batch) -> list[FeatureOutcome]:
        outcomes: list[FeatureOutcome | None] = [None] * len(sources)
        where: dict[str, list[int]] = {}
        jobs: list[tuple[str, str]] = []
        for idx, src in enumerate(sources):
            check = check_source(src, self.limits.max_source_chars)
            if not check.ok:
                outcomes[idx] = FeatureOutcome(None, check.reason)
            elif src in where:
                where[src].append(idx)
            else:
                where[src] = [idx]
                jobs.append((src, str(check.function_name)))
        results: list[Result] = []
        if jobs and batch.total == 0:
            results = [(np.zeros(0, dtype=bool), None)] * len(jobs)
        elif jobs:
            call = Call(jobs, batch)
            with self._lock:
                self._check_open()
                self._pool.reap()
                need = min(self.workers, len(jobs))
                while len(self._pool.procs) < need:
                    self._pool.spawn()
                ready_first = sorted(self._pool.procs, key=lambda w: not w.ready)
                self._loop(ready_first[:need], call)
            results = call.results
        for (src, _), (values, error) in zip(jobs, results, strict=True):
            for k, idx in enumerate(where[src]):
                copy = values if values is None or k == 0 else values.copy()
                outcomes[idx] = FeatureOutcome(copy, error)
        return [out or FeatureOutcome(None, "not evaluated") for out in outcomes]

    # -------------------------------------------------------------------------- event loop
    def _loop(self, active: list[Worker], call: Call | None) -> None:
        """Drive the ``active`` workers until ``call`` is done (without a call: until ready)."""
        loop = Dispatch(self._pool, self.workers, self._costs, list(active), call)
        try:
            loop.run()
        finally:
            loop.sel.close()
            for w in loop.active:
                if w.inflight or w.buf:  # interrupted mid-exchange: out of step, replace it
                    self._pool.discard(w)
