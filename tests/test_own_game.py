"""A game twolip does not ship, used everywhere a built-in one is: FlagRun (examples/flagrun)
registered by a call in this process, and installed as a package whose entry point every twolip
process finds. Each way it learns, evaluates, reports, sweeps on the process pool and on Dask,
and runs as a ``twolip unit``."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import gymnasium
import pytest

from tests.conftest import EXAMPLE_GAME_SRC, REPO
from twolip.cli import main
from twolip.errors import RegistrationError, UnknownTaskError
from twolip.experiments.sweep import ResultStore
from twolip.games import Game, check_game, get_game, register, task_names, unregister

EXAMPLE = REPO / "examples" / "flagrun"
SWEEP = ["--methods", "dsl:100", "--num-demos", "2", "--seeds", "2", "--generated", "5"]
UNIT = {"method": "dsl:100", "num_demos": 2, "seed": 1, "generated": 5}


def _outcomes(folder: Path) -> dict[str, tuple[Any, ...]]:
    return {
        key: (r["status"], r["test_success"], r["generated_success"], r["rule"])
        for key, r in ResultStore(folder / "results.sqlite").keyed_records()
    }


# ------------------------------------------------------------------ registered by a call
@pytest.fixture
def by_call(monkeypatch: pytest.MonkeyPatch) -> Iterator[str]:
    """FlagRun registered under a new name; its module importable by worker processes."""
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join([str(EXAMPLE_GAME_SRC), str(REPO / "src")]))
    register("FlagRunByCall", "twolip_flagrun:FlagRun")
    yield "FlagRunByCall"
    unregister("FlagRunByCall")


def test_a_game_registered_by_a_call_works_everywhere(by_call: str, tmp_path: Path) -> None:
    assert by_call in task_names()
    game = get_game(by_call)
    assert game.name == by_call and type(game).__name__ == "FlagRun"
    check_game(by_call)
    env = gymnasium.make(f"twolip/{by_call}-v0", instance=2)
    assert env.unwrapped.game is game  # type: ignore[attr-defined]
    model = tmp_path / "model.json"
    assert main(["learn", by_call.lower(), "--num-demos", "5", "--out", str(model), "-q"]) == 0
    assert json.loads(model.read_text())["task"] == by_call
    assert main(["evaluate", str(model), "--generated", "10", "--json", "-q"]) == 0
    assert main(["report", str(model), "--generated", "5", "-q"]) == 0
    assert model.with_name("model-report.html").exists()
    pool, dask = tmp_path / "pool", tmp_path / "dask"
    assert (
        main(["curves", "--tasks", by_call, *SWEEP, "--jobs", "2", "--out", str(pool), "-q"]) == 0
    )
    pytest.importorskip("distributed")
    argv = ["curves", "--tasks", by_call, *SWEEP, "--jobs", "2", "--executor", "dask"]
    assert main([*argv, "--out", str(dask), "-q"]) == 0
    assert len(_outcomes(pool)) == 2 and _outcomes(pool) == _outcomes(dask)
    assert all(status == "ok" for status, *_ in _outcomes(pool).values())
    assert main(["unit", json.dumps({"task": by_call, **UNIT})]) == 0


def test_a_class_no_worker_can_import_is_refused_before_a_dask_sweep(tmp_path: Path) -> None:
    from twolip_flagrun import FlagRun

    class Local(FlagRun):
        """FlagRun, defined where no other process can import it."""

    register("LocalFlagRun", Local)
    try:
        check_game("LocalFlagRun")
        out = tmp_path / "sweep"
        argv = ["curves", "--tasks", "LocalFlagRun", *SWEEP, "--executor", "dask"]
        assert main([*argv, "--out", str(out)]) == 2
        assert not out.exists(), "refused before the results folder is made"
    finally:
        unregister("LocalFlagRun")


def test_registration_refuses_a_taken_or_ambiguous_name_and_a_non_game() -> None:
    from twolip_flagrun import FlagRun

    with pytest.raises(RegistrationError, match="task Chase is already registered"):
        register("Chase", FlagRun)
    with pytest.raises(
        RegistrationError, match="differs from the registered task Chase only by case"
    ):
        register("chase", FlagRun)
    with pytest.raises(RegistrationError, match=r"not a subclass of twolip\.games\.Game"):
        register("Thing", dict)  # type: ignore[arg-type]
    with pytest.raises(RegistrationError, match="expected a target 'module:Class'"):
        register("Thing", "no_colon_here")
    with pytest.raises(RegistrationError, match="a task name must be a letter"):
        register("2fast", FlagRun)
    register("Broken", "no_such_module_xyz:Game")
    try:
        with pytest.raises(
            RegistrationError, match="cannot be loaded from no_such_module_xyz:Game"
        ):
            get_game("Broken")
    finally:
        unregister("Broken")
    with pytest.raises(UnknownTaskError):
        get_game("Broken")
    assert isinstance(get_game("FlagRun"), Game)


# ------------------------------------------------------------------ installed with an entry point
def _twolip(site: Path, cwd: Path, *args: str) -> subprocess.CompletedProcess[str]:
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(site), str(REPO / "src")])}
    return subprocess.run(
        [sys.executable, "-m", "twolip", *args],
        cwd=cwd,
        env=env,
        capture_output=True,
        text=True,
        timeout=600,
    )


def test_an_installed_game_is_found_by_its_entry_point(flagrun_site: Path, tmp_path: Path) -> None:
    site = flagrun_site
    listed = _twolip(site, tmp_path, "games", "list")
    assert listed.returncode == 0, listed.stderr
    assert "FlagRun" in listed.stdout and "entry point of twolip-flagrun" in listed.stdout
    steps = [
        ["games", "check", "flagrun"],
        ["learn", "FlagRun", "--num-demos", "5", "--out", "model.json", "-q"],
        ["evaluate", "model.json", "--generated", "10", "--json"],
        ["report", "model.json", "--generated", "5", "-q"],
        ["curves", "--tasks", "FlagRun", *SWEEP, "--jobs", "2", "--out", "pool", "-q"],
        [
            "curves",
            "--tasks",
            "FlagRun",
            *SWEEP,
            "--jobs",
            "2",
            "--executor",
            "dask",
            "--out",
            "dask",
            "-q",
        ],
        ["unit", json.dumps({"task": "FlagRun", **UNIT})],
    ]
    for argv in steps:
        if "dask" in argv:
            pytest.importorskip("distributed")
        done = _twolip(site, tmp_path, *argv)
        assert done.returncode == 0, f"{argv}: {done.stderr}"
    assert json.loads(done.stdout)["status"] == "ok"
    assert _outcomes(tmp_path / "pool") == _outcomes(tmp_path / "dask")
    assert len(_outcomes(tmp_path / "pool")) == 2
