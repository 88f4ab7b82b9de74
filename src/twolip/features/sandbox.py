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
``def policy(s): ... return (row, col)`` under the same rules and limits
(:func:`check_policy_source`); what it returns must be a pair of ints on the grid.

Two layers keep it contained. :func:`check_source` refuses, before anything runs, every construct
that could reach the interpreter's internals: imports, names or attributes with ``__``, any name
that is neither a local nor allowlisted (so no ``eval``, ``getattr``, ``open``, ``type``...), any
attribute outside the allowlist (so no ``gi_frame``, ``f_back``, ``format``, ``ctypes``...),
classes, ``global``, ``yield``, ``async``, decorators and bare or ``BaseException`` handlers.
What passes runs in a worker process (:mod:`twolip.features.sandbox_worker`) under an address-space
limit, a per-feature CPU limit, no file writes (``RLIMIT_FSIZE`` 0), no child processes, a lowered
recursion limit, restricted builtins and a fresh empty working directory; the parent kills a
worker whose feature overruns its wall-clock budget and starts a new one. Results come back as
raw bytes and JSON, never as objects.

Known limits: the static check is the real barrier (rlimits do not stop reading files or opening
sockets if a feature ever escaped to ``os``; there is no seccomp or namespace isolation); a
feature may recurse at most :data:`~twolip.features.sandbox_worker.RECURSION_LIMIT` frames; the
limits are Linux rlimits (``/proc`` is read for the worker's footprint); the grid a feature sees is
read-only but attributes are checked by name, not by the type of the object they are read from.
"""

from __future__ import annotations

import ast
import contextlib
import json
import os
import pickle
import selectors
import shutil
import signal
import struct
import subprocess
import sys
import tempfile
import threading
import time
import warnings
import weakref
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from twolip.errors import InvalidActionError, InvalidGridError, TwolipError
from twolip.features.sandbox_worker import (
    HELPERS,
    SAFE_ATTRIBUTES,
    SAFE_BUILTIN_NAMES,
    SAFE_EXCEPTION_NAMES,
    neighbors4,
    neighbors8,
    out_of_bounds,
)
from twolip.features.source_parse import MAX_SOURCE_CHARS, SourceParseError, parse_source

__all__ = [
    "FeatureOutcome",
    "FeatureSandbox",
    "SandboxError",
    "SandboxLimits",
    "SourceCheck",
    "check_policy_source",
    "check_source",
    "neighbors4",
    "neighbors8",
    "out_of_bounds",
]


_DISPATCH_SECONDS = 1e-4
"""Rough fixed cost of one feature in a worker (define it, answer), for splitting work."""

STARTUP_SECONDS = 60.0
"""How long a new worker may take to import numpy and report ready before the sandbox gives up."""

FORBIDDEN_NAMES = frozenset((
    "exec", "eval", "compile", "open", "getattr", "setattr", "delattr", "hasattr", "globals",
    "locals", "vars", "dir", "type", "object", "breakpoint", "input", "print", "help",
    "memoryview", "bytearray", "bytes", "classmethod", "staticmethod", "super", "property", "id",
    "hash", "repr", "ascii", "format", "callable", "issubclass", "BaseException", "SystemExit",
    "KeyboardInterrupt", "GeneratorExit",
))  # fmt: skip
"""Names refused with an explicit "forbidden" (any other unknown name is refused too)."""

_ALLOWED_GLOBALS = frozenset(SAFE_BUILTIN_NAMES) | frozenset(SAFE_EXCEPTION_NAMES) | set(HELPERS)

_FORBIDDEN_NODES: dict[type[ast.AST], str] = {
    ast.Import: "import",
    ast.ImportFrom: "import",
    ast.ClassDef: "class definition",
    ast.AsyncFunctionDef: "async",
    ast.AsyncFor: "async",
    ast.AsyncWith: "async",
    ast.Await: "async",
    ast.Global: "global",
    ast.Nonlocal: "nonlocal",
    ast.With: "with",
    ast.Yield: "yield",
    ast.YieldFrom: "yield",
    ast.Match: "match",
    ast.TryStar: "except*",
}


class SandboxError(TwolipError, RuntimeError):
    """The sandbox itself cannot run (a worker fails to start, or it is used after close)."""


@dataclass(frozen=True)
class SourceCheck:
    """Verdict of the static check; ``function_name`` is the feature's top-level function."""

    ok: bool
    reason: str | None = None
    function_name: str | None = None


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
            raise ValueError(f"memory_mb must be an integer >= 64, got {self.memory_mb!r}")
        for name in (
            "cpu_seconds",
            "wall_seconds_per_feature",
            "max_source_chars",
            "wall_seconds_per_call",
        ):
            value = getattr(self, name)
            if not value > 0:
                raise ValueError(f"{name} must be > 0, got {value!r}")


@dataclass
class FeatureOutcome:
    """One feature's values over the requested pairs, or why it was rejected."""

    values: npt.NDArray[np.bool_] | None
    error: str | None


# ------------------------------------------------------------------------------ static check
def check_source(source: str, max_chars: int = MAX_SOURCE_CHARS) -> SourceCheck:
    """Decide, without running it, whether ``source`` is a feature the sandbox may execute."""
    return _check(source, max_chars, policy=False)


def check_policy_source(source: str, max_chars: int = MAX_SOURCE_CHARS) -> SourceCheck:
    """Decide, without running it, whether ``source`` is a policy the sandbox may execute.

    The rules are those of :func:`check_source`, except that the one top-level function must be
    ``def policy(s)``: one positional parameter, the grid (see :meth:`FeatureSandbox.call_policy`).
    """
    return _check(source, max_chars, policy=True)


def _check(source: str, max_chars: int, *, policy: bool) -> SourceCheck:
    if not isinstance(source, str):
        return SourceCheck(False, f"source must be a str, got {type(source).__name__}")
    if len(source) > max_chars:
        return SourceCheck(False, f"too long: {len(source)} characters, the limit is {max_chars}")
    with warnings.catch_warnings():  # e.g. SyntaxWarning for `x is 1`: not our business
        warnings.simplefilter("ignore")
        return _check_cached(source, policy)


@lru_cache(maxsize=4096)
def _check_cached(source: str, policy: bool = False) -> SourceCheck:
    filename = "<policy>" if policy else "<feature>"
    try:  # the one guarded parse: size, depth and node limits, parse bombs, lone surrogates
        tree = parse_source(source, len(source), filename)
    except SourceParseError as exc:
        return SourceCheck(False, exc.reason)
    nodes = list(ast.walk(tree))
    bound = _bound_names(nodes)
    problems = [p for node in nodes for p in _node_problems(node, bound)]
    if problems:
        line, *_, message = min(problems)
        return SourceCheck(False, f"{message} at line {line}")
    body = tree.body
    if body and _is_docstring(body[0]):
        body = body[1:]
    signature = "def policy(s): ..." if policy else "def f(s, a): ..."
    if len(body) != 1 or not isinstance(body[0], ast.FunctionDef):
        kinds = ", ".join(type(stmt).__name__ for stmt in body) or "nothing"
        hint = " (define helper functions inside policy)" if policy else ""
        return SourceCheck(
            False,
            f"expected exactly one top-level function definition `{signature}`, got {kinds}" + hint,
        )
    fn = body[0]
    args = fn.args
    params = args.posonlyargs + args.args
    if policy and fn.name != "policy":
        return SourceCheck(
            False, f"line {fn.lineno}: the function must be named policy, not {fn.name}"
        )
    wanted = 1 if policy else 2
    what = "one positional parameter (s)" if policy else "two positional parameters (s, a)"
    if len(params) != wanted or args.vararg or args.kwarg or args.kwonlyargs or args.defaults:
        return SourceCheck(
            False, f"line {fn.lineno}: {fn.name} must take exactly {what} with no defaults"
        )
    try:
        compile(tree, filename, "exec", dont_inherit=True)
    except SyntaxError as exc:
        return SourceCheck(False, f"SyntaxError line {exc.lineno}: {exc.msg}")
    except (ValueError, MemoryError, RecursionError) as exc:
        return SourceCheck(False, f"does not compile: {exc}")
    return SourceCheck(True, None, fn.name)


def _is_docstring(stmt: ast.stmt) -> bool:
    return (
        isinstance(stmt, ast.Expr)
        and isinstance(stmt.value, ast.Constant)
        and isinstance(stmt.value.value, str)
    )


def _bound_names(nodes: list[ast.AST]) -> frozenset[str]:
    """Every name the source binds anywhere (scopes merged: a miss is a NameError at run time)."""
    names: set[str] = set()
    for node in nodes:
        if isinstance(node, ast.Name) and not isinstance(node.ctx, ast.Load):
            names.add(node.id)
        elif isinstance(node, ast.arg):
            names.add(node.arg)
        elif isinstance(node, ast.FunctionDef | ast.ExceptHandler) and node.name:
            names.add(node.name)
    return frozenset(names)


def _node_problems(node: ast.AST, bound: frozenset[str]) -> list[tuple[int, int, int, str]]:
    """(line, column, end column, reason) for each rule ``node`` breaks: the first one wins."""
    line = getattr(node, "lineno", 0)
    out: list[tuple[int, str]] = []
    kind = _FORBIDDEN_NODES.get(type(node))
    if kind is not None:
        out.append((line, f"forbidden: {kind}"))
    for ident in _identifiers(node):
        if "__" in ident:
            out.append((line, f"forbidden: name with '__' ({ident!r})"))
    if isinstance(node, ast.Name) and isinstance(node.ctx, ast.Load) and "__" not in node.id:
        if node.id in FORBIDDEN_NAMES:
            out.append((line, f"forbidden: name {node.id!r}"))
        elif node.id not in bound and node.id not in _ALLOWED_GLOBALS:
            hint = "only locals, the helpers and the allowed builtins exist"
            out.append((line, f"unknown name {node.id!r} ({hint})"))
    elif isinstance(node, ast.Attribute) and "__" not in node.attr:
        if not isinstance(node.ctx, ast.Load):
            out.append((line, f"forbidden: assigning or deleting attribute {node.attr!r}"))
        elif node.attr not in SAFE_ATTRIBUTES:
            out.append((line, f"forbidden: attribute {node.attr!r} (not in the allowlist)"))
    elif isinstance(node, ast.FunctionDef) and node.decorator_list:
        out.append((line, "forbidden: decorator"))
    elif isinstance(node, ast.ExceptHandler):
        out.extend((line, p) for p in _handler_problems(node))
    col, end = getattr(node, "col_offset", 0), getattr(node, "end_col_offset", 0) or 0
    return [(ln, col, end, reason) for ln, reason in out]


def _identifiers(node: ast.AST) -> list[str]:
    if isinstance(node, ast.Name):
        return [node.id]
    if isinstance(node, ast.Attribute):
        return [node.attr]
    if isinstance(node, ast.arg):
        return [node.arg]
    if isinstance(node, ast.keyword):
        return [node.arg] if node.arg else []
    if isinstance(node, ast.FunctionDef | ast.ExceptHandler):
        return [node.name] if node.name else []
    return []


def _handler_problems(node: ast.ExceptHandler) -> list[str]:
    if node.type is None:
        return ["forbidden: bare except (name the exceptions, e.g. except IndexError)"]
    types = node.type.elts if isinstance(node.type, ast.Tuple) else [node.type]
    for t in types:
        if not (isinstance(t, ast.Name) and t.id in SAFE_EXCEPTION_NAMES):
            shown = t.id if isinstance(t, ast.Name) else type(t).__name__
            return [f"forbidden: except {shown} (catch only {', '.join(SAFE_EXCEPTION_NAMES)})"]
    return []


# ------------------------------------------------------------------------------ batches
@dataclass(frozen=True)
class _Batch:
    """The states and clicks of one evaluate call, in the compact form workers receive.

    Grids travel as a vocabulary of token strings plus ``int32`` codes (a pickle of object
    arrays is ten times slower), clicks as one ``(N, 2)`` array split by ``counts``.
    """

    vocab: list[str]
    codes: npt.NDArray[np.int32]
    shapes: npt.NDArray[np.int64]
    cells: npt.NDArray[np.int32]
    counts: npt.NDArray[np.int64]

    @property
    def total(self) -> int:
        return len(self.cells)

    def payload(self) -> bytes:
        body = (self.vocab, self.codes, self.shapes, self.cells, self.counts)
        return _frame(pickle.dumps(("states", *body), protocol=5))


def _prepare(states: Sequence[Any], actions: Sequence[Any]) -> _Batch:
    """Check the arguments of :meth:`FeatureSandbox.evaluate` and pack them."""
    if len(states) != len(actions):
        raise ValueError(f"got {len(states)} states but {len(actions)} action arrays")
    grids: list[npt.NDArray[Any]] = []
    acts: list[npt.NDArray[Any]] = []
    for i, (state, act) in enumerate(zip(states, actions, strict=True)):
        grids.append(_as_grid(state, f"states[{i}]"))
        a = np.asarray(act)
        if a.size == 0:
            a = np.zeros((0, 2), dtype=np.int64)
        elif a.ndim != 2 or a.shape[1] != 2 or a.dtype.kind not in "iu":
            raise InvalidActionError(
                f"actions[{i}]: expected an integer array of shape (k, 2), "
                f"got {a.dtype} of shape {a.shape}"
            )
        acts.append(a)
    shapes = np.array([g.shape for g in grids], dtype=np.int64).reshape(-1, 2)
    counts = np.array([len(a) for a in acts], dtype=np.int64)
    cells = np.concatenate(acts).astype(np.int64) if acts else np.zeros((0, 2), np.int64)
    limit = np.repeat(shapes, counts, axis=0)
    bad = (cells < 0).any(axis=1) | (cells >= limit).any(axis=1)
    if bad.any():
        k = int(np.argmax(bad))
        i = int(np.searchsorted(np.cumsum(counts), k, side="right"))
        (r, c), (h, w) = cells[k].tolist(), shapes[i].tolist()
        raise InvalidActionError(
            f"actions[{i}]: cell ({r}, {c}) is off the {h}x{w} grid of states[{i}]"
        )
    return _pack(grids, shapes, cells.astype(np.int32), counts)


def _as_grid(state: Any, what: str) -> npt.NDArray[Any]:
    arr = np.asarray(state)
    if arr.ndim != 2 or arr.size == 0:
        raise InvalidGridError(f"{what}: expected a non-empty 2-D grid, got shape {arr.shape}")
    if arr.dtype.kind not in "UO":
        raise InvalidGridError(
            f"{what}: expected token strings, got a {arr.dtype} array; "
            "decode integer codes with Game.decode first"
        )
    return arr


def _pack(
    grids: list[npt.NDArray[Any]],
    shapes: npt.NDArray[np.int64],
    cells: npt.NDArray[np.int32],
    counts: npt.NDArray[np.int64],
) -> _Batch:
    parts = [g.astype(object, copy=False).ravel() for g in grids]
    flat = np.concatenate(parts).tolist() if parts else []
    vocab = list(set(flat))
    for tok in vocab:
        if not isinstance(tok, str):
            raise InvalidGridError(
                f"expected grids of token strings, found {tok!r} ({type(tok).__name__})"
            )
    index = {tok: i for i, tok in enumerate(vocab)}
    codes = np.fromiter(map(index.__getitem__, flat), dtype=np.int32, count=len(flat))
    return _Batch([str(tok) for tok in vocab], codes, shapes, cells, counts)


def _check_sources(sources: Sequence[str]) -> None:
    if isinstance(sources, str):
        raise ValueError("sources must be a sequence of source strings, got a single str")
    for i, src in enumerate(sources):
        if not isinstance(src, str):
            raise ValueError(f"sources[{i}] is a {type(src).__name__}, expected a str")


# ------------------------------------------------------------------------------ workers
def _frame(body: bytes) -> bytes:
    return struct.pack(">Q", len(body)) + body


@dataclass(eq=False)
class _Proc:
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


class _Pool:
    """The workers and their working directory (apart from the sandbox, for its finalizer)."""

    def __init__(self, limits: SandboxLimits) -> None:
        self.limits = limits
        self.procs: list[_Proc] = []
        self.tmpdir: str | None = None

    def spawn(self) -> _Proc:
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
        worker = _Proc(proc, proc.stdout.fileno(), time.monotonic())
        self.procs.append(worker)
        return worker

    def discard(self, worker: _Proc) -> int:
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


Result = tuple[npt.NDArray[np.bool_] | None, str | None]


class _Call:
    """One evaluate call: the features still to hand out and the results so far."""

    def __init__(self, jobs: list[tuple[str, str]], batch: _Batch) -> None:
        self.jobs = jobs
        self.payload = batch.payload()
        self.total = batch.total
        self.pending = deque(range(len(jobs)))
        self.results: list[Result] = [(None, "not evaluated")] * len(jobs)
        self.remaining = len(jobs)
        self.deadline = float("inf")  # set when the call starts running


class FeatureSandbox:
    """Evaluates untrusted source features in worker processes (see the module docstring).

    Workers start on first use and stay alive between calls; use the sandbox as a context manager
    or call :meth:`close`. Each call sends its states to each worker once, then shares the
    features out among them; a worker that dies or overruns is replaced at once, so one feature
    never costs the others their results. Calls are serialised by a lock.
    """

    def __init__(self, limits: SandboxLimits = SandboxLimits(), workers: int = 2) -> None:
        if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
            raise ValueError(f"workers must be a positive integer, got {workers!r}")
        self.limits = limits
        self.workers = workers
        self._pool = _Pool(limits)
        self._lock = threading.Lock()
        self._closed = False
        self._costs: dict[str, float] = {}
        """Seconds per (state, action) pair of each source seen, to split later calls evenly."""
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

    def _record_cost(self, source: str, seconds: Any, pairs: int) -> None:
        if isinstance(seconds, int | float) and seconds >= 0:
            if len(self._costs) > 10_000:
                self._costs.clear()
            self._costs[source] = float(seconds) / max(1, pairs)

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
        _check_sources(sources)
        return self._evaluate(sources, _prepare(states, actions))

    def evaluate_grid(self, sources: Sequence[str], grid: np.ndarray) -> list[FeatureOutcome]:
        """Each feature on a click on every cell of ``grid``; values have the grid's shape."""
        self._check_open()
        _check_sources(sources)
        g = _as_grid(grid, "grid")
        h, w = g.shape
        cells = np.indices((h, w), dtype=np.int32).reshape(2, -1).T
        batch = _pack([g], np.array([[h, w]], dtype=np.int64), cells, np.array([h * w]))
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
            raise ValueError(f"source must be a str, got {type(source).__name__}")
        g = _as_grid(grid, "grid")
        check = check_policy_source(source, self.limits.max_source_chars)
        if not check.ok:
            return None, check.reason
        h, w = g.shape
        packed = _pack(
            [g],
            np.array([[h, w]], dtype=np.int64),
            np.zeros((0, 2), np.int32),
            np.zeros(1, np.int64),
        )
        body = ("policy", source, str(check.function_name), packed.vocab, packed.codes, (h, w))
        payload = _frame(pickle.dumps(body, protocol=5))
        with self._lock:
            self._check_open()
            self._pool.reap()
            worker = next((p for p in self._pool.procs if p.ready), None)
            if worker is None:
                worker = self._pool.procs[0] if self._pool.procs else self._pool.spawn()
                self._loop([worker], None)
            return self._ask_policy(worker, payload, (h, w))

    def _ask_policy(
        self, w: _Proc, payload: bytes, shape: tuple[int, int]
    ) -> tuple[tuple[int, int] | None, str | None]:
        """One policy exchange with ``w``; a worker that overruns, dies or garbles is killed (the
        next call starts another)."""
        wall = self.limits.wall_seconds_per_feature
        if not w.send(payload):
            reason = _death_reason(w, self.limits)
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
                    reason = _death_reason(w, self.limits)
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
        self, w: _Proc, header: Any, shape: tuple[int, int]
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

    def _evaluate(self, sources: Sequence[str], batch: _Batch) -> list[FeatureOutcome]:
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
            call = _Call(jobs, batch)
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
    def _loop(self, active: list[_Proc], call: _Call | None) -> None:
        """Drive the ``active`` workers until ``call`` is done (without a call: until ready)."""
        loop = _Loop(self, list(active), call)
        try:
            loop.run()
        finally:
            loop.sel.close()
            for w in loop.active:
                if w.inflight or w.buf:  # interrupted mid-exchange: out of step, replace it
                    self._pool.discard(w)


class _Loop:
    """The parent's side of the protocol for one call: select, dispatch, watch the clock."""

    def __init__(self, box: FeatureSandbox, active: list[_Proc], call: _Call | None) -> None:
        self.box = box
        self.pool = box._pool
        self.limits = box.limits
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

    def spend_budget(self, call: _Call) -> None:
        """The call's time is up: stop the features in flight, fail the queued ones."""
        reason = (
            f"not finished: the sandbox budget of {self.limits.wall_seconds_per_call:g} s for "
            "this batch of features was spent (SandboxLimits.wall_seconds_per_call)"
        )
        for w in [w for w in self.active if w.inflight]:
            self.retire(w, reason)
        while call.pending:
            call.results[call.pending.popleft()] = (None, reason)
            call.remaining -= 1

    @staticmethod
    def wake_time(w: _Proc) -> float:
        if not w.ready:
            return w.started + STARTUP_SECONDS
        return w.deadline if w.inflight else float("inf")

    # ------------------------------------------------------------------ dispatch
    def begin(self, w: _Proc) -> None:
        """Give a ready worker this call's states and its first features, in one write."""
        if self.call is not None:
            self.dispatch(w, self.call.payload)

    def dispatch(self, w: _Proc, prefix: bytes = b"") -> None:
        """Hand an idle worker its next share of the features still pending."""
        call = self.call
        if call is None or w.inflight:
            return
        chunk = self.share(call)
        if not chunk and not prefix:
            return
        w.inflight.extend(chunk)
        w.deadline = time.monotonic() + self.limits.wall_seconds_per_feature
        msg = _frame(pickle.dumps(("features", [(j, *call.jobs[j]) for j in chunk]), protocol=5))
        if not w.send(prefix + msg):
            self.retire(w, self.death_reason(w))

    def share(self, call: _Call) -> list[int]:
        """The next features for one worker.

        When the cost of every pending feature is known from earlier calls (the test-time case:
        the same features on one state after another), a fair share of the estimated time, so
        each worker needs about one round trip; otherwise a shrinking share (guided scheduling),
        which balances features of unknown cost.
        """
        pending = call.pending
        costs = [self.box._costs.get(call.jobs[j][0]) for j in pending]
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
    def on_readable(self, w: _Proc) -> None:
        try:
            data = os.read(w.fd, 1 << 20)
        except OSError:
            data = b""
        if not data:
            reason = self.death_reason(w)
            if not w.ready:
                self.fail(w, f"a sandbox worker exited before it was ready: {reason}")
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

    def on_message(self, w: _Proc, header: Any, body: bytes) -> bool:
        """Handle one message; False when it makes no sense (the worker is then replaced)."""
        if not isinstance(header, dict):
            return False
        kind = header.get("t")
        if kind == "fatal" and not w.ready:
            self.fail(w, f"a sandbox worker failed to start: {header.get('error')}")
        if kind == "ready" and not w.ready:
            w.ready = True
            if self.call is not None:
                self.begin(w)
            return True
        call = self.call
        if call is None or not w.inflight or header.get("i") != w.inflight[0]:
            return False
        if kind == "ok" and len(body) == call.total:
            values = np.frombuffer(body, dtype=np.uint8).astype(bool)
            call.results[w.inflight[0]] = (values, None)
            self.box._record_cost(call.jobs[w.inflight[0]][0], header.get("dt"), call.total)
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
    def retire(self, w: _Proc, reason: str) -> None:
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
        if len(self.pool.procs) < self.box.workers:  # now, even if only the next call needs it
            new = self.pool.spawn()
            self.active.append(new)
            self.sel.register(new.fd, selectors.EVENT_READ, new)

    def fail(self, w: _Proc, message: str) -> None:
        """A worker that cannot start: the sandbox cannot work at all."""
        if w in self.active:
            self.active.remove(w)
            self.sel.unregister(w.fd)
        self.pool.discard(w)
        raise SandboxError(message)

    def death_reason(self, w: _Proc) -> str:
        return _death_reason(w, self.limits)


def _death_reason(w: _Proc, limits: SandboxLimits) -> str:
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
