"""A shared limit on requests in flight per endpoint: across clients and processes, released
by a holder that dies, and measured at the (loopback) server."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import openai  # noqa: F401  (imported once here, so the threads start requests together)
import pytest

from tests.llm_server import FakeOpenAIServer
from twolip.llm.client import LLMClient
from twolip.llm.config import LLMConfig
from twolip.llm.endpoint_limit import EndpointLimiter, EndpointLimitError

ROOT = Path(__file__).resolve().parents[2]
DELAY = 0.5


def _max_overlap(starts: list[float], length: float) -> int:
    """The most windows [t, t + length) open at one moment."""
    return max(sum(1 for t in starts if t <= s < t + length) for s in starts)


def _burst(server: FakeOpenAIServer, tmp_path: Path, limit: int | None, n: int = 4) -> int:
    """``n`` clients in threads, one distinct request each; the overlap the server saw."""
    arrivals: list[float] = []

    def responder(body: dict[str, object]) -> dict[str, object]:
        arrivals.append(time.monotonic())
        return {"content": "ok", "delay": DELAY}

    server.responder = responder

    def ask(i: int) -> None:
        config = LLMConfig(
            base_url=server.base_url,
            cache_path=tmp_path / f"cache-{limit}.sqlite",
            slots_dir=tmp_path / "slots",
            max_concurrent=limit,
            timeout_s=10.0,
        )
        with LLMClient(config) as client:
            client.complete([{"role": "user", "content": f"question {i} (limit {limit})"}])

    threads = [threading.Thread(target=ask, args=(i,)) for i in range(n)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(60)
    assert len(arrivals) == n
    # server-side windows lie inside the client's slot, less a little clock slack
    return _max_overlap(arrivals, DELAY * 0.9)


def test_requests_in_flight_never_exceed_the_limit(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("OPENAI_API_KEY", "local")
    with FakeOpenAIServer() as server:
        assert _burst(server, tmp_path, limit=2) <= 2
        assert _burst(server, tmp_path, limit=1) == 1
        # the control: without a limit the same burst overlaps (the check can fail)
        assert _burst(server, tmp_path, limit=None) > 2


HOLD = """
import sys, time
from pathlib import Path
from twolip.llm.endpoint_limit import EndpointLimiter
with EndpointLimiter("http://x/v1", 1, Path(sys.argv[1])).slot():
    print("holding", flush=True)
    time.sleep(60)
"""


def test_a_killed_holder_frees_its_slot_and_processes_share_the_limit(tmp_path: Path) -> None:
    env = {**os.environ, "PYTHONPATH": str(ROOT / "src")}
    holder = subprocess.Popen(
        [sys.executable, "-c", HOLD, str(tmp_path)], env=env, stdout=subprocess.PIPE, text=True
    )
    try:
        assert holder.stdout is not None and holder.stdout.readline().strip() == "holding"
        waits: list[float] = []
        limiter = EndpointLimiter("http://x/v1", 1, tmp_path, sleep=waits.append)
        gate = threading.Event()

        def take() -> None:
            with limiter.slot():
                gate.set()

        taker = threading.Thread(target=take)
        taker.start()
        time.sleep(0.3)
        assert not gate.is_set(), "the other process holds the only slot"
        holder.send_signal(signal.SIGKILL)
        holder.wait(10)
        taker.join(10)
        assert gate.is_set(), "the dead holder's slot was freed by the kernel"
        assert waits, "it waited while the slot was held"
    finally:
        if holder.poll() is None:
            holder.kill()
        if holder.stdout is not None:
            holder.stdout.close()
    # another endpoint has slots of its own
    other = EndpointLimiter("http://y/v1", 1, tmp_path)
    assert other.folder != limiter.folder


@pytest.mark.parametrize("bad", [0, -1, True, 1.5])
def test_bad_limits_are_typed_errors(tmp_path: Path, bad: object) -> None:
    with pytest.raises(EndpointLimitError, match="--max-concurrent"):
        EndpointLimiter("http://x/v1", bad, tmp_path)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="--max-concurrent"):
        LLMConfig(max_concurrent=bad)  # type: ignore[arg-type]


def _ask(base_url: str, cache: str, slots: str, limit: int | None, i: int) -> None:
    """One request from a Dask task (module level: tasks are serialized)."""
    config = LLMConfig(
        base_url=base_url,
        cache_path=Path(cache),
        slots_dir=Path(slots),
        max_concurrent=limit,
        timeout_s=10.0,
    )
    with LLMClient(config) as client:
        client.complete([{"role": "user", "content": f"dask question {i} (limit {limit})"}])


def test_in_dask_workers_the_limit_spans_the_cluster(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Each task gets a slots folder of its own, so only the cluster's semaphore can hold the
    requests to one at a time (workers on different machines share no folder either)."""
    distributed = pytest.importorskip("distributed")
    monkeypatch.setenv("OPENAI_API_KEY", "local")
    arrivals: list[float] = []

    def responder(body: dict[str, object]) -> dict[str, object]:
        arrivals.append(time.monotonic())
        return {"content": "ok", "delay": DELAY}

    with (
        FakeOpenAIServer(responder=responder) as server,
        distributed.LocalCluster(
            n_workers=3, threads_per_worker=1, processes=False, dashboard_address=":0"
        ) as cluster,
        distributed.Client(cluster) as client,
    ):
        for limit in (1, None):
            arrivals.clear()
            futures = [
                client.submit(
                    _ask,
                    server.base_url,
                    str(tmp_path / f"cache-{limit}.sqlite"),
                    str(tmp_path / f"slots-{limit}-{i}"),
                    limit,
                    i,
                    pure=False,
                )
                for i in range(3)
            ]
            client.gather(futures)
            assert len(arrivals) == 3
            overlap = _max_overlap(arrivals, DELAY * 0.9)
            # limit 1: one at a time; no limit (the control): the workers do overlap
            assert overlap == 1 if limit == 1 else overlap > 1
