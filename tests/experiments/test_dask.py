"""Sweeps on a real Dask cluster (LocalCluster, not a mock): the same records as the local pool,
written by the driver alone, and a driver killed mid-sweep resumes where it stopped."""

from __future__ import annotations

import os
import signal
import sqlite3
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from twolip.cli import main
from twolip.experiments.dask_executor import SchedulerError, open_executor
from twolip.experiments.sweep import ResultStore, grid_units, run_sweep
from twolip.experiments.unit import Unit

distributed = pytest.importorskip("distributed")

ROOT = Path(__file__).resolve().parents[2]
SAME = ("test_success", "train_success", "features", "rule", "demonstrations", "status")
SWEEP = [
    "curves",
    "--tasks",
    "TwoPileNim",
    "--methods",
    "dsl:50",
    "--num-demos",
    "1,2",
    "--seeds",
    "3",
    "--generated",
    "0",
]


@pytest.fixture(scope="module")
def cluster() -> Iterator[Any]:
    """One worker thread in this process, reachable over TCP by other processes."""
    with distributed.LocalCluster(
        n_workers=1,
        threads_per_worker=1,
        processes=False,
        protocol="tcp",
        dashboard_address=":0",
    ) as c:
        yield c


def _rows(path: Path) -> dict[str, tuple[str, float]]:
    """Key -> (record, finished_at); empty while the driver has not made the table yet."""
    con = sqlite3.connect(path, timeout=30)
    try:
        rows = con.execute("SELECT key, record, finished_at FROM results").fetchall()
    except sqlite3.OperationalError:
        return {}
    finally:
        con.close()
    return {k: (rec, t) for k, rec, t in rows}


def _by_key(records: list[dict[str, Any]]) -> dict[str, dict[str, Any]]:
    return {Unit.of_record(r).key: r for r in records}


ABLATE = [
    "ablate",
    "--tasks",
    "TwoPileNim",
    "--num-demos",
    "1",
    "--seeds",
    "1",
    "--max-rounds",
    "1",
    "--repair-task",
    "TwoPileNim",
    "--generated",
    "0",
]


@pytest.mark.parametrize(
    ("sweep", "count", "table"), [(SWEEP, 6, "results.md"), (ABLATE, 4, "ablation.md")]
)
def test_dask_sweep_gives_the_records_of_the_local_pool(
    tmp_path: Path, cluster: Any, sweep: list[str], count: int, table: str
) -> None:
    local, dask = tmp_path / "local", tmp_path / "dask"
    assert main([*sweep, "--out", str(local), "--jobs", "1", "-q"]) == 0
    argv = [
        *sweep,
        "--out",
        str(dask),
        "--executor",
        "dask",
        "--scheduler",
        cluster.scheduler_address,
    ]
    assert main([*argv, "-q"]) == 0
    a = _by_key(ResultStore(local / "results.sqlite").records())
    b = _by_key(ResultStore(dask / "results.sqlite").records())
    assert len(a) == len(b) == count
    for key, rec in a.items():
        assert {f: rec[f] for f in SAME} == {f: b[key][f] for f in SAME}
    # the tables come from the driver's store as with the local pool
    assert (dask / table).read_text() == (local / table).read_text()


def test_a_killed_dask_sweep_resumes(tmp_path: Path, cluster: Any) -> None:
    out = tmp_path / "sweep"
    store = out / "results.sqlite"
    argv = [*SWEEP, "--seeds", "4", "--out", str(out), "--executor", "dask"]
    argv += ["--scheduler", cluster.scheduler_address]
    env = {**os.environ, "PYTHONPATH": str(ROOT / "src")}
    driver = subprocess.Popen(
        [sys.executable, "-m", "twolip", *argv],
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and driver.poll() is None:
            if store.exists() and _rows(store):
                break
            time.sleep(0.02)
        assert driver.poll() is None, f"the sweep ended before it could be killed: {driver.stderr}"
        driver.send_signal(signal.SIGKILL)
        driver.wait(30)
    finally:
        if driver.poll() is None:
            driver.kill()
        if driver.stderr is not None:
            driver.stderr.close()
    before = _rows(store)
    assert 1 <= len(before) < 8, "killed mid-sweep: some units finished, not all"
    # resume on the same cluster: only the missing units run, finished rows are untouched
    resumed = subprocess.run(
        [sys.executable, "-m", "twolip", *argv], env=env, capture_output=True, text=True
    )
    assert resumed.returncode == 0, resumed.stderr
    assert f"8 units, {len(before)} already finished, {8 - len(before)} to run" in resumed.stderr
    after = _rows(store)
    assert len(after) == 8
    for key, row in before.items():
        assert after[key] == row
    # progress off a terminal: one line per unit with done/total
    assert f"units: {8 - len(before)}/{8 - len(before)} done" in resumed.stderr


def test_run_sweep_on_a_dask_executor_in_process(tmp_path: Path) -> None:
    """``open_executor`` with no address starts (and closes) a local cluster of its own."""
    store = ResultStore(tmp_path / "results.sqlite")
    units = grid_units(["TwoPileNim"], ["dsl:50"], [1], 2, generated=0)
    with open_executor("dask", jobs=1, processes=False, dashboard_address=":0") as pool:
        assert pool is not None
        fresh = run_sweep(units, store, executor=pool)
    assert sorted(r["seed"] for r in fresh) == [0, 1]
    assert all(r["status"] == "ok" for r in fresh)
    assert store.done() == {u.key for u in units}


def test_no_scheduler_at_the_address_is_one_clear_error() -> None:
    with (
        pytest.raises(SchedulerError, match=r"no Dask scheduler answered at tcp://127\.0\.0\.1:9"),
        open_executor("dask", scheduler="tcp://127.0.0.1:9", connect_timeout="1s"),
    ):
        pass


def test_a_scheduler_that_does_not_answer_leaves_no_results_folder(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    from twolip.experiments import dask_executor

    fast = dask_executor.check_scheduler_answers
    monkeypatch.setattr(
        "twolip.experiments.drive.check_scheduler_answers",
        lambda address: fast(address, connect_timeout="1s"),
    )
    out = tmp_path / "sweep"
    argv = [*SWEEP, "--out", str(out), "--executor", "dask", "--scheduler", "tcp://127.0.0.1:9"]
    assert main(argv) == 2
    assert "no Dask scheduler answered at tcp://127.0.0.1:9" in capsys.readouterr().err
    assert not out.exists(), "refused before the results folder is created"


def test_scheduler_without_dask_executor_is_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "unused"
    argv = [*SWEEP, "--out", str(out), "--scheduler", "tcp://127.0.0.1:9"]
    assert main(argv) == 2
    assert "--executor dask" in capsys.readouterr().err
    assert not out.exists(), "refused before the results folder is created"
