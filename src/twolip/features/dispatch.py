"""The parent's side of the worker protocol for one evaluate call: share the features out among
the workers, select on their pipes, watch each feature's wall clock, replace a worker that dies.
"""

from __future__ import annotations

import json
import logging
import os
import pickle
import selectors
import struct
import time
from collections import deque
from typing import Any

import numpy as np
import numpy.typing as npt

from twolip.errors import SandboxError
from twolip.features.batches import Batch, frame
from twolip.features.workers import (
    START_RETRIES,
    STARTUP_SECONDS,
    Worker,
    WorkerPool,
    death_reason,
)

_DISPATCH_SECONDS = 1e-4
"""Rough fixed cost of one feature in a worker (define it, answer), for splitting work."""

Result = tuple[npt.NDArray[np.bool_] | None, str | None]

log = logging.getLogger(__name__)


class Call:
    """One evaluate call: the features still to hand out and the results so far."""

    def __init__(self, jobs: list[tuple[str, str]], batch: Batch) -> None:
        self.jobs = jobs
        self.payload = batch.payload()
        self.total = batch.total
        self.pending = deque(range(len(jobs)))
        self.results: list[Result] = [(None, "not evaluated")] * len(jobs)
        self.remaining = len(jobs)
        self.deadline = float("inf")  # set when the call starts running


class CostTable:
    """Seconds per (state, action) pair of each source seen, to split later calls evenly."""

    def __init__(self) -> None:
        self._costs: dict[str, float] = {}

    def get(self, source: str) -> float | None:
        return self._costs.get(source)

    def record(self, source: str, seconds: Any, pairs: int) -> None:
        if isinstance(seconds, int | float) and seconds >= 0:
            if len(self._costs) > 10_000:
                self._costs.clear()
            self._costs[source] = float(seconds) / max(1, pairs)


