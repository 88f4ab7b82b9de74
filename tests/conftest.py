"""Shared fixtures: the reference data recorded from the original implementation, and a game
of a package outside twolip.

The reference data lives in ``../shared/ggg/`` beside the repository (CI has it there too); set
``TWOLIP_GGG_DATA`` to read it from elsewhere. Conformance tests fail, not skip, without it.

The example game FlagRun (``examples/flagrun``, the docs' "Your own task") is registered for
every test, so each test run over the registry runs over a game twolip does not ship.
"""

from __future__ import annotations

import json
import os
import sys
from collections.abc import Iterator, Sequence
from functools import cache
from pathlib import Path
from typing import Any

import pytest

from tests.llm_server import FakeOpenAIServer
from twolip.data import Demonstration, build_dataset
from twolip.features.featurize import featurize
from twolip.features.library import FeatureLibrary
from twolip.games import Game, register
from twolip.learner import PolicyLearner

REPO = Path(__file__).resolve().parents[1]
EXAMPLE_GAME_SRC = REPO / "examples" / "flagrun" / "src"

if str(EXAMPLE_GAME_SRC) not in sys.path:
    sys.path.append(str(EXAMPLE_GAME_SRC))
register("FlagRun", "twolip_flagrun:FlagRun")


def ggg_dir() -> Path:
    path = Path(os.environ.get("TWOLIP_GGG_DATA", REPO.parent / "shared" / "ggg"))
    if not (path / "RULES.md").exists():
        pytest.fail(
            f"reference data not found at {path}: expected ../shared/ggg beside the repository "
            "or TWOLIP_GGG_DATA pointing at it"
        )
    return path


@cache
def load_ggg(relpath: str) -> Any:
    """Parsed JSON file under the reference data folder, e.g. ``load_ggg('layouts/Chase.json')``."""
    return json.loads((ggg_dir() / relpath).read_text())


@pytest.fixture
def llm_env(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    """A key for local servers, no inherited base URL, and no default cache in the real home."""
    monkeypatch.setenv("OPENAI_API_KEY", "local")
    monkeypatch.delenv("OPENAI_BASE_URL", raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))


@pytest.fixture
def server() -> Iterator[FakeOpenAIServer]:
    """A loopback OpenAI-compatible server; unscripted requests get its default reply."""
    with FakeOpenAIServer() as fake:
        yield fake


@pytest.fixture
def silent_server() -> Iterator[FakeOpenAIServer]:
    """A loopback OpenAI-compatible server that answers only what a test scripts."""
    with FakeOpenAIServer(default=None) as fake:
        yield fake


def fit_library(
    learner: PolicyLearner, game: Game, demos: Sequence[Demonstration], library: FeatureLibrary
) -> PolicyLearner:
    """Level 1 then level 2 on the default dataset: what the pipeline does with a fixed library."""
    data = build_dataset(game, demos)
    return learner.fit(game, demos, data, featurize(game, data, library))


@pytest.fixture(scope="session")
def flagrun_site(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The example game's package installed with pip, as a user would, into a folder of its
    own: put it on PYTHONPATH and every twolip process finds FlagRun by its entry point."""
    import subprocess

    target = tmp_path_factory.mktemp("site")
    subprocess.run(
        [
            sys.executable,
            "-m",
            "pip",
            "install",
            "--quiet",
            "--no-deps",
            "--no-build-isolation",
            "--target",
            str(target),
            str(REPO / "examples" / "flagrun"),
        ],
        check=True,
        capture_output=True,
        timeout=300,
    )
    return target


@pytest.fixture(scope="session")
def nim_model_file(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A small model learned by the command line (TwoPileNim, demonstration 0, 60 programs),
    for the tests that damage copies of a model file; never modify it in place."""
    from twolip.cli import main

    out = tmp_path_factory.mktemp("nim-model") / "nim.json"
    argv = ["learn", "TwoPileNim", "--demos", "0", "--programs", "60", "--out", str(out)]
    assert main([*argv, "--quiet"]) == 0
    return out
