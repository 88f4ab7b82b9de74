"""Sweeps: a killed worker is not a result, a damaged database is never overwritten,
concurrent sweeps share the units, and impossible sweeps are refused before anything runs."""

from __future__ import annotations

import hashlib
import os
import signal
import sqlite3
import threading
import time
from collections import Counter
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pytest

from twolip.cli import main
from twolip.errors import ResultStoreError, SweepError
from twolip.experiments.methods import METHODS, Method, MethodOutput
from twolip.experiments.sweep import ResultStore, grid_units, run_sweep
from twolip.experiments.unit import Unit

RUNS: Counter[str] = Counter()
_LOCK = threading.Lock()


def _click_corner(codes: object, rng: np.random.Generator) -> tuple[int, int]:
    return (0, 0)


def _killer(unit: Unit, demo_ids: list[int]) -> MethodOutput:
    """Kills its own worker process (as the OOM killer would) the first time a marker is absent."""
    marker = unit.option("kill_marker", None)
    if marker and not os.path.exists(marker):
        Path(marker).write_text("killed once")
        os.kill(os.getpid(), signal.SIGKILL)
    return MethodOutput(act=_click_corner)


def _counted(unit: Unit, demo_ids: list[int]) -> MethodOutput:
    with _LOCK:
        RUNS[unit.key] += 1
    time.sleep(float(unit.option("sleep", 0.0)))
    if unit.option("fail", False):
        raise RuntimeError("the method's own failure")
    return MethodOutput(act=_click_corner)


@pytest.fixture(autouse=True)
def _test_methods(monkeypatch: pytest.MonkeyPatch) -> None:
    """Registered for each test only (the pool's forked workers inherit them), so the registry's
    contract tests never meet a method that kills its own process."""
    monkeypatch.setitem(METHODS, "test-killer", Method("test-killer", _killer))
    monkeypatch.setitem(METHODS, "test-counted", Method("test-counted", _counted))


def _units(method: str, n: int, **options: object) -> list[Unit]:
    opts = tuple(sorted(options.items()))
    return [
        Unit("TwoPileNim", method, 1, s, generated=0, horizon=3, options=opts) for s in range(n)
    ]


def test_killed_worker_is_not_an_error_record_and_the_rerun_finishes(tmp_path: Path) -> None:
    store = ResultStore(tmp_path / "results.sqlite")
    marker = str(tmp_path / "killed")
    units = _units("test-killer", 4, kill_marker=marker)
    first = run_sweep(units, store, jobs=2, infra_retries=0)
    assert os.path.exists(marker), "the worker was killed"
    assert first.unfinished, "the killed unit is left unfinished"
    assert all("worker process died" in why for _, why in first.unfinished)
    assert all(r["status"] == "ok" for r in store.records()), "no error record from the kill"
    assert len(store.records()) == 4 - len(first.unfinished)
    second = run_sweep(units, store, jobs=2)
    assert not second.unfinished and len(second) == len(first.unfinished)
    records = store.records()
    assert len(records) == 4 and all(r["status"] == "ok" for r in records)


def test_killed_worker_is_retried_in_the_same_run(tmp_path: Path) -> None:
    store = ResultStore(tmp_path / "results.sqlite")
    units = _units("test-killer", 3, kill_marker=str(tmp_path / "killed"))
    ran = run_sweep(units, store, jobs=2)
    assert not ran.unfinished and len(ran) == 3
    assert all(r["status"] == "ok" for r in store.records())


def test_a_unit_past_its_timeout_is_stopped_and_left_unfinished(tmp_path: Path) -> None:
    store = ResultStore(tmp_path / "results.sqlite")
    slow = _units("test-counted", 1, sleep=60.0, tag="slow")
    quick = _units("test-counted", 3, tag="quick")
    t0 = time.perf_counter()
    # 6 s: well past a quick unit's run, its fresh worker's start-up included, on a loaded machine
    ran = run_sweep(slow + quick, store, jobs=2, unit_timeout_s=6.0)
    assert time.perf_counter() - t0 < 30, "the slow unit was not stopped"
    assert [u for u, _ in ran.unfinished] == slow
    assert "unit timeout" in ran.unfinished[0][1]
    assert sorted(r["seed"] for r in store.records()) == [0, 1, 2], "the quick units all ran"
    assert all(r["status"] == "ok" for r in store.records())


