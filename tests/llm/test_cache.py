"""The SQLite response cache: round trips, persistence, first-write-wins, concurrent processes."""

from __future__ import annotations

import multiprocessing
import os
import shutil
import sqlite3
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

import pytest

import twolip
from twolip.errors import CacheFileError, TwolipError
from twolip.llm.cache import CachedResponse, ResponseCache

REQUEST = {"model": "gpt-4.1", "messages": [{"role": "user", "content": "hi"}], "seed": 0}


def test_round_trip(tmp_path: Path) -> None:
    with ResponseCache(tmp_path / "c.sqlite") as cache:
        assert cache.get("k1") is None
        assert len(cache) == 0
        cache.put("k1", REQUEST, "reply ✓", 12, 3)
        hit = cache.get("k1")
        assert len(cache) == 1
        assert "k1" in cache
        assert "k2" not in cache
    assert isinstance(hit, CachedResponse)
    assert (hit.key, hit.model, hit.text) == ("k1", "gpt-4.1", "reply ✓")
    assert (hit.prompt_tokens, hit.completion_tokens) == (12, 3)
    assert hit.request == REQUEST
    assert hit.created.endswith("+00:00")


def test_persists_and_reopens(tmp_path: Path) -> None:
    path = tmp_path / "deep" / "folder" / "c.sqlite"  # missing folders are created
    with ResponseCache(path) as cache:
        cache.put("k", REQUEST, "kept", 1, 1)
    cache = ResponseCache(path)
    cache.close()
    hit = cache.get("k")  # a closed cache reopens on use
    cache.close()
    assert hit is not None
    assert hit.text == "kept"


def test_first_write_wins(tmp_path: Path) -> None:
    with ResponseCache(tmp_path / "c.sqlite") as cache:
        cache.put("k", REQUEST, "first", 1, 1)
        cache.put("k", REQUEST, "second", 2, 2)
        hit = cache.get("k")
        assert len(cache) == 1
    assert hit is not None
    assert hit.text == "first"


def test_wal_mode_and_schema(tmp_path: Path) -> None:
    path = tmp_path / "c.sqlite"
    ResponseCache(path).close()
    conn = sqlite3.connect(path)
    try:
        assert conn.execute("PRAGMA journal_mode").fetchone()[0] == "wal"
        columns = {row[1] for row in conn.execute("PRAGMA table_info(responses)")}
    finally:
        conn.close()
    assert columns == {
        "key",
        "model",
        "request",
        "response",
        "prompt_tokens",
        "completion_tokens",
        "created",
    }


def test_not_a_database(tmp_path: Path) -> None:
    path = tmp_path / "c.sqlite"
    path.write_bytes(b"this is not an sqlite file, just some bytes " * 50)
    with pytest.raises(CacheFileError) as info:
        ResponseCache(path)
    assert str(path) in str(info.value)
    assert "delete the file" in str(info.value)
    assert isinstance(info.value, TwolipError)


def test_path_is_a_folder(tmp_path: Path) -> None:
    with pytest.raises(CacheFileError, match="cache_path"):
        ResponseCache(tmp_path)


def _writer(path: str, worker: int, count: int, ready: Any, go: Any) -> None:
    """Child process: distinct keys of its own, plus keys every worker writes."""
    with ResponseCache(path) as cache:
        ready.release()
        if not go.wait(timeout=60):
            raise RuntimeError("the start signal never came")
        for i in range(count):
            cache.put(f"w{worker}-{i}", {"model": f"m{worker}"}, f"text {worker} {i}", i, worker)
            cache.put(f"shared-{i}", {"model": "shared"}, f"shared {i} by {worker}", i, worker)
            if cache.get(f"w{worker}-{i}") is None:
                raise RuntimeError(f"worker {worker} lost its own write {i}")


def test_concurrent_processes(tmp_path: Path) -> None:
    path = tmp_path / "c.sqlite"
    workers, count = 4, 40
    context = multiprocessing.get_context("spawn")
    ready, go = context.Semaphore(0), context.Event()
    processes = [
        context.Process(target=_writer, args=(str(path), w, count, ready, go))
        for w in range(workers)
    ]
    for process in processes:
        process.start()
    for _ in processes:  # every worker has opened the file: now they all write at once
        assert ready.acquire(timeout=60)
    go.set()
    for process in processes:
        process.join(timeout=60)
    assert [p.exitcode for p in processes] == [0] * workers
    with ResponseCache(path) as cache:
        assert len(cache) == workers * count + count
        for w in range(workers):
            for i in range(count):
                hit = cache.get(f"w{w}-{i}")
                assert hit is not None
                assert (hit.text, hit.model, hit.completion_tokens) == (f"text {w} {i}", f"m{w}", w)
        shared = cache.get("shared-0")
        assert shared is not None
        assert shared.text.startswith("shared 0 by ")
    conn = sqlite3.connect(path)
    try:
        assert conn.execute("PRAGMA integrity_check").fetchone()[0] == "ok"
    finally:
        conn.close()


