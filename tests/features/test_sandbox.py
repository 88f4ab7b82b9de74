"""The feature sandbox: hostile sources are refused statically or contained at run time.

Every containment test is followed by a good feature on the same sandbox, so a hostile feature
that broke the pool would show up as a wrong or missing value.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from twolip.errors import InvalidActionError, InvalidGridError, SandboxError, TwolipError
from twolip.features.sandbox import FeatureSandbox
from twolip.features.sandbox_worker import neighbors4, neighbors8, out_of_bounds
from twolip.features.source_check import check_source
from twolip.features.workers import SandboxLimits

LIMITS = SandboxLimits(memory_mb=256, wall_seconds_per_feature=0.5)
TOKENS = np.array(["empty", "agent", "wall", "star"], dtype=object)

GOOD = """
def f(s, a):
    r, c = int(a[0]), int(a[1])
    return s[r][c] == 'agent'
"""

GOOD_FEATURES = [
    GOOD,
    # helpers, comprehensions, numpy bools, nested defs, lambdas, try/except, docstrings
    '"""Next to a wall."""\n'
    "def near_wall(s, a):\n"
    "    r, c = int(a[0]), int(a[1])\n"
    "    return any(s[i][j] == 'wall' for i, j in neighbors4(r, c, s))\n",
    "def f(s, a):\n"
    "    r, c = a\n"
    "    return (s == 'star').sum() > 3 and not out_of_bounds(r + 1, c, s)\n",
    "def f(s, a):\n"
    "    r, c = int(a[0]), int(a[1])\n"
    "    def count(tok):\n"
    "        return len([1 for i, j in neighbors8(r, c, s) if s[i, j] == tok])\n"
    "    return count('empty') >= count('agent') + 2\n",
    "def f(s, a):\n"
    "    r, c = a\n"
    "    try:\n"
    "        return s[r + 1][c] == 'wall'\n"
    "    except IndexError:\n"
    "        return False\n",
    "def f(s, a):\n"
    "    key = lambda t: (t != 'empty', t)\n"
    "    row = sorted(s[a[0]].tolist(), key=key)\n"
    "    return row[-1] == 'wall' and (s[:, a[1]] == 'empty').any()\n",
    "def f(s, a):\n"
    "    h, w = s.shape\n"
    "    seen = {(a[0], a[1])}\n"
    "    todo = [(a[0], a[1])]\n"
    "    while todo:\n"
    "        r, c = todo.pop()\n"
    "        for i, j in neighbors4(r, c, s):\n"
    "            if (i, j) not in seen and s[i][j] == s[r][c]:\n"
    "                seen.add((i, j))\n"
    "                todo.append((i, j))\n"
    "    return len(seen) * 4 > h * w // 8\n",
]


def plain(source: str, grid: np.ndarray, cells: np.ndarray) -> np.ndarray:
    """The feature run as ordinary trusted Python: the reference the sandbox must match."""
    scope: dict[str, Any] = {
        "out_of_bounds": out_of_bounds,
        "neighbors4": neighbors4,
        "neighbors8": neighbors8,
    }
    exec(compile(source, "<test>", "exec"), scope)
    name = check_source(source).function_name
    assert name is not None
    return np.array([bool(scope[name](grid, (int(r), int(c)))) for r, c in cells], dtype=bool)


def random_grids(n: int, seed: int) -> list[np.ndarray]:
    rng = np.random.default_rng(seed)
    return [
        TOKENS[rng.integers(0, len(TOKENS), size=tuple(rng.integers(3, 9, size=2)))]
        for _ in range(n)
    ]


@pytest.fixture(scope="module")
def box() -> Iterator[FeatureSandbox]:
    with FeatureSandbox(LIMITS, workers=2) as sandbox:
        yield sandbox


@pytest.fixture(scope="module")
def grid() -> np.ndarray:
    g = np.full((4, 5), "empty", dtype=object)
    g[1, 2] = "agent"
    g[3, 0] = "agent"
    g[0, 4] = "wall"
    return g


def assert_good_still_works(box: FeatureSandbox, grid: np.ndarray) -> None:
    (out,) = box.evaluate_grid([GOOD], grid)
    assert out.error is None
    assert out.values is not None
    np.testing.assert_array_equal(out.values, grid == "agent")


# ---------------------------------------------------------------------------- static check
@pytest.mark.parametrize(
    ("body", "reason"),
    [
        ("return ().__class__.__bases__[0].__subclasses__()", "forbidden: name with '__'"),
        ("return [].__class__", "'__class__'"),
        ("return getattr(s, 'shape')", "forbidden: name 'getattr'"),
        ("g = getattr\n    return g(s, 'x')", "forbidden: name 'getattr'"),
        ("import os\n    return True", "forbidden: import"),
        ("from os import path\n    return True", "forbidden: import"),
        ("return __import__('os')", "'__import__'"),
        ("return open('/tmp/x', 'w')", "forbidden: name 'open'"),
        ("exec('1')\n    return True", "forbidden: name 'exec'"),
        ("return eval('1 == 1')", "forbidden: name 'eval'"),
        ("return compile('1', 'x', 'eval')", "forbidden: name 'compile'"),
        ("return globals() is None", "forbidden: name 'globals'"),
        ("return type(s) is None", "forbidden: name 'type'"),
        ("return object() is None", "forbidden: name 'object'"),
        ("print(s)\n    return True", "forbidden: name 'print'"),
        ("return bytearray(10**10) is None", "forbidden: name 'bytearray'"),
        ("return breakpoint()", "forbidden: name 'breakpoint'"),
        ("os._exit(1)", "line 2"),
        ("return np.any(s == 'agent')", "unknown name 'np'"),
        ("return (x for x in ()).gi_frame.f_back", "forbidden: attribute 'gi_frame'"),
        ("return '{0.__class__}'.format(s)", "forbidden: attribute 'format'"),
        ("return s.ctypes is None", "forbidden: attribute 'ctypes'"),
        ("return s.flags.writeable", "forbidden: attribute 'flags'"),
        ("return s.base is None", "forbidden: attribute 'base'"),
        ("s.tofile('x')\n    return True", "forbidden: attribute 'tofile'"),
        ("return s.dtype.type is None", "forbidden: attribute 'dtype'"),
        ("s.shape = (1, 1)\n    return True", "forbidden: assigning or deleting attribute"),
        ("class A:\n        pass\n    return True", "forbidden: class definition"),
        ("global x\n    return True", "forbidden: global"),
        ("yield True", "forbidden: yield"),
        ("with s:\n        return True", "forbidden: with"),
        ("try:\n        return True\n    except:\n        return False", "bare except"),
        (
            "try:\n        return True\n    except BaseException:\n        return False",
            "forbidden: except BaseException",
        ),
        (
            "try:\n        return True\n    except (IndexError, SystemExit):\n        return False",
            "forbidden: except SystemExit",
        ),
        ("@min\n    def g():\n        pass\n    return True", "forbidden: decorator"),
        ("return sorted(s, __key=1)", "'__key'"),
        ("while True:\n        pass\n    break", "SyntaxError line 4: 'break' outside loop"),
    ],
)
def test_hostile_sources_are_refused_statically(body: str, reason: str) -> None:
    check = check_source(f"def f(s, a):\n    {body}\n")
    assert not check.ok
    assert check.reason is not None
    assert reason in check.reason
    assert check.function_name is None


@pytest.mark.parametrize(
    ("source", "reason"),
    [
        ("def f(s, a):\n    return (\n", "SyntaxError line 2"),
        ("import os\ndef f(s, a):\n    return True\n", "forbidden: import at line 1"),
        ("x = 1\n", "expected exactly one top-level function"),
        ("def f(s, a):\n    return 1\ndef g(s, a):\n    return 2\n", "exactly one top-level"),
        ("async def f(s, a):\n    return True\n", "forbidden: async"),
        ("def f(s):\n    return True\n", "exactly two positional parameters"),
        ("def f(s, a, b):\n    return True\n", "exactly two positional parameters"),
        ("def f(s, a=1):\n    return True\n", "exactly two positional parameters"),
        ("def f(*args):\n    return True\n", "exactly two positional parameters"),
        ("def __f(s, a):\n    return True\n", "'__f'"),
        ("def f(s, a):\n    return True\n" + "#" * 20_001, "too long"),
        ("def f(s, a):\n    return [" + "1," * 6000 + "]\n", "too large"),
        ("def f(s, a):\n    return " + "+".join(["1"] * 500) + "\n", "too deeply nested"),
        ("def f(s, a):\n    return 'a\x00'\n", "SyntaxError"),
    ],
)
def test_malformed_sources_are_refused(source: str, reason: str) -> None:
    check = check_source(source)
    assert not check.ok
    assert check.reason is not None
    assert reason in check.reason


@pytest.mark.parametrize("source", GOOD_FEATURES)
def test_good_sources_pass_the_check(source: str) -> None:
    check = check_source(source)
    assert check.ok, check.reason
    assert check.reason is None
    assert check.function_name in ("f", "near_wall")


def test_non_str_source_is_refused() -> None:
    assert not check_source(b"def f(s, a): return True").ok  # type: ignore[arg-type]


# ---------------------------------------------------------------------------- correctness
def test_good_features_match_plain_python(box: FeatureSandbox) -> None:
    grids = random_grids(12, seed=1)
    rng = np.random.default_rng(2)
    actions = [
        np.stack([rng.integers(0, g.shape[0], 7), rng.integers(0, g.shape[1], 7)], axis=1)
        for g in grids
    ]
    outcomes = box.evaluate(GOOD_FEATURES, grids, actions)
    assert len(outcomes) == len(GOOD_FEATURES)
    for source, out in zip(GOOD_FEATURES, outcomes, strict=True):
        assert out.error is None, out.error
        assert out.values is not None
        assert out.values.dtype == np.bool_
        expected = np.concatenate(
            [plain(source, g, a) for g, a in zip(grids, actions, strict=True)]
        )
        np.testing.assert_array_equal(out.values, expected)
        assert 0 < expected.sum() < len(expected) or source is GOOD_FEATURES[-1]


def test_evaluate_grid_is_row_major_with_the_grid_shape(box: FeatureSandbox) -> None:
    grid = random_grids(1, seed=3)[0]
    cells = np.argwhere(np.ones(grid.shape, dtype=bool))
    first = box.evaluate_grid(GOOD_FEATURES, grid)
    outcomes = box.evaluate_grid(GOOD_FEATURES, grid)  # split by the costs measured just before
    for source, out, before in zip(GOOD_FEATURES, outcomes, first, strict=True):
        assert before.values is not None
        np.testing.assert_array_equal(out.values, before.values)
        assert out.error is None
        assert out.values is not None
        assert out.values.shape == grid.shape
        np.testing.assert_array_equal(out.values.ravel(), plain(source, grid, cells))


def test_token_grids_as_lists_or_unicode_arrays(box: FeatureSandbox, grid: np.ndarray) -> None:
    for form in (grid.tolist(), grid.astype(str)):
        (out,) = box.evaluate_grid([GOOD], form)
        assert out.values is not None
        np.testing.assert_array_equal(out.values, grid == "agent")


def test_duplicates_rejections_and_empty_batches(box: FeatureSandbox, grid: np.ndarray) -> None:
    outs = box.evaluate_grid([GOOD, "def f(s, a):\n    import os\n", GOOD], grid)
    assert outs[0].values is not None
    assert outs[2].values is not None
    np.testing.assert_array_equal(outs[0].values, outs[2].values)
    assert outs[0].values is not outs[2].values
    assert outs[1].values is None
    assert outs[1].error is not None
    assert outs[1].error.startswith("forbidden: import")
    assert box.evaluate([], [grid], [np.zeros((0, 2), dtype=int)]) == []
    assert box.evaluate([GOOD], [], [])[0].values.shape == (0,)  # type: ignore[union-attr]
    (empty,) = box.evaluate([GOOD], [grid], [np.zeros((0, 2), dtype=int)])
    assert empty.error is None
    assert empty.values is not None
    assert empty.values.shape == (0,)


def test_workers_stay_alive_between_calls(box: FeatureSandbox, grid: np.ndarray) -> None:
    box.start()
    before = sorted(box.worker_pids)
    assert len(before) == 2
    for _ in range(3):
        assert_good_still_works(box, grid)
    assert sorted(box.worker_pids) == before


def test_many_features_on_many_pairs_are_fast(box: FeatureSandbox) -> None:
    grids = random_grids(200, seed=4)
    rng = np.random.default_rng(5)
    actions = [rng.integers(0, min(g.shape), size=(10, 2)) for g in grids]
    sources = [GOOD.replace("'agent'", f"'agent' and r >= {i % 3}") for i in range(50)]
    box.start()
    t = time.perf_counter()
    outcomes = box.evaluate(sources, grids, actions)
    elapsed = time.perf_counter() - t
    assert all(o.error is None for o in outcomes)
    assert sum(len(a) for a in actions) == 2000
    assert elapsed < 10.0  # about 0.1 s on two idle cores; loose for loaded CI machines


# ---------------------------------------------------------------------------- run time
RUNTIME_HOSTILE = [
    ("while True:\n        pass", "timed out after 0.5 s"),
    ("return sum(range(10**15)) > 0", "timed out after 0.5 s"),  # a C loop: no signal gets in
    (
        "while True:\n        try:\n            x = [0] * 10**7\n"
        "        except Exception:\n            pass",
        "timed out after 0.5 s",
    ),
    ("return len([0] * 10**10) > 0", "ran out of memory (limit 256 MB) at state 0 action (0, 0)"),
    ("return len('x' * 10**10) > 0", "ran out of memory (limit 256 MB)"),
    ("x = []\n    while True:\n        x.append('x' * 10**8)", "ran out of memory"),
    ("return f(s, a)", "raised RecursionError at state 0 action (0, 0)"),
    ("return 1 / 0 > 0", "raised ZeroDivisionError at state 0 action (0, 0): division by zero"),
    ("raise ValueError('nope')", "raised ValueError at state 0 action (0, 0): nope"),
    ("return 1", "returned non-Boolean int at state 0 action (0, 0)"),
    ("return None", "returned non-Boolean NoneType"),
    ("return 'yes'", "returned non-Boolean str"),
    ("return (s == 'agent').sum()", "returned non-Boolean int64"),
    ("return s == 'agent'", "returned non-Boolean ndarray"),
    ("s[0][0] = 'agent'\n    return True", "raised ValueError"),
    ("if a[0] > 5:\n        later = 1\n    return later", "raised UnboundLocalError"),
]


@pytest.mark.parametrize(("body", "reason"), RUNTIME_HOSTILE)
def test_hostile_features_are_contained_at_run_time(
    box: FeatureSandbox, grid: np.ndarray, body: str, reason: str
) -> None:
    source = f"def f(s, a):\n    {body}\n"
    assert check_source(source).ok, check_source(source).reason
    bad, good = box.evaluate_grid([source, GOOD], grid)
    assert bad.values is None
    assert bad.error is not None
    assert reason in bad.error, bad.error
    assert good.error is None
    assert good.values is not None
    np.testing.assert_array_equal(good.values, grid == "agent")
    assert_good_still_works(box, grid)


def test_errors_name_the_state_and_action(box: FeatureSandbox, grid: np.ndarray) -> None:
    source = "def f(s, a):\n    if a[0] == 1 and a[1] == 4:\n        return 1 // 0 > 0\n    return True\n"
    actions = [np.array([[0, 0]]), np.array([[0, 1], [2, 2]]), np.array([[0, 0], [1, 4]])]
    (out,) = box.evaluate([source], [grid, grid, grid], actions)
    assert out.error == (
        "raised ZeroDivisionError at state 2 action (1, 4): integer division or modulo by zero"
    )


def test_a_batch_of_hostile_features_leaves_the_others_intact(
    box: FeatureSandbox, grid: np.ndarray
) -> None:
    sources: list[str] = []
    for body, _ in RUNTIME_HOSTILE[:8]:
        sources += [f"def f(s, a):\n    {body}\n", GOOD]
    outcomes = box.evaluate_grid(sources, grid)
    for k, out in enumerate(outcomes):
        if k % 2:
            assert out.values is not None, out.error
            np.testing.assert_array_equal(out.values, grid == "agent")
        else:
            assert out.values is None
            assert out.error


def test_the_grid_cannot_be_changed_for_the_next_feature(box: FeatureSandbox) -> None:
    grid = np.full((2, 2), "empty", dtype=object)
    mutate = (
        "def f(s, a):\n    t = s.copy()\n    t[0][0] = 'agent'\n    return t[0][0] == 'agent'\n"
    )
    outs = box.evaluate_grid([mutate, GOOD], grid)
    assert outs[0].values is not None
    assert outs[0].values.all()
    assert outs[1].values is not None
    assert not outs[1].values.any()
    assert (grid == "empty").all()


def test_workers_run_under_limits_in_an_empty_directory(
    box: FeatureSandbox, grid: np.ndarray
) -> None:
    box.start()
    for pid in box.worker_pids:
        limits = Path(f"/proc/{pid}/limits").read_text()
        lines = {line[:26].strip(): line[26:].split() for line in limits.splitlines()[1:]}
        assert lines["Max file size"][0] == "0"
        assert lines["Max address space"][0] == str(256 * 1024 * 1024)
        assert lines["Max core file size"][0] == "0"
        cwd = Path(os.readlink(f"/proc/{pid}/cwd"))
        assert cwd.name.startswith("twolip-sandbox-")
    assert_good_still_works(box, grid)
    assert list(cwd.iterdir()) == []


def test_a_feature_cannot_write_files(tmp_path: Path, grid: np.ndarray) -> None:
    target = tmp_path / "x"
    sources = [
        f"def f(s, a):\n    open({str(target)!r}, 'w').write('x')\n    return True\n",
        f"def f(s, a):\n    s.tofile({str(target)!r})\n    return True\n",
    ]
    with FeatureSandbox(LIMITS, workers=1) as sandbox:
        outs = sandbox.evaluate_grid(sources, grid)
        assert all(o.values is None and o.error and "forbidden" in o.error for o in outs)
        cwd = sandbox._pool.tmpdir
        assert cwd is None or os.listdir(cwd) == []
    assert not target.exists()
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("sig", [signal.SIGKILL, signal.SIGSEGV], ids=["SIGKILL", "SIGSEGV"])
def test_a_worker_killed_mid_feature_is_reported_and_replaced(
    grid: np.ndarray, sig: signal.Signals
) -> None:
    limits = SandboxLimits(memory_mb=256, wall_seconds_per_feature=20.0)
    spin = "def f(s, a):\n    while True:\n        pass\n"
    with FeatureSandbox(limits, workers=1) as sandbox:
        sandbox.start()
        (pid,) = sandbox.worker_pids

        def kill_soon() -> None:
            time.sleep(0.3)
            os.kill(pid, sig)

        killer = threading.Thread(target=kill_soon)
        killer.start()
        spun, good = sandbox.evaluate_grid([spin, GOOD], grid)
        killer.join()
        assert spun.values is None
        assert spun.error is not None
        verb = "killed" if sig == signal.SIGKILL else "crashed"
        assert spun.error.startswith(f"worker {verb} ({sig.name}")
        if sig == signal.SIGSEGV:  # a segfault is reported as such, not as a memory limit
            assert "memory" not in spun.error and "native code" in spun.error
        assert good.values is not None
        np.testing.assert_array_equal(good.values, grid == "agent")
        assert sandbox.worker_pids
        assert pid not in sandbox.worker_pids


def test_a_worker_that_died_idle_is_replaced(grid: np.ndarray) -> None:
    with FeatureSandbox(LIMITS, workers=1) as sandbox:
        sandbox.start()
        (pid,) = sandbox.worker_pids
        os.kill(pid, signal.SIGKILL)
        time.sleep(0.1)
        assert_good_still_works(sandbox, grid)
        assert pid not in sandbox.worker_pids


def test_the_cpu_limit_stops_a_feature_the_wall_clock_would_allow(grid: np.ndarray) -> None:
    limits = SandboxLimits(memory_mb=256, cpu_seconds=0.5, wall_seconds_per_feature=30.0)
    with FeatureSandbox(limits, workers=1) as sandbox:
        spun, good = sandbox.evaluate_grid(
            ["def f(s, a):\n    while True:\n        pass\n", GOOD], grid
        )
        assert spun.error == "exceeded the CPU time limit (0.5 s)"
        assert good.values is not None


# ---------------------------------------------------------------------------- misuse
def test_misuse_raises(box: FeatureSandbox, grid: np.ndarray) -> None:
    with pytest.raises(ValueError, match="2 states but 1"):
        box.evaluate([GOOD], [grid, grid], [np.zeros((0, 2), dtype=int)])
    with pytest.raises(InvalidActionError, match="off the 4x5 grid"):
        box.evaluate([GOOD], [grid], [np.array([[4, 0]])])
    with pytest.raises(InvalidActionError, match="off the"):
        box.evaluate([GOOD], [grid], [np.array([[0, -1]])])
    with pytest.raises(InvalidActionError, match=r"shape \(k, 2\)"):
        box.evaluate([GOOD], [grid], [np.array([0, 1, 2])])
    with pytest.raises(InvalidActionError, match="integer"):
        box.evaluate([GOOD], [grid], [np.array([[0.5, 1.0]])])
    with pytest.raises(InvalidGridError, match="2-D"):
        box.evaluate_grid([GOOD], np.array(["empty", "agent"], dtype=object))
    with pytest.raises(InvalidGridError, match="int8"):
        box.evaluate_grid([GOOD], np.zeros((2, 2), dtype=np.int8))
    with pytest.raises(InvalidGridError, match="token strings"):
        box.evaluate_grid([GOOD], np.array([["empty", 3]], dtype=object))
    with pytest.raises(ValueError, match="sources"):
        box.evaluate_grid(GOOD, grid)
    with pytest.raises(ValueError, match=r"sources\[1\]"):
        box.evaluate_grid([GOOD, 3], grid)  # type: ignore[list-item]
    with pytest.raises(ValueError, match="workers"):
        FeatureSandbox(LIMITS, workers=0)
    with pytest.raises(ValueError, match="memory_mb"):
        SandboxLimits(memory_mb=16)
    with pytest.raises(ValueError, match="wall_seconds_per_feature"):
        SandboxLimits(wall_seconds_per_feature=0)
    assert issubclass(InvalidGridError, TwolipError)
    assert issubclass(SandboxError, TwolipError)


def test_a_memory_limit_below_the_worker_footprint_is_reported(grid: np.ndarray) -> None:
    with (
        FeatureSandbox(SandboxLimits(memory_mb=64), workers=1) as sandbox,
        pytest.raises(SandboxError, match="memory_mb=64 leaves no room"),
    ):
        sandbox.evaluate_grid([GOOD], grid)


def test_a_closed_sandbox_refuses_work(grid: np.ndarray) -> None:
    sandbox = FeatureSandbox(LIMITS, workers=1)
    assert_good_still_works(sandbox, grid)
    (pid,) = sandbox.worker_pids
    tmpdir = sandbox._pool.tmpdir
    sandbox.close()
    assert sandbox.worker_pids == []
    with pytest.raises(ProcessLookupError):
        os.kill(pid, 0)
    assert tmpdir is not None
    assert not Path(tmpdir).exists()
    with pytest.raises(SandboxError, match="closed"):
        sandbox.evaluate_grid([GOOD], grid)
    sandbox.close()


def test_a_batch_of_looping_features_is_cut_by_the_call_budget(grid: np.ndarray) -> None:
    limits = SandboxLimits(memory_mb=256, wall_seconds_per_feature=1.0, wall_seconds_per_call=1.5)
    spins = [f"def f(s, a):\n    x = {k}\n    while True:\n        x += 1\n" for k in range(6)]
    with FeatureSandbox(limits, workers=2) as sandbox:
        sandbox.start()
        t0 = time.monotonic()
        outcomes = sandbox.evaluate_grid([*spins, GOOD], grid)
        took = time.monotonic() - t0
        assert took < 3.5, f"six 1 s features on two workers should stop at 1.5 s, took {took}"
        assert all(o.values is None for o in outcomes[:6])
        assert sum("budget" in str(o.error) for o in outcomes) >= 2
        again = sandbox.evaluate_grid([GOOD], grid)  # the next call has its own budget
        assert again[0].values is not None


def _killing_spawns(monkeypatch: pytest.MonkeyPatch, how_many: int) -> list[int]:
    """Make the first ``how_many`` workers the sandbox starts die at once (SIGKILL), before
    they can report ready; the pids killed."""
    from twolip.features.workers import WorkerPool

    spawn = WorkerPool.spawn
    killed: list[int] = []

    def spawn_and_kill(self: WorkerPool) -> Any:
        worker = spawn(self)
        if len(killed) < how_many:
            worker.proc.kill()
            killed.append(worker.proc.pid)
        return worker

    monkeypatch.setattr(WorkerPool, "spawn", spawn_and_kill)
    return killed


def test_a_worker_killed_while_starting_is_replaced(
    grid: np.ndarray, monkeypatch: pytest.MonkeyPatch
) -> None:
    killed = _killing_spawns(monkeypatch, 2)
    with FeatureSandbox(LIMITS, workers=1) as sandbox:
        assert_good_still_works(sandbox, grid)
        assert len(killed) == 2
        assert not set(killed) & set(sandbox.worker_pids)


def test_workers_that_never_start_still_stop_the_sandbox(
    grid: np.ndarray, monkeypatch: pytest.MonkeyPatch
) -> None:
    from twolip.features.workers import START_RETRIES

    killed = _killing_spawns(monkeypatch, 100)
    with FeatureSandbox(LIMITS, workers=1) as sandbox, pytest.raises(SandboxError) as err:
        sandbox.evaluate_grid([GOOD], grid)
    assert "exited before it was ready" in str(err.value)
    assert f"{START_RETRIES} replacements" in str(err.value)
    assert len(killed) == START_RETRIES + 1


def test_sandbox_workers_exit_when_their_parent_is_killed(tmp_path: Path) -> None:
    """kill -9 of the process that owns a sandbox leaves no worker behind: each worker reads
    its requests from a pipe whose writing end dies with the parent."""
    script = tmp_path / "owner.py"
    script.write_text(
        "import sys, time\n"
        "from twolip.features.sandbox import FeatureSandbox\n"
        "box = FeatureSandbox(workers=2)\n"
        "box.start()\n"
        "print(' '.join(map(str, box.worker_pids)), flush=True)\n"
        "time.sleep(600)\n"
    )
    owner = subprocess.Popen(
        [sys.executable, str(script)], stdout=subprocess.PIPE, text=True, cwd=tmp_path
    )
    try:
        assert owner.stdout is not None
        pids = [int(p) for p in owner.stdout.readline().split()]
        assert len(pids) == 2 and all(_alive(p) for p in pids)
        owner.kill()  # SIGKILL: no cleanup code of the owner runs
        owner.wait(timeout=30)
        deadline = time.monotonic() + 20
        while any(_alive(p) for p in pids) and time.monotonic() < deadline:
            time.sleep(0.1)
        assert not [p for p in pids if _alive(p)], "sandbox workers outlived their owner"
    finally:
        if owner.poll() is None:
            owner.kill()


def _alive(pid: int) -> bool:
    """Whether ``pid`` is a live process (not a zombie waiting to be reaped)."""
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (FileNotFoundError, ProcessLookupError, IndexError):
        return False
    return state != "Z"