def test_method_errors_are_records_and_rerun_on_request(tmp_path: Path) -> None:
    store = ResultStore(tmp_path / "results.sqlite")
    units = _units("test-counted", 2, fail=True)
    pool = ThreadPoolExecutor(1)
    run_sweep(units, store, executor=pool)
    assert [r["status"] for r in store.records()] == ["error", "error"]
    assert run_sweep(units, store, executor=pool) == []
    again = run_sweep(units, store, executor=pool, retry_errors=True)
    assert len(again) == 2 and all(RUNS[u.key] == 2 for u in units)
    pool.shutdown()


def test_an_environment_error_an_earlier_version_recorded_is_not_a_finished_unit(
    tmp_path: Path,
) -> None:
    store = ResultStore(tmp_path / "results.sqlite")
    stale, failed = _units("test-counted", 2)
    stale_error = {**stale.to_json(), "status": "error"}
    store.put(stale, {**stale_error, "error": "MissingAPIKeyError: no API key: expected ..."})
    failed_error = {**failed.to_json(), "status": "error"}
    store.put(failed, {**failed_error, "error": "RuntimeError: the method's own failure"})
    assert store.done() == {failed.key}
    assert not store.claim(failed.key, "someone")  # (a claim on the stale one would hold it)
    pool = ThreadPoolExecutor(1)
    ran = run_sweep([stale, failed], store, executor=pool)
    pool.shutdown()
    assert [r["status"] for r in ran] == ["ok"] and (RUNS[stale.key], RUNS[failed.key]) == (1, 0)
    assert store.done() == {stale.key, failed.key}


