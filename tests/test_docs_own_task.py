"""The docs page "Your own task" is true: its game is the example package's file, and every
command and Python block on it runs (the package installed with pip, as the page says)."""

from __future__ import annotations

import os
import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

from tests.conftest import REPO

PAGE = REPO / "docs" / "your-own-task.md"
SNIPPET = re.compile(r'^--8<-- "([^"]+)"$', re.M)


def _blocks(kind: str) -> list[str]:
    return re.findall(rf"^```{kind}\n(.*?)^```", PAGE.read_text(), re.M | re.S)


def test_the_page_shows_the_example_game_whole() -> None:
    included = SNIPPET.findall(PAGE.read_text())
    assert included == ["examples/flagrun/src/twolip_flagrun/__init__.py"]
    assert (REPO / included[0]).exists()
    assert all((REPO / link).exists() for link in ["examples/flagrun/pyproject.toml"])


@pytest.fixture(scope="module")
def workdir(
    tmp_path_factory: pytest.TempPathFactory, flagrun_site: Path
) -> tuple[Path, dict[str, str]]:
    """A folder to run the page in, and the environment of the installed example package."""
    folder = tmp_path_factory.mktemp("own-task")
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(flagrun_site), str(REPO / "src")])}
    return folder, env


def test_every_command_on_the_page_runs(workdir: tuple[Path, dict[str, str]]) -> None:
    folder, env = workdir
    commands = [
        line[2:]
        for block in _blocks("console")
        for line in block.splitlines()
        if line.startswith("$ ")
    ]
    assert len(commands) >= 12
    bin_dir = Path(sys.executable).parent
    for command in commands:
        argv = shlex.split(command)
        if argv[:2] == ["pip", "install"]:
            assert argv[-1] == "examples/flagrun"  # installed by the flagrun_site fixture
            continue
        if argv[0] == "twolip":
            argv = [str(bin_dir / "twolip"), *argv[1:]]
        done = subprocess.run(
            argv, cwd=folder, env=env, capture_output=True, text=True, timeout=600
        )
        assert done.returncode == 0, f"$ {command}\n{done.stdout}\n{done.stderr}"
        if argv[1:3] == ["show", "flagrun-expert.json"]:
            rule = re.search(r"^MAP rule: (.*)$", done.stdout, re.M)
            assert rule is not None and rule[1] in PAGE.read_text().replace("\n", " ")
    assert (folder / "flagrun-expert-report.html").exists()
    assert (folder / "flagrun-sweep" / "results.sqlite").exists()


def test_every_python_block_on_the_page_runs(workdir: tuple[Path, dict[str, str]]) -> None:
    folder, env = workdir
    if not (folder / "mine.json").exists():
        pytest.skip("needs the episode file the page's commands record")
    script = "\n\n".join(_blocks("python")[1:])  # the first is the game itself
    script = "from twolip_flagrun import FlagRun\n" + script
    done = subprocess.run(
        [sys.executable, "-c", script],
        cwd=folder,
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.returncode == 0, done.stderr
    assert "click = right_arrow" in done.stdout or "click = left_arrow" in done.stdout
