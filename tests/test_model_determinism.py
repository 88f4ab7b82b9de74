"""A model file is a function of its settings and seed: the same learning twice writes the same
bytes, and a game that is a copy of a built-in one under another name learns the same model
but for the name. Timings stay out of the file (in memory, in the log, in sweep records)."""

from __future__ import annotations

import hashlib
import json
import uuid
from collections.abc import Iterator
from pathlib import Path

import pytest

from twolip.cli import main
from twolip.games import get_game, register, unregister
from twolip.pipeline import LearnSettings, learn_policy
from twolip.policy.learned import TIMING_KEYS, LearnedPolicy


def _learned_bytes(task: str, settings: LearnSettings, path: Path) -> bytes:
    result = learn_policy(task, [0, 1], settings)
    try:
        assert result.policy.stats["learn_seconds"] >= 0  # measured, kept in memory
        result.policy.save(path)
    finally:
        result.policy.close()
    return path.read_bytes()


def _timing_fields(value: object) -> list[str]:
    if isinstance(value, dict):
        here = [k for k in value if k in TIMING_KEYS]
        return here + [k for v in value.values() for k in _timing_fields(v)]
    if isinstance(value, list):
        return [k for v in value for k in _timing_fields(v)]
    return []


def test_the_same_learn_command_twice_writes_the_same_bytes(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    digests = []
    for name in ("a.json", "b.json"):
        argv = ["learn", "TwoPileNim", "--demos", "0,1", "--rounds", "2", "-q"]
        assert main([*argv, "--out", str(tmp_path / name)]) == 0
        digests.append(hashlib.sha256((tmp_path / name).read_bytes()).hexdigest())
    assert digests[0] == digests[1]
    assert " s)" in capsys.readouterr().out  # the time is still told, on the terminal
    loaded = LearnedPolicy.load(tmp_path / "a.json")
    assert loaded.fingerprint() == digests[0]  # the file's hash, from the model loaded back
    loaded.close()
    model = json.loads((tmp_path / "a.json").read_text())
    assert _timing_fields(model) == []
    assert model["stats"]["strategies"]  # the trials are kept, without their seconds


@pytest.fixture
def copied_game() -> Iterator[tuple[str, str]]:
    """(built-in task, the same game registered under a random name)."""
    task = "TwoPileNim"
    name = "Copy" + uuid.uuid4().hex[:12]
    copy = type(name, (type(get_game(task)),), {})
    register(name, copy)
    try:
        yield task, name
    finally:
        unregister(name)


@pytest.mark.parametrize(
    "settings",
    [LearnSettings(rounds=2), LearnSettings(proposer="dsl", programs=200)],
    ids=["guided", "dsl"],
)
def test_a_copy_of_a_builtin_game_learns_a_byte_identical_model(
    copied_game: tuple[str, str], settings: LearnSettings, tmp_path: Path
) -> None:
    task, name = copied_game
    original = _learned_bytes(task, settings, tmp_path / "original.json")
    copy = _learned_bytes(name, settings, tmp_path / "copy.json")
    assert name.encode() in copy and name.encode() not in original
    assert copy.replace(name.encode(), task.encode()) == original
    again = LearnedPolicy.load(tmp_path / "copy.json")
    assert again.task == name and again.stats.get("learn_seconds") is None


def test_learning_and_saving_a_model_imports_neither_pydantic_nor_gymnasium(tmp_path: Path) -> None:
    """A `twolip learn` process pays for neither: the schema is read only to load a model, and
    the versions a model records come from the installed packages' metadata."""
    import subprocess
    import sys

    code = (
        "import sys\n"
        "from twolip.pipeline import LearnSettings, learn_policy\n"
        "from twolip.policy.learned import LearnedPolicy\n"
        "policy = learn_policy('TwoPileNim', [0], LearnSettings(workers=1)).policy\n"
        f"policy.save({str(tmp_path / 'm.json')!r})\n"
        "assert 'pydantic' not in sys.modules and 'gymnasium' not in sys.modules\n"
        f"again = LearnedPolicy.load({str(tmp_path / 'm.json')!r})\n"
        "assert 'pydantic' in sys.modules and again.fingerprint() == policy.fingerprint()\n"
        "print(again.to_json()['versions'])\n"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=False)
    assert done.returncode == 0, done.stderr
    assert "'scikit-learn': '" in done.stdout and "'gymnasium': '" in done.stdout