def _failures_in_threads(work: Callable[[], object], n: int) -> list[BaseException]:
    """Run ``work`` in ``n`` threads at once; what each raised (a thread's exception is
    otherwise only printed)."""
    failures: list[BaseException] = []
    start = threading.Barrier(n)

    def run() -> None:
        try:
            start.wait()
            work()
        except BaseException as exc:
            failures.append(exc)

    threads = [threading.Thread(target=run) for _ in range(n)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(60)
    return failures


def test_concurrent_sweeps_share_the_units(tmp_path: Path) -> None:
    units = _units("test-counted", 8, sleep=0.2, tag="share")
    results: list[int] = []

    def sweep() -> None:
        with ThreadPoolExecutor(1) as pool:
            store = ResultStore(tmp_path / "results.sqlite")
            results.append(len(run_sweep(units, store, jobs=1, executor=pool)))

    assert _failures_in_threads(sweep, 2) == [] and len(results) == 2, "both sweeps returned"
    assert [RUNS[u.key] for u in units] == [1] * 8, "every unit ran exactly once"
    assert 0 not in results and sum(results) == 8, "both sweeps did part of the work"


def test_stores_opening_a_new_file_at_once_all_get_it(tmp_path: Path) -> None:
    """Switching a new file to WAL needs it alone, and SQLite answers a second opener at that
    moment with "locked" without waiting: each store retries, so none fails."""
    for trial in range(60):
        path = tmp_path / f"results{trial}.sqlite"
        failures = _failures_in_threads(lambda path=path: ResultStore(path).done(), 4)
        assert failures == [], f"trial {trial}: {failures}"


def test_expired_claim_is_taken_over(tmp_path: Path) -> None:
    store = ResultStore(tmp_path / "results.sqlite")
    t0 = time.monotonic()
    assert store.claim("k", "dead-owner", lease_s=3.0)
    assert not store.claim("k", "me")
    time.sleep(max(0.0, t0 + 3.1 - time.monotonic()))
    assert store.claim("k", "me")
    assert not store.claim("k", "dead-owner"), "the new owner holds it now"


def test_a_claim_of_a_dead_local_sweep_is_void_at_once(tmp_path: Path) -> None:
    import socket
    import subprocess
    import sys

    gone = subprocess.Popen([sys.executable, "-c", "pass"])
    gone.wait()
    store = ResultStore(tmp_path / "results.sqlite")
    assert store.claim("k", f"{socket.gethostname()}:{gone.pid}:dead", lease_s=3600)
    assert store.claim("k", "me"), "the owner's process is gone: its claim does not hold"
    assert store.claim("j", f"{socket.gethostname()}:{os.getpid()}:alive", lease_s=3600)
    assert not store.claim("j", "me"), "a live owner's claim holds"
    assert store.claim("h", f"elsewhere.example:{gone.pid}:x", lease_s=3600)
    assert not store.claim("h", "me"), "another machine's claim holds until it expires"


# ------------------------------------------------------------------------------ damaged files
def _small_store(tmp_path: Path) -> Path:
    store = ResultStore(tmp_path / "results.sqlite")
    with ThreadPoolExecutor(1) as pool:
        run_sweep(_units("test-counted", 3, tag="db"), store, executor=pool)
    return store.path


def _digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


CURVES = ["curves", "--tasks", "TwoPileNim", "--methods", "test-counted", "--num-demos", "1"]


@pytest.mark.parametrize("damage", ["random-bytes", "truncated", "garbled-pages"])
def test_damaged_database_is_reported_and_left_untouched(
    damage: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = _small_store(tmp_path)
    data = path.read_bytes()
    rng = np.random.default_rng(0)
    if damage == "random-bytes":
        path.write_bytes(rng.bytes(len(data)))
    elif damage == "truncated":
        path.write_bytes(data[: len(data) // 2 + 100])
    else:
        path.write_bytes(data[:100] + rng.bytes(len(data) - 100))
    before = _digest(path)
    with pytest.raises(ResultStoreError, match="left untouched"):
        ResultStore(path).records()
    argv = [*CURVES, "--seeds", "1", "--jobs", "1", "--out", str(tmp_path), "--quiet"]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "Traceback" not in err
    assert str(path) in err and "mv " in err
    assert _digest(path) == before, "the damaged file was not written to"


@pytest.mark.parametrize(
    ("record", "expected"), [("not json", "not JSON"), ("[1, 2]", "a JSON list")]
)
def test_bad_record_names_the_file(record: str, expected: str, tmp_path: Path) -> None:
    path = _small_store(tmp_path)
    con = sqlite3.connect(path)
    con.execute("UPDATE results SET record = ? WHERE rowid = 1", (record,))
    con.commit()
    con.close()
    with pytest.raises(ResultStoreError, match=expected) as info:
        ResultStore(path).records()
    assert str(path) in str(info.value)


# ------------------------------------------------------------------------------ arguments
@pytest.mark.parametrize(
    ("extra", "expected"),
    [
        (["--methods", "no-such-method"], "unknown method"),
        (["--methods", "dsl:0"], "dsl:N"),
        (["--methods", "lpp:x"], "lpp:N"),
        (["--methods", "fcn:3"], "only dsl and lpp take a budget"),
        (["--num-demos", "0"], "cannot learn from 0"),
        (["--num-demos", "11"], "cannot learn from 11"),
    ],
)
def test_impossible_sweeps_are_refused_up_front(
    extra: list[str], expected: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "s"
    argv = ["curves", "--tasks", "TwoPileNim", "--seeds", "1", "--out", str(out), "--quiet"]
    assert main([*argv, *extra]) == 2
    err = capsys.readouterr().err.strip()
    assert expected in err and len(err.splitlines()) == 1
    assert not (out / "results.sqlite").exists(), "nothing ran"


@pytest.mark.parametrize("demos", ["0,0", "0,,1", "1,1"])
def test_bad_demo_lists_exit_2(demos: str, tmp_path: Path) -> None:
    with pytest.raises(SystemExit) as info:
        main(["curves", "--num-demos", demos, "--out", str(tmp_path)])
    assert info.value.code == 2
    with pytest.raises(SystemExit) as info:
        main(["learn", "TwoPileNim", "--demos", demos])
    assert info.value.code == 2


def test_grid_units_refuses_bad_counts() -> None:
    with pytest.raises(SweepError):
        grid_units(["TwoPileNim"], ["fcn"], [1, 1], 1, generated=0)
    with pytest.raises(SweepError):
        grid_units(["TwoPileNim"], ["fcn"], [1], 0, generated=0)


def test_jobs_are_clamped_to_the_work(tmp_path: Path) -> None:
    store = ResultStore(tmp_path / "results.sqlite")
    t0 = time.perf_counter()
    ran = run_sweep(_units("test-counted", 2, tag="jobs"), store, jobs=99_999_999_999)
    assert len(ran) == 2 and time.perf_counter() - t0 < 60


def test_training_on_the_test_split_warns(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "m.json"
    argv = ["learn", "TwoPileNim", "--demos", "10", "--programs", "20", "--out", str(out)]
    assert main([*argv, "--quiet"]) == 0
    assert "held-out test split" in capsys.readouterr().err


_CONCURRENT = """
import sys, time
from pathlib import Path
from twolip.cli import main
from twolip.experiments.methods import METHODS, Method, MethodOutput

def logged(unit, demo_ids):
    with open(sys.argv[1], "a") as fh:
        fh.write(f"{unit.seed}\\n")
    time.sleep(0.3)
    return MethodOutput(act=lambda codes, rng: (0, 0))

METHODS["test-logged"] = Method("test-logged", logged)
sys.exit(main(["curves", "--tasks", "TwoPileNim", "--methods", "test-logged", "--num-demos", "1",
               "--seeds", "8", "--generated", "0", "--jobs", "1", "--quiet", "--out", sys.argv[2]]))
"""


def test_two_sweep_processes_into_one_folder_share_the_units(tmp_path: Path) -> None:
    import subprocess
    import sys

    log, out = tmp_path / "ran.log", tmp_path / "sweep"
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)}
    procs = [
        subprocess.Popen(
            [sys.executable, "-c", _CONCURRENT, str(log), str(out)],
            env=env,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE,
        )
        for _ in range(2)
    ]
    for p in procs:
        assert p.wait(120) == 0, p.stderr.read() if p.stderr else ""
    seeds = sorted(int(line) for line in log.read_text().split())
    assert seeds == list(range(8)), "every unit ran exactly once across the two sweeps"
    assert len(ResultStore(out / "results.sqlite").records()) == 8


_DRIVER = """
import os, sys, time
from twolip.experiments.sweep import _pool
pool = _pool(2)
for fut in [pool.submit(os.getpid) for _ in range(8)]:
    fut.result()
print(" ".join(map(str, sorted(pool._processes))), flush=True)
time.sleep(600)
"""


def _gone(pid: int) -> bool:
    """No such process, or only its zombie left (it has exited)."""
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] == "Z"
    except (FileNotFoundError, ProcessLookupError):
        return True


def test_pool_workers_exit_when_their_driver_is_killed() -> None:
    """kill -9 of a sweep's driver: its idle pool workers, blocked reading the call queue,
    notice the dead parent and exit instead of living on."""
    import subprocess
    import sys

    driver = subprocess.Popen([sys.executable, "-c", _DRIVER], stdout=subprocess.PIPE, text=True)
    try:
        assert driver.stdout is not None
        workers = [int(p) for p in driver.stdout.readline().split()]
        assert workers and not any(_gone(p) for p in workers)
        driver.kill()
        driver.wait(timeout=10)
        deadline = time.monotonic() + 15
        while time.monotonic() < deadline and not all(_gone(p) for p in workers):
            time.sleep(0.2)
        left = [p for p in workers if not _gone(p)]
    finally:
        driver.kill()
    for pid in left:  # clean up after a failure
        os.kill(pid, signal.SIGKILL)
    assert left == [], "pool workers outlived their killed driver"


def test_an_impossible_budget_is_refused_even_where_its_method_would_be_skipped(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    """Without PyTorch ``fcn`` is skipped, but ``fcn:3`` is no method on any installation."""
    from twolip.experiments import drive

    monkeypatch.setattr(drive, "torch_available", lambda: False)
    argv = ["curves", "--tasks", "TwoPileNim", "--methods", "fcn:3", "--out", str(tmp_path / "s")]
    assert main(argv) == 2
    assert "only dsl and lpp take a budget" in capsys.readouterr().err
