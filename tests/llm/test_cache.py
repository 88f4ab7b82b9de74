"""The SQLite response cache: round trips, persistence, first-write-wins, concurrent processes."""

from __future__ import annotations

import multiprocessing
import sqlite3
from pathlib import Path
from typing import Any

import pytest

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
