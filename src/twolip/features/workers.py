"""The sandbox's worker processes: their limits, how one is started and stopped, and why one
died. The protocol spoken with them lives in :mod:`twolip.features.dispatch`."""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from collections import deque
from dataclasses import dataclass, field
from pathlib import Path

from twolip.errors import InvalidSettingsError, SandboxError
from twolip.features.source_check import MAX_SOURCE_CHARS

STARTUP_SECONDS = 60.0
"""How long a new worker may take to import numpy and report ready before it is replaced."""
START_RETRIES = 3
"""How many workers in a row may fail to start (die, or not report ready in time) and be
replaced before the sandbox gives up: more than that is no passing accident."""


@dataclass(frozen=True)
class SandboxLimits:
    """Resource limits of the workers.

    ``memory_mb`` caps a worker's address space (numpy alone takes about 100 MB of it);
    ``wall_seconds_per_feature`` is what one feature may take per evaluate call, enforced by the
    parent; ``cpu_seconds`` is a kernel-enforced backstop per feature per call (``RLIMIT_CPU``,
    whole seconds, so it fires between ``cpu_seconds`` and ``cpu_seconds + 1``).
    """

    memory_mb: int = 512
    cpu_seconds: float = 10.0
    wall_seconds_per_feature: float = 2.0
    max_source_chars: int = MAX_SOURCE_CHARS
    wall_seconds_per_call: float = 120.0
    """The whole of one evaluate call (a round's new features): past it the features still
    running or queued fail with "sandbox budget spent", so 400 looping features cannot take
    400 x ``wall_seconds_per_feature``."""

    def __post_init__(self) -> None:
        if int(self.memory_mb) != self.memory_mb or self.memory_mb < 64:
            raise InvalidSettingsError(
                f"memory_mb must be an integer >= 64, got {self.memory_mb!r}"
            )
        for name in (
            "cpu_seconds",
            "wall_seconds_per_feature",
            "max_source_chars",
            "wall_seconds_per_call",
        ):
            value = getattr(self, name)
            if not value > 0:
                raise InvalidSettingsError(f"{name} must be > 0, got {value!r}")


@dataclass(eq=False)
class Worker:
    """A worker process as the parent sees it."""

    proc: subprocess.Popen[bytes]
    fd: int
    started: float
    buf: bytearray = field(default_factory=bytearray)
    ready: bool = False
    inflight: deque[int] = field(default_factory=deque)
    """Features sent and not yet answered, in the order the worker runs them."""
    deadline: float = float("inf")
    """When the first of ``inflight`` overruns its wall-clock budget."""

    def send(self, data: bytes) -> bool:
        """Write to the worker; False when it is gone."""
        pipe = self.proc.stdin
        if pipe is None:
            return False
        try:
            pipe.write(data)
            pipe.flush()
        except (OSError, ValueError):
            return False
        return True

    def kill(self) -> int:
        """Stop the process now; its exit status."""
        if self.proc.poll() is None:
            self.proc.kill()
        for pipe in (self.proc.stdin, self.proc.stdout):
            if pipe is not None:
                with contextlib.suppress(OSError):
                    pipe.close()
        return self.proc.wait()


class WorkerPool:
    """The workers and their working directory (apart from the sandbox, for its finalizer)."""

    def __init__(self, limits: SandboxLimits) -> None:
        self.limits = limits
        self.procs: list[Worker] = []
        self.tmpdir: str | None = None
        self.failed_starts = 0
        """Workers that failed to start since one last started (see ``START_RETRIES``)."""

    def spawn(self) -> Worker:
        if self.tmpdir is None:
            self.tmpdir = tempfile.mkdtemp(prefix="twolip-sandbox-")
        # no secrets from the environment, just what finding python and numpy may need
        keep = ("PATH", "PYTHONPATH", "PYTHONHOME", "LD_LIBRARY_PATH", "LANG", "LC_ALL")
        env = {k: os.environ[k] for k in keep if k in os.environ}
        env.update(
            OPENBLAS_NUM_THREADS="1",
            OMP_NUM_THREADS="1",
            MKL_NUM_THREADS="1",
            PYTHONDONTWRITEBYTECODE="1",
            PYTHONHASHSEED="0",  # a feature iterating a set of strings answers alike in every worker
            TMPDIR=self.tmpdir,
        )
        config = {"memory_mb": self.limits.memory_mb, "cpu_seconds": self.limits.cpu_seconds}
        script = str(Path(__file__).with_name("sandbox_worker.py"))
        try:
            proc = subprocess.Popen(
                [sys.executable, "-P", "-B", script, json.dumps(config)],
                stdin=subprocess.PIPE,
                stdout=subprocess.PIPE,
                stderr=subprocess.DEVNULL,
                cwd=self.tmpdir,
                env=env,
                close_fds=True,
            )
        except OSError as exc:
            raise SandboxError(f"cannot start a sandbox worker: {exc}") from exc
        if proc.stdout is None:  # pragma: no cover - PIPE always gives one
            raise SandboxError("could not connect to a sandbox worker")
        worker = Worker(proc, proc.stdout.fileno(), time.monotonic())
        self.procs.append(worker)
        return worker

    def discard(self, worker: Worker) -> int:
        if worker in self.procs:
            self.procs.remove(worker)
        return worker.kill()

    def reap(self) -> None:
        """Forget workers that died while idle."""
        for worker in [w for w in self.procs if w.proc.poll() is not None]:
            self.discard(worker)

    def shutdown(self) -> None:
        for worker in self.procs:
            if worker.proc.stdin is not None:
                with contextlib.suppress(OSError):
                    worker.proc.stdin.close()  # EOF: the worker exits by itself
        deadline = time.monotonic() + 1.0
        for worker in self.procs:
            with contextlib.suppress(subprocess.TimeoutExpired):
                worker.proc.wait(timeout=max(0.0, deadline - time.monotonic()))
            worker.kill()
        self.procs.clear()
        if self.tmpdir is not None:
            shutil.rmtree(self.tmpdir, ignore_errors=True)
            self.tmpdir = None


def death_reason(w: Worker, limits: SandboxLimits) -> str:
    """Why ``w`` stopped, from its exit status."""
    try:
        rc = w.proc.wait(timeout=2.0)
    except subprocess.TimeoutExpired:
        return "worker stopped answering"
    if rc >= 0:
        return f"worker died (exit status {rc})"
    try:
        name = signal.Signals(-rc).name
    except ValueError:
        name = f"signal {-rc}"
    if -rc == signal.SIGXCPU:
        return f"exceeded the CPU time limit ({limits.cpu_seconds:g} s)"
    if -rc == signal.SIGKILL:
        return f"worker killed (SIGKILL: over the memory limit of {limits.memory_mb} MB, or killed)"
    if -rc in (signal.SIGSEGV, signal.SIGBUS):
        return f"worker crashed ({name}, exit status {rc}: a fault in native code)"
    if -rc == signal.SIGABRT:
        return f"worker aborted (SIGABRT, exit status {rc}; out of memory in native code?)"
    return f"worker died ({name}, exit status {rc})"
