"""The sandbox's worker process, and the allowlists both sides share.

:mod:`twolip.features.sandbox` starts this file as a script (``python -P sandbox_worker.py
CONFIG``, so its own directory is not on ``sys.path``) and talks to it over stdin/stdout. It
imports only the standard library and numpy: no twolip code is loaded where untrusted code runs.

Protocol: every message is an 8-byte big-endian length and a body. Parent -> worker bodies are
pickles (the trusted direction): ``("states", vocab, codes, shapes, cells, counts)``, then
``("features", [(i, source, function_name), ...])``; the worker answers each feature in turn.
A policy call is ``("policy", source, function_name, vocab, codes, (h, w))``, answered by one
``act`` (the cell) or ``perr`` (why not) message; the defined policy stays cached for the next.
Worker -> parent bodies are a 4-byte JSON header length, a 4-byte payload length, the JSON header
and a raw payload: plain data only, so nothing the untrusted code built crosses back.
"""

from __future__ import annotations

import builtins
import json
import math
import os
import pickle
import resource
import signal
import struct
import sys
import time
from collections.abc import Callable
from typing import Any

SAFE_BUILTIN_NAMES: tuple[str, ...] = (
    "abs", "all", "any", "bool", "chr", "dict", "divmod", "enumerate", "filter", "float",
    "frozenset", "int", "isinstance", "iter", "len", "list", "map", "max", "min", "next", "ord",
    "range", "reversed", "round", "set", "slice", "sorted", "str", "sum", "tuple", "zip",
)  # fmt: skip
"""Builtins a feature may use. None of them reaches frames, modules, files or attributes by name."""

SAFE_EXCEPTION_NAMES: tuple[str, ...] = (
    "ArithmeticError", "AssertionError", "Exception", "IndexError", "KeyError", "LookupError",
    "TypeError", "ValueError", "ZeroDivisionError",
)  # fmt: skip
"""Exception classes a feature may raise or catch (the wall-clock limit is enforced by killing
the worker from outside, so catching ``Exception`` cannot swallow it)."""

SAFE_ATTRIBUTES: frozenset[str] = frozenset((
    # str
    "capitalize", "count", "endswith", "find", "index", "isalnum", "isalpha", "isdigit", "islower",
    "isspace", "isupper", "join", "lower", "lstrip", "partition", "replace", "rfind", "rindex",
    "rpartition", "rsplit", "rstrip", "split", "splitlines", "startswith", "strip", "title",
    "upper",
    # list, dict, set
    "append", "clear", "copy", "extend", "insert", "pop", "remove", "reverse", "sort", "get",
    "items", "keys", "values", "setdefault", "update", "popitem", "add", "discard", "difference",
    "intersection", "union", "symmetric_difference", "issubset", "issuperset", "isdisjoint",
    # numpy arrays: read-only grid views (no flags, base, data, ctypes, dtype, tofile...)
    "shape", "ndim", "size", "T", "tolist", "flatten", "ravel", "reshape", "transpose", "sum",
    "any", "all", "nonzero", "argmax", "argmin", "max", "min", "mean", "item",
))  # fmt: skip
"""Attribute names a feature may read; any other attribute is refused statically. Checked by
name, whatever the object, so each name here is harmless on every object a feature can reach."""

RECURSION_LIMIT = 400
"""Python frames a feature may stack (the default 1000 could overflow the C stack via builtins)."""

MAX_ERROR_CHARS = 300


# ---------------------------------------------------------------------------------- helpers
def out_of_bounds(r: int, c: int, s: Any) -> bool:
    """True when ``(r, c)`` is off the grid ``s`` (negative indices count as off the grid)."""
    return not (0 <= r < len(s) and 0 <= c < len(s[0]))


def neighbors4(r: int, c: int, s: Any) -> list[tuple[int, int]]:
    """The on-grid cells up, down, left and right of ``(r, c)``, in that order."""
    cells = [(r - 1, c), (r + 1, c), (r, c - 1), (r, c + 1)]
    return [(i, j) for i, j in cells if not out_of_bounds(i, j, s)]


def neighbors8(r: int, c: int, s: Any) -> list[tuple[int, int]]:
    """The on-grid cells around ``(r, c)`` (diagonals included), row by row from the top left."""
    cells = [(r + i, c + j) for i in (-1, 0, 1) for j in (-1, 0, 1) if i or j]
    return [(i, j) for i, j in cells if not out_of_bounds(i, j, s)]


HELPERS: dict[str, Callable[..., Any]] = {
    "out_of_bounds": out_of_bounds,
    "neighbors4": neighbors4,
    "neighbors8": neighbors8,
}
"""Pure helper functions every feature sees as globals."""


def _numpy_import(name: str, *args: Any, **kwargs: Any) -> Any:
    """The ``__import__`` of feature frames, for numpy's C code alone.

    numpy imports some of its own modules lazily from C, through the builtins of the running
    frame. Features cannot call this (the name has ``__`` and ``import`` is refused statically).
    """
    if name == "numpy" or name.startswith("numpy."):
        return builtins.__import__(name, *args, **kwargs)
    raise ImportError(f"features cannot import {name!r}")


