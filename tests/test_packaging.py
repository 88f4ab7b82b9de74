"""What the sdist and the wheel carry: the sdist enough to test and document the package, the
wheel the package with its data files. The slow check installs both in a fresh virtual
environment and runs the sdist's own tests there."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import tarfile
import tempfile
import zipfile
from pathlib import Path

import pytest

from tests.conftest import ggg_dir

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def dists(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    out = tmp_path_factory.mktemp("dist")
    done = subprocess.run(
        [sys.executable, "-m", "build", "--sdist", "--wheel", "--no-isolation", "--outdir", out],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )
    assert done.returncode == 0, done.stderr[-3000:]
    (sdist,) = out.glob("twolip-*.tar.gz")
    (wheel,) = out.glob("twolip-*.whl")
    return sdist, wheel


def test_the_sdist_carries_tests_docs_and_the_suite(dists: tuple[Path, Path]) -> None:
    with tarfile.open(dists[0]) as archive:
        names = {"/".join(n.split("/")[1:]) for n in archive.getnames()}
    for needed in (
        "tests/conftest.py",
        "tests/test_api.py",
        "docs/index.md",
        "mkdocs.yml",
        "suite/pyproject.toml",
        "examples/quickstart.py",
        "examples/flagrun/pyproject.toml",
        "Makefile",
        "CHANGELOG.md",
        "CITATION.cff",
    ):
        assert needed in names, needed
    assert not [n for n in names if n.endswith(".sqlite") or "__pycache__" in n]


def test_the_wheel_carries_the_package_data(dists: tuple[Path, Path]) -> None:
    with zipfile.ZipFile(dists[1]) as archive:
        names = set(archive.namelist())
    assert "twolip/py.typed" in names
    assert any(n.startswith("twolip/games/layouts/") and n.endswith(".txt") for n in names)
    assert any(n.startswith("twolip/experiments/templates/") for n in names)
    assert any(n.startswith("twolip/induction/prompts/") for n in names)
    assert not [n for n in names if n.startswith(("tests/", "suite/", "docs/"))]


@pytest.mark.slow
def test_the_sdist_tests_pass_against_the_installed_wheel(dists: tuple[Path, Path]) -> None:
    sdist, wheel = dists
    # A folder others may read: some tests run a child as another user (the read-only cache),
    # which must reach the virtual environment, and pytest's own temporary folders are private.
    root = Path(tempfile.mkdtemp(prefix="twolip-sdist-"))
    try:
        root.chmod(0o755)
        with tarfile.open(sdist) as archive:
            archive.extractall(root, filter="data")
        (source,) = root.glob("twolip-*/")
        venv = root / "venv"
        subprocess.run([sys.executable, "-m", "venv", venv], check=True)
        pip = [str(venv / "bin" / "python"), "-m", "pip", "install", "--quiet"]
        # The extras make test installs, PyTorch pinned to the CPU build it pins (the
        # Makefile's TORCH_PIN): the suite's own environment, built from the wheel.
        torch_pin = os.environ.get("TORCH_PIN", "torch==2.13.0")
        subprocess.run([*pip, f"{wheel}[dev,dask,fcn]", torch_pin], check=True, timeout=1800)
        env = {**os.environ, "TWOLIP_GGG_DATA": str(ggg_dir())}
        env.pop("PYTHONPATH", None)
        done = subprocess.run(
            [
                str(venv / "bin" / "python"),
                "-m",
                "pytest",
                "-q",
                "-x",
                "-m",
                "not slow",
                "-p",
                "no:cacheprovider",
                "--deselect",
                "tests/test_packaging.py",
            ],
            cwd=source,
            env=env,
            capture_output=True,
            text=True,
            timeout=3600,
            check=False,
        )
        assert done.returncode == 0, done.stdout[-4000:]
    finally:
        shutil.rmtree(root, ignore_errors=True)