class Dispatch:
    """The parent's side of the protocol for one call: select, dispatch, watch the clock."""

    def __init__(
        self,
        pool: WorkerPool,
        workers: int,
        costs: CostTable,
        active: list[Worker],
        call: Call | None,
    ) -> None:
        self.pool = pool
        self.limits = pool.limits
        self.workers = workers
        self.costs = costs
        self.active = active
        self.call = call
        self.sel = selectors.DefaultSelector()
        for w in active:
            self.sel.register(w.fd, selectors.EVENT_READ, w)

    def done(self) -> bool:
        if self.call is None:
            return all(w.ready for w in self.active)
        return self.call.remaining == 0

    def run(self) -> None:
        if self.call is not None:
            self.call.deadline = time.monotonic() + self.limits.wall_seconds_per_call
            for w in list(self.active):
                if w.ready:
                    self.begin(w)
        while not self.done():
            if self.call is not None and time.monotonic() >= self.call.deadline:
                self.spend_budget(self.call)
                return
            if not self.active:
                raise SandboxError("no sandbox worker is left to run the features")
            now = time.monotonic()
            wake = min((self.wake_time(w) for w in self.active), default=now + 1.0)
            if self.call is not None:
                wake = min(wake, self.call.deadline)
            for key, _ in self.sel.select(min(max(0.0, wake - now), 1.0)):
                if key.data in self.active:
                    self.on_readable(key.data)
            now = time.monotonic()
            for w in list(self.active):
                if w.inflight and now >= w.deadline:
                    wall = self.limits.wall_seconds_per_feature
                    self.retire(w, f"timed out after {wall:g} s")
                elif not w.ready and now >= w.started + STARTUP_SECONDS:
                    self.fail(w, f"a sandbox worker did not start within {STARTUP_SECONDS:g} s")

    def spend_budget(self, call: Call) -> None:
        """The call's time is up: stop the features in flight, fail the queued ones (with
        another reason: they never ran, so they say nothing about their own cost)."""
        budget = (
            f"the sandbox budget of {self.limits.wall_seconds_per_call:g} s for this batch of "
            "features was spent (SandboxLimits.wall_seconds_per_call)"
        )
        for w in [w for w in self.active if w.inflight]:
            self.retire(w, f"stopped while running: {budget}")
        while call.pending:
            call.results[call.pending.popleft()] = (None, f"not started: {budget}")
            call.remaining -= 1

    @staticmethod
    def wake_time(w: Worker) -> float:
        if not w.ready:
            return w.started + STARTUP_SECONDS
        return w.deadline if w.inflight else float("inf")

    # ------------------------------------------------------------------ dispatch
    def begin(self, w: Worker) -> None:
        """Give a ready worker this call's states and its first features, in one write."""
        if self.call is not None:
            self.dispatch(w, self.call.payload)

    def dispatch(self, w: Worker, prefix: bytes = b"") -> None:
        """Hand an idle worker its next share of the features still pending."""
        call = self.call
        if call is None or w.inflight:
            return
        chunk = self.share(call)
        if not chunk and not prefix:
            return
        w.inflight.extend(chunk)
        w.deadline = time.monotonic() + self.limits.wall_seconds_per_feature
        msg = frame(pickle.dumps(("features", [(j, *call.jobs[j]) for j in chunk]), protocol=5))
        if not w.send(prefix + msg):
            self.retire(w, self.death_reason(w))

    def share(self, call: Call) -> list[int]:
        """The next features for one worker.

        When the cost of every pending feature is known from earlier calls (the test-time case:
        the same features on one state after another), a fair share of the estimated time, so
        each worker needs about one round trip; otherwise a shrinking share (guided scheduling),
        which balances features of unknown cost.
        """
        pending = call.pending
        costs = [self.costs.get(call.jobs[j][0]) for j in pending]
        if any(c is None for c in costs):
            n = -(-len(pending) // (2 * max(1, len(self.active))))
        else:
            idle = max(1, sum(1 for w in self.active if not w.inflight))
            est = [_DISPATCH_SECONDS + c * call.total for c in costs if c is not None]
            fair, n, acc = sum(est) / idle, 0, 0.0
            while n < len(est) and (acc < fair * 0.999 or n == 0):
                acc += est[n]
                n += 1
        return [pending.popleft() for _ in range(min(n, len(pending)))]

    # ------------------------------------------------------------------ receiving
    def on_readable(self, w: Worker) -> None:
        try:
            data = os.read(w.fd, 1 << 20)
        except OSError:
            data = b""
        if not data:
            reason = self.death_reason(w)
            if not w.ready:
                self.fail(w, f"a sandbox worker exited before it was ready: {reason}")
            else:
                self.retire(w, reason)
            return
        w.buf += data
        limit = self.call.total if self.call is not None else 0
        while len(w.buf) >= 8 and w in self.active:
            head_len, body_len = struct.unpack(">II", w.buf[:8])
            if head_len > 65536 or body_len > limit:
                self.retire(w, "worker broke the protocol")
                return
            end = 8 + head_len + body_len
            if len(w.buf) < end:
                return
            try:
                header = json.loads(bytes(w.buf[8 : 8 + head_len]))
            except ValueError:
                header = None
            body = bytes(w.buf[8 + head_len : end])
            del w.buf[:end]
            if not self.on_message(w, header, body):
                self.retire(w, "worker broke the protocol")

    def on_message(self, w: Worker, header: Any, body: bytes) -> bool:
        """Handle one message; False when it makes no sense (the worker is then replaced)."""
        if not isinstance(header, dict):
            return False
        kind = header.get("t")
        if kind == "fatal" and not w.ready:
            self.fail(w, f"a sandbox worker failed to start: {header.get('error')}")
            return True
        if kind == "ready" and not w.ready:
            w.ready = True
            self.pool.failed_starts = 0
            if self.call is not None:
                self.begin(w)
            return True
        call = self.call
        if call is None or not w.inflight or header.get("i") != w.inflight[0]:
            return False
        if kind == "ok" and len(body) == call.total:
            values = np.frombuffer(body, dtype=np.uint8).astype(bool)
            call.results[w.inflight[0]] = (values, None)
            self.costs.record(call.jobs[w.inflight[0]][0], header.get("dt"), call.total)
        elif kind == "err":
            call.results[w.inflight[0]] = (None, str(header.get("error"))[:500])
        else:
            return False
        w.inflight.popleft()
        call.remaining -= 1
        w.deadline = time.monotonic() + self.limits.wall_seconds_per_feature
        self.dispatch(w)
        return True

    # ------------------------------------------------------------------ failures
    def retire(self, w: Worker, reason: str) -> None:
        """Kill ``w``; its current feature fails with ``reason``, the features queued behind it
        go back to the queue, and a replacement starts."""
        if w in self.active:
            self.active.remove(w)
            self.sel.unregister(w.fd)
        self.pool.discard(w)
        call = self.call
        if call is None:
            return
        if w.inflight:
            call.results[w.inflight.popleft()] = (None, reason)
            call.remaining -= 1
            call.pending.extendleft(reversed(w.inflight))
            w.inflight.clear()
        self.replace()

    def replace(self) -> None:
        """Start a worker in place of one that is gone, now, even if only the next call needs
        it."""
        if len(self.pool.procs) < self.workers:
            new = self.pool.spawn()
            self.active.append(new)
            self.sel.register(new.fd, selectors.EVENT_READ, new)

    def fail(self, w: Worker, message: str) -> None:
        """A worker that died or gave up while starting: replaced, as a running one is, up to
        :data:`START_RETRIES` times in a row (a worker killed from outside, or by a passing
        memory squeeze); past that, the sandbox cannot start workers at all."""
        if w in self.active:
            self.active.remove(w)
            self.sel.unregister(w.fd)
        self.pool.discard(w)
        self.pool.failed_starts += 1
        if self.pool.failed_starts > START_RETRIES:
            raise SandboxError(
                f"{message} (and {START_RETRIES} replacements before it did not start either)"
            )
        log.warning("%s; starting another", message)
        self.replace()

    def death_reason(self, w: Worker) -> str:
        return death_reason(w, self.limits)