# ---------------------------------------------------------------------------------- framing
def _read_exact(fd: int, n: int) -> bytes | None:
    chunks = []
    while n > 0:
        chunk = os.read(fd, min(n, 1 << 20))
        if not chunk:
            return None
        chunks.append(chunk)
        n -= len(chunk)
    return b"".join(chunks)


def _write_all(fd: int, data: bytes) -> None:
    view = memoryview(data)
    while view:
        view = view[os.write(fd, view) :]


def _send(fd: int, header: dict[str, Any], payload: bytes = b"") -> None:
    head = json.dumps(header).encode()
    _write_all(fd, struct.pack(">II", len(head), len(payload)) + head + payload)


def _clip(text: str) -> str:
    return text if len(text) <= MAX_ERROR_CHARS else text[: MAX_ERROR_CHARS - 3] + "..."


def _raised(exc: BaseException, where: str) -> str:
    """``raised KeyError at state 0 action (1, 2): 'x'``."""
    try:
        msg = str(exc)
    except Exception:
        msg = "<unprintable message>"
    return _clip(f"raised {type(exc).__name__} {where}" + (f": {msg}" if msg else ""))


# ---------------------------------------------------------------------------------- running
class _Worker:
    """One worker's state: the current batch of states and the compiled features."""

    def __init__(self, memory_mb: int, cpu_seconds: float) -> None:
        import numpy as np

        self.np = np
        self.memory_mb = memory_mb
        self.cpu_seconds = cpu_seconds
        self.states: list[Any] = []
        self.pairs: list[list[tuple[int, int]]] = []
        self.total = 0
        self.codes: dict[str, Any] = {}
        self.policies: dict[str, Callable[..., Any]] = {}
        """Defined policies by source: an episode calls the same one on every step."""
        self.builtins = {name: getattr(builtins, name) for name in SAFE_BUILTIN_NAMES}
        self.builtins.update({name: getattr(builtins, name) for name in SAFE_EXCEPTION_NAMES})
        self.builtins["__import__"] = _numpy_import

    def set_states(
        self, vocab: list[str], codes: Any, shapes: Any, cells: Any, counts: Any
    ) -> None:
        """Unpack a batch: grids are read-only views, so no feature changes what the next sees."""
        flat = self.np.array(vocab, dtype=object)[codes]
        flat.setflags(write=False)
        sizes = shapes.tolist()
        if sizes and all(hw == sizes[0] for hw in sizes):  # the usual case: one game, one grid size
            self.states = list(flat.reshape(len(sizes), *sizes[0]))
        else:
            self.states, offset = [], 0
            for h, w in sizes:
                self.states.append(flat[offset : offset + h * w].reshape(h, w))
                offset += h * w
        clicks = [(r, c) for r, c in cells.tolist()]
        self.pairs = []
        offset = 0
        for k in counts.tolist():
            self.pairs.append(clicks[offset : offset + k])
            offset += k
        self.total = len(clicks)

    def _function(self, source: str, name: str) -> Callable[..., Any]:
        code = self.codes.get(source)
        if code is None:
            if len(self.codes) > 2048:
                self.codes.clear()
            code = self.codes[source] = compile(source, "<feature>", "exec", dont_inherit=True)
        scope: dict[str, Any] = {"__builtins__": dict(self.builtins), **HELPERS}
        exec(code, scope)
        f = scope.get(name)
        if not callable(f):
            raise ValueError(f"the source does not define {name}")
        return f

    def _arm_cpu_limit(self) -> None:
        """Let the next piece of untrusted code use ``cpu_seconds`` more CPU time, no more."""
        used = sum(resource.getrusage(resource.RUSAGE_SELF)[:2])
        soft = math.ceil(used + self.cpu_seconds)
        resource.setrlimit(resource.RLIMIT_CPU, (soft, resource.getrlimit(resource.RLIMIT_CPU)[1]))

    def act(
        self, source: str, name: str, vocab: list[str], codes: Any, shape: tuple[int, int]
    ) -> tuple[str | None, tuple[int, int] | None]:
        """(error, cell): the policy's click on one grid, checked to be a pair of ints on it."""
        self._arm_cpu_limit()
        f = self.policies.get(source)
        if f is None:
            try:
                f = self._function(source, name)
            except MemoryError:
                return f"ran out of memory (limit {self.memory_mb} MB) defining the policy", None
            except BaseException as exc:
                return _raised(exc, "while defining the policy"), None
            if len(self.policies) >= 16:
                self.policies.clear()
            self.policies[source] = f
        grid = self.np.array(vocab, dtype=object)[codes].reshape(shape)
        grid.setflags(write=False)
        try:
            value = f(grid)
        except MemoryError:
            return f"ran out of memory (limit {self.memory_mb} MB)", None
        except BaseException as exc:
            return _raised(exc, "while choosing an action"), None
        return self._cell(value, shape)

    def _cell(
        self, value: Any, shape: tuple[int, int]
    ) -> tuple[str | None, tuple[int, int] | None]:
        """A returned value as a cell on the grid, or why it is none."""
        np = self.np
        if isinstance(value, np.ndarray) and value.shape == (2,) and value.dtype.kind in "iu":
            value = tuple(value.tolist())
        if type(value) not in (tuple, list) or len(value) != 2:
            kind = type(value).__name__
            size = f" of length {len(value)}" if type(value) in (tuple, list) else ""
            return _clip(f"returned {kind}{size}, not a pair (row, col)"), None
        cell = []
        for x in value:
            if type(x) is bool or not isinstance(x, int | np.integer):
                return _clip(f"returned a pair holding {type(x).__name__}, not two ints"), None
            cell.append(int(x))
        (r, c), (h, w) = cell, shape
        if not (0 <= r < h and 0 <= c < w):
            shown = ", ".join(str(x) if abs(x) < 10**9 else "<huge int>" for x in cell)
            return f"returned ({shown}), off the {h}x{w} grid", None
        return None, (r, c)

    def run(self, source: str, name: str) -> tuple[str | None, bytes]:
        """(error, values): evaluate one feature on every pair of the batch."""
        self._arm_cpu_limit()
        try:
            f = self._function(source, name)
        except MemoryError:
            return f"ran out of memory (limit {self.memory_mb} MB) while defining the feature", b""
        except BaseException as exc:
            return _raised(exc, "while defining the feature"), b""
        np_bool = self.np.bool_
        out = bytearray(self.total)
        k = 0
        for i, s in enumerate(self.states):
            for a in self.pairs[i]:
                try:
                    v = f(s, a)
                except MemoryError:
                    return (
                        f"ran out of memory (limit {self.memory_mb} MB) at state {i} action {a}",
                        b"",
                    )
                except BaseException as exc:
                    return _raised(exc, f"at state {i} action {a}"), b""
                if v is True:
                    out[k] = 1
                elif v is not False:
                    if not isinstance(v, np_bool):
                        kind = _clip(type(v).__name__)
                        return f"returned non-Boolean {kind} at state {i} action {a}", b""
                    out[k] = 1 if v else 0
                k += 1
        return None, bytes(out)


