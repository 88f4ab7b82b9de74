"""The scripts' command lines: --help prints usage, and compare_lpp_anchor.py keeps units apart
and reads any path (or says why it cannot)."""

from __future__ import annotations

import importlib.util
import os
import subprocess
import sys
from pathlib import Path
from types import ModuleType
from typing import Any

import pytest

from twolip.experiments import definitions
from twolip.experiments.sweep import ResultStore
from twolip.experiments.unit import Unit

ROOT = Path(__file__).resolve().parents[2]


def _script(name: str) -> ModuleType:
    spec = importlib.util.spec_from_file_location(name, ROOT / "scripts" / f"{name}.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.mark.parametrize(
    "name",
    [
        "diagnose_case_coverage",
        "diagnose_token_abstain",
        "summarize_study",
        "diagnose_reach_backoff",
    ],
)
def test_a_study_script_prints_its_usage_on_help(name: str) -> None:
    env = {**os.environ, "PYTHONPATH": str(ROOT / "src")}
    out = subprocess.run(
        [sys.executable, str(ROOT / "studies" / f"{name}.py"), "--help"],
        capture_output=True,
        text=True,
        env=env,
        check=False,
        timeout=120,
    )
    assert out.returncode == 0, out.stderr
    assert out.stdout.startswith(f"usage: {name}.py"), out.stdout
    assert "Traceback" not in out.stderr


def _store(path: Path, units: list[Unit], successes: list[int]) -> None:
    store = ResultStore(path)
    for u, s in zip(units, successes, strict=True):
        record: dict[str, Any] = {**u.to_json(), "status": "ok", "test_success": s}
        store.put(u, record)


def test_compare_lpp_anchor_keeps_units_of_other_options_apart(tmp_path: Path) -> None:
    units = definitions.ablation_units(
        ["TwoPileNim"], [2], 1, generated=0, repair_task="TwoPileNim", max_rounds=0
    )
    path = tmp_path / "a#b" / "results.sqlite"  # a '#' would cut a URI made by hand
    path.parent.mkdir()
    _store(path, units, [3, 6, 9])
    got = _script("compare_lpp_anchor").records(str(path))
    assert got == {
        ("TwoPileNim", "guided[use_map=False]", 2, 0): 3,
        ("TwoPileNim", "guided[use_map=True]", 2, 0): 6,
        ("TwoPileNim", "guided[rounds=0]", 10, 0): 9,
    }
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a#b"], "no stray file"


def test_compare_lpp_anchor_refuses_records_it_would_merge(tmp_path: Path) -> None:
    # one label, two units (they differ by their generated instances)
    units = [Unit("TwoPileNim", "lpp", 2, 0, generated=g) for g in (10, 20)]
    _store(tmp_path / "results.sqlite", units, [4, 5])
    with pytest.raises(SystemExit, match=r"two records of lpp on TwoPileNim .* \(4 and 5\)"):
        _script("compare_lpp_anchor").records(str(tmp_path / "results.sqlite"))


def test_compare_lpp_anchor_says_why_it_cannot_read(tmp_path: Path) -> None:
    compare = _script("compare_lpp_anchor")
    with pytest.raises(SystemExit, match="does not exist"):
        compare.records(str(tmp_path / "nope.sqlite"))
    assert not (tmp_path / "nope.sqlite").exists()
    (tmp_path / "junk.sqlite").write_text("not a database")
    with pytest.raises(SystemExit, match=r"cannot read the records .* not a database"):
        compare.records(str(tmp_path / "junk.sqlite"))
