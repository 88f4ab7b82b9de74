"""Every runnable script in examples/ runs to the end and prints what it promises."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
SCRIPTS = sorted(EXAMPLES.glob("*.py"))
PROMISES = {
    "quickstart.py": "the same rule loads back: True",
    "estimator.py": "num_particles=25: test success",
    "environment.py": "solved",
}


def test_every_script_has_a_promise() -> None:
    assert {s.name for s in SCRIPTS} == set(PROMISES)


@pytest.mark.parametrize("script", SCRIPTS, ids=lambda p: p.name)
def test_example_runs(script: Path, tmp_path: Path) -> None:
    done = subprocess.run(
        [sys.executable, str(script), str(tmp_path)],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )
    assert done.returncode == 0, done.stderr
    assert PROMISES[script.name] in done.stdout