def _setup(memory_mb: int) -> None:
    """Process limits, applied once numpy is imported (its import needs more than features do)."""
    try:
        with open("/proc/self/status") as fh:
            vm = next((line for line in fh if line.startswith("VmSize:")), "VmSize: 0 kB")
    except OSError:  # no /proc: skip the check, the limit still applies
        vm = "VmSize: 0 kB"
    footprint_mb = int(vm.split()[1]) // 1024
    if memory_mb < footprint_mb + 32:
        raise ValueError(
            f"memory_mb={memory_mb} leaves no room: the worker itself takes {footprint_mb} MB of "
            f"address space; use at least {footprint_mb + 64}"
        )
    # a write past RLIMIT_FSIZE then fails with EFBIG instead of killing the worker
    signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent decides when workers stop
    limits = [
        (resource.RLIMIT_AS, memory_mb * 1024 * 1024),
        (resource.RLIMIT_FSIZE, 0),
        (resource.RLIMIT_CORE, 0),
        (resource.RLIMIT_NPROC, 0),
    ]
    for which, value in limits:
        hard = resource.getrlimit(which)[1]
        if hard != resource.RLIM_INFINITY and hard < value:
            value = hard
        resource.setrlimit(which, (value, hard))
    sys.setrecursionlimit(RECURSION_LIMIT)


def main() -> None:
    """Serve the parent until stdin closes."""
    fd_in, fd_out = os.dup(0), os.dup(1)
    devnull = os.open(os.devnull, os.O_RDWR)
    os.dup2(devnull, 0)
    os.dup2(devnull, 1)  # stray output (warnings, a C library) cannot corrupt the protocol
    try:
        config = json.loads(sys.argv[1])
        worker = _Worker(int(config["memory_mb"]), float(config["cpu_seconds"]))
        _setup(worker.memory_mb)
    except BaseException as exc:
        _send(fd_out, {"t": "fatal", "error": _clip(f"{type(exc).__name__}: {exc}")})
        return
    _send(fd_out, {"t": "ready", "pid": os.getpid()})
    while True:
        head = _read_exact(fd_in, 8)
        if head is None:
            return
        body = _read_exact(fd_in, struct.unpack(">Q", head)[0])
        if body is None:
            return
        msg = pickle.loads(body)
        if msg[0] == "states":
            worker.set_states(*msg[1:])
        elif msg[0] == "features":
            for i, source, name in msg[1]:
                start = time.perf_counter()
                error, values = worker.run(source, name)
                if error is None:
                    _send(fd_out, {"t": "ok", "i": i, "dt": time.perf_counter() - start}, values)
                else:
                    _send(fd_out, {"t": "err", "i": i, "error": _clip(error)})
        elif msg[0] == "policy":
            error, cell = worker.act(*msg[1:])
            if cell is not None:
                _send(fd_out, {"t": "act", "r": cell[0], "c": cell[1]})
            else:
                _send(fd_out, {"t": "perr", "error": _clip(str(error))})
        else:
            return


if __name__ == "__main__":
    main()