_READ_ONLY_CHECK = """
import sys
from twolip.errors import CacheFileError
from twolip.llm.cache import ResponseCache
cache = ResponseCache(sys.argv[1])
print(len(cache), cache.get("k").text)
try:
    cache.put("k2", {"model": "m"}, "new", 1, 1)
except CacheFileError as exc:
    print("refused:", exc)
try:
    cache.check_writable()
except CacheFileError as exc:
    print("not writable:", exc)
"""


def _as_unprivileged(argv: list[str]) -> list[str]:
    """Root writes through any permission; the check runs as ``nobody`` then (via setpriv)."""
    if os.geteuid() != 0:
        return argv
    setpriv = shutil.which("setpriv")
    if setpriv is None:
        pytest.skip("running as root without setpriv: a read-only folder cannot be made")
    return [setpriv, "--reuid=65534", "--regid=65534", "--clear-groups", *argv]


def _run_unprivileged(script: str, path: Path) -> str:
    """The standard output of ``script`` run on ``path`` by a user the folder's modes bind."""
    src = Path(twolip.__file__).resolve().parents[1]
    run = subprocess.run(
        _as_unprivileged([sys.executable, "-c", script, str(path)]),
        capture_output=True,
        text=True,
        env={**os.environ, "PYTHONPATH": str(src)},
        timeout=120,
        cwd="/",
    )
    assert run.returncode == 0, run.stderr
    return run.stdout


def test_a_cache_in_a_read_only_folder_still_answers_and_refuses_writes_clearly() -> None:
    folder = Path(tempfile.mkdtemp(prefix="twolip-ro-"))  # not under root's private tmp_path
    try:
        path = folder / "c.sqlite"
        with ResponseCache(path) as cache:
            cache.put("k", REQUEST, "kept", 1, 1)
        path.chmod(0o444)
        folder.chmod(0o555)
        lines = _run_unprivileged(_READ_ONLY_CHECK, path).splitlines()
        assert lines[0] == "1 kept"
        assert lines[1].startswith("refused:") and "opened read-only" in lines[1]
        assert lines[2].startswith("not writable:") and "no request was sent" in lines[2]
        assert sorted(p.name for p in folder.iterdir()) == ["c.sqlite"]  # nothing left behind
    finally:
        folder.chmod(0o755)
        shutil.rmtree(folder)


_READ_ONLY_OPEN = """
import sys
from twolip.errors import CacheFileError
from twolip.llm.cache import ResponseCache
try:
    ResponseCache(sys.argv[1]).get("k")
except CacheFileError as exc:
    print("refused:", exc)
"""


def test_a_read_only_copy_with_a_pending_log_says_to_copy_it_not_to_delete_it() -> None:
    folder = Path(tempfile.mkdtemp(prefix="twolip-ro-"))
    folder.chmod(0o755)  # others may enter it (the check runs as nobody under root)
    try:
        live = folder / "live.sqlite"
        writer = ResponseCache(live)
        writer.put("k", REQUEST, "kept", 1, 1)  # the row is in the log until the last close
        archive = folder / "archive"
        archive.mkdir()
        for suffix in ("", "-wal"):
            shutil.copyfile(f"{live}{suffix}", archive / f"c.sqlite{suffix}")
        writer.close()
        for copy in archive.iterdir():
            copy.chmod(0o444)
        archive.chmod(0o555)
        out = _run_unprivileged(_READ_ONLY_OPEN, archive / "c.sqlite")
        assert "refused:" in out and "copy the file" in out, out
        assert "delete the file" not in out
    finally:
        for path in (folder, folder / "archive"):
            if path.exists():
                path.chmod(0o755)
        shutil.rmtree(folder)


def test_a_folder_this_user_cannot_enter_is_named_as_a_permission_problem() -> None:
    folder = Path(tempfile.mkdtemp(prefix="twolip-ro-"))  # 0700: nobody cannot enter it
    try:
        with ResponseCache(folder / "c.sqlite") as cache:
            cache.put("k", REQUEST, "kept", 1, 1)
        if os.geteuid() != 0:
            folder.chmod(0o000)  # its owner cannot enter it either
        out = _run_unprivileged(_READ_ONLY_OPEN, folder / "c.sqlite")
        assert "refused:" in out and "fix the permissions" in out, out
        assert "delete the file" not in out
    finally:
        folder.chmod(0o700)
        shutil.rmtree(folder)
