"""Records made elsewhere (``twolip unit``) loaded into a results folder, all or nothing; and
plug-in methods found by entry point in a fresh process, as on a cluster worker."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest

from twolip.cli import main
from twolip.experiments.sweep import ResultStore
from twolip.experiments.unit import Unit, settings_version

ROOT = Path(__file__).resolve().parents[2]
UNITS = [Unit("TwoPileNim", "dsl:50", 1, s, generated=0) for s in (0, 1)]


def _unit_output(unit: Unit, capsys: pytest.CaptureFixture[str]) -> str:
    capsys.readouterr()
    assert main(["unit", json.dumps(unit.to_json())]) == 0
    out = capsys.readouterr().out
    assert out.count("\n") == 1
    return out


@pytest.fixture
def printed(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> Path:
    """The records two `twolip unit` calls printed, gathered in one file."""
    path = tmp_path / "remote.jsonl"
    path.write_text("".join(_unit_output(u, capsys) for u in UNITS))
    return path


def test_imported_records_count_as_finished_units(
    tmp_path: Path, printed: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "results"
    assert main(["records", "import", str(printed), "--out", str(out)]) == 0
    assert "imported 2 record(s)" in capsys.readouterr().out
    store = ResultStore(out / "results.sqlite")
    assert store.done() == {u.key for u in UNITS}
    lines = [json.loads(line) for line in printed.read_text().splitlines()]
    assert store.records() == sorted(lines, key=lambda r: r["seed"])
    # a sweep over that folder runs only the third seed
    argv = ["curves", "--tasks", "TwoPileNim", "--methods", "dsl:50", "--num-demos", "1"]
    argv += ["--seeds", "3", "--generated", "0", "--jobs", "1", "--out", str(out)]
    assert main(argv) == 0
    assert "3 units, 2 already finished, 1 to run" in capsys.readouterr().err


def _refused(argv: list[str], capsys: pytest.CaptureFixture[str]) -> str:
    capsys.readouterr()
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith("twolip: error: ")
    assert err.count("\n") == 1
    return err


def test_duplicates_and_foreign_records_are_refused_whole(
    tmp_path: Path, printed: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "results"
    imp = ["records", "import", "--out", str(out)]
    assert main([*imp, str(printed)]) == 0
    before = ResultStore(out / "results.sqlite").records()
    # already in the folder
    again = _refused([*imp, str(printed)], capsys)
    assert again.startswith("twolip: error: nothing imported")
    assert "duplicate" in again
    # twice in the input (into a fresh folder)
    twice = _refused(
        ["records", "import", "--out", str(tmp_path / "b"), str(printed), str(printed)], capsys
    )
    assert f"duplicate of {printed}:1" in twice
    assert (
        not (tmp_path / "b" / "results.sqlite").exists()
        or not ResultStore(tmp_path / "b" / "results.sqlite").done()
    )
    # another settings version, none recorded, not a record, not JSON
    record = json.loads(printed.read_text().splitlines()[0])
    other = tmp_path / "other.jsonl"
    third = {**record, "seed": 7, "settings_version": "0.0.1+000000000000"}
    unversioned = {k: v for k, v in {**record, "seed": 8}.items() if k != "settings_version"}
    other.write_text(
        "\n".join([json.dumps(third), json.dumps(unversioned), json.dumps({"a": 1}), "{oops"])
        + "\n"
    )
    err = _refused([*imp, str(other)], capsys)
    assert "4 record(s) refused" in err
    assert f"{other}:1: made under settings version 0.0.1+000000000000" in err
    assert settings_version() in err
    assert f"{other}:2: made under settings version (none recorded)" in err
    assert f"{other}:3: not a unit's record" in err
    assert f"{other}:4: not JSON" in err
    assert ResultStore(out / "results.sqlite").records() == before
    assert "cannot read" in _refused([*imp, str(tmp_path / "missing.jsonl")], capsys)


def test_hostile_record_files_are_refused_with_their_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """The import reads through the guarded loader: deep nesting, NaN and huge numbers
    are one refused line each, a FIFO is refused without blocking, and nothing is written."""
    out, bad = tmp_path / "results", tmp_path / "bad.jsonl"
    good = {**UNITS[0].to_json(), "status": "ok", "settings_version": settings_version()}
    lines = ["[" * 100_000, json.dumps({**good, "test_rate": float("nan")}), "1" * 400]
    bad.write_text("\n".join(lines) + "\n")
    err = _refused(["records", "import", str(bad), "--out", str(out)], capsys)
    assert "3 record(s) refused" in err
    assert f"{bad}:1: JSON nested too deeply" in err
    assert f"{bad}:2: field test_rate: NaN is not a finite number" in err
    assert f"{bad}:3: the document: an integer of 400 digits" in err
    assert not (out / "results.sqlite").exists() or not ResultStore(out / "results.sqlite").done()
    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    err = _refused(["records", "import", str(fifo), "--out", str(out)], capsys)
    assert f"cannot read {fifo}" in err and "FIFO" in err


PLUGIN = '''
from twolip.experiments.methods import MethodOutput


def runner(unit, demo_ids):
    """Clicks the top-left cell: a method nobody registered in the process that runs it."""
    return MethodOutput(act=lambda codes, rng: (0, 0), features=0)
'''


def _plugin_env(tmp_path: Path) -> dict[str, str]:
    """The environment of a process that has the plug-in package ``twolip-plugin-demo``
    installed (a ``top-left`` method under the ``twolip.methods`` entry points)."""
    site = tmp_path / "site"
    (site / "twolip_plugin_demo-0.1.dist-info").mkdir(parents=True)
    (site / "twolip_plugin_demo.py").write_text(PLUGIN)
    info = site / "twolip_plugin_demo-0.1.dist-info"
    (info / "METADATA").write_text(
        "Metadata-Version: 2.1\nName: twolip-plugin-demo\nVersion: 0.1\n"
    )
    (info / "entry_points.txt").write_text(
        "[twolip.methods]\ntop-left = twolip_plugin_demo:runner\n"
    )
    return {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT / "src"), str(site)])}


def test_plugin_method_is_found_by_entry_point_in_a_fresh_process(tmp_path: Path) -> None:
    unit = Unit("TwoPileNim", "top-left", 1, 0, generated=0)
    proc = subprocess.run(
        [sys.executable, "-m", "twolip", "unit", json.dumps(unit.to_json())],
        capture_output=True,
        text=True,
        env=_plugin_env(tmp_path),
        check=False,
    )
    assert proc.returncode == 0, proc.stderr
    record = json.loads(proc.stdout)
    assert record["status"] == "ok", record
    assert record["features"] == 0
    assert record["test_total"] == 10


def test_curves_accepts_a_plugin_method_and_still_refuses_unknown_ones(tmp_path: Path) -> None:
    """The up-front method check knows plug-in methods by entry point."""
    env, out = _plugin_env(tmp_path), tmp_path / "sweep"
    argv = [sys.executable, "-m", "twolip", "curves", "--tasks", "TwoPileNim", "--num-demos", "1"]
    argv += ["--seeds", "1", "--generated", "0", "--jobs", "1", "--out", str(out), "-q"]

    def curves(method: str) -> subprocess.CompletedProcess[str]:
        cmd = [*argv, "--methods", method]
        return subprocess.run(cmd, capture_output=True, text=True, env=env, check=False)

    proc = curves("top-left")
    assert proc.returncode == 0, proc.stderr
    (record,) = ResultStore(out / "results.sqlite").records()
    assert record["method"] == "top-left" and record["status"] == "ok", record
    assert record["test_total"] == 10
    refused = curves("top-right")
    assert refused.returncode == 2
    assert "unknown method 'top-right'" in refused.stderr and "top-left" in refused.stderr
    assert len(ResultStore(out / "results.sqlite").records()) == 1, "nothing ran"


@pytest.mark.parametrize(
    ("module", "name", "key", "value"),
    [
        ("twolip.learner", "FEW_SHOT", "compress", 0),
        ("twolip.baselines.lpp", "LPP_LEARNER", "eps_fn", 1e-5),
        ("twolip.baselines.lpp", "LPP_PROGRAMS", "Chase", 2000),
    ],
)
def test_the_settings_version_covers_every_default_a_method_applies(
    monkeypatch: pytest.MonkeyPatch, module: str, name: str, key: str, value: Any
) -> None:
    """The few-shot learner values (most curve units) and the LPP baseline's settings shape a
    record as much as LearnSettings does: records made under other values must not compare."""
    import importlib

    table = getattr(importlib.import_module(module), name)
    _changes_the_version(monkeypatch, lambda: monkeypatch.setitem(table, key, value))


@pytest.mark.parametrize(("field", "value"), [("temperature", 0.7), ("model", "gpt-9")])
def test_the_settings_version_covers_the_llm_sampling_defaults(
    monkeypatch: pytest.MonkeyPatch, field: str, value: Any
) -> None:
    """An LLM unit records its options, not the client's defaults: a record made under another
    default temperature or model must not compare."""
    from dataclasses import fields

    from twolip.llm.config import LLMConfig

    (spec,) = (f for f in fields(LLMConfig) if f.name == field)
    _changes_the_version(monkeypatch, lambda: monkeypatch.setattr(spec, "default", value))


def _changes_the_version(monkeypatch: pytest.MonkeyPatch, change: Callable[[], None]) -> None:
    """``change`` (a default patched) gives another settings_version; undone, the same one."""
    before = settings_version()
    change()
    settings_version.cache_clear()
    try:
        assert settings_version() != before
    finally:
        monkeypatch.undo()
        settings_version.cache_clear()
    assert settings_version() == before
