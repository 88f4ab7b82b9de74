"""Hostile inputs to the model and library tools: show, features export/check, run, generate,
evaluate. Each is one clear message and exit 2, and nothing already on disk is lost."""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest

from twolip import safe_io
from twolip.cli import main
from twolip.games import load_instances

Capsys = pytest.CaptureFixture[str]


@pytest.fixture
def model(nim_model_file: Path) -> Path:
    return nim_model_file


def _one_error(capsys: Capsys) -> str:
    err = capsys.readouterr().err.strip()
    assert err.startswith("twolip: error:") and "\n" not in err and "Traceback" not in err
    return err


def _mutated(model: Path, tmp_path: Path, change: Callable[[dict[str, Any]], None]) -> Path:
    data = json.loads(model.read_text())
    change(data)
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(data))
    return path


# --- bug 1: malformed stats and seed --------------------------------------------------------
@pytest.mark.parametrize(
    ("refused", "field"),
    [
        ({"a": 1}, "stats.refused"),
        (5, "stats.refused"),
        ([1, 2], "stats.refused[0]"),
        ("abc", "stats.refused"),
        ([{"stage": {"a": 1}}], "stats.refused[0].stage"),
        ([{"stage": "initial", "reason": 3}], "stats.refused[0].reason"),
    ],
)
def test_show_refuses_malformed_refusals(
    refused: Any, field: str, model: Path, tmp_path: Path, capsys: Capsys
) -> None:
    path = _mutated(model, tmp_path, lambda d: d["stats"].__setitem__("refused", refused))
    capsys.readouterr()
    assert main(["show", str(path)]) == 2
    err = _one_error(capsys)
    assert str(path) in err and f"field {field}:" in err


def test_show_prints_well_formed_refusals(model: Path, tmp_path: Path, capsys: Capsys) -> None:
    row = {"stage": "initial", "feature_id": "p9", "kind": "constant", "name": "n", "reason": "r"}
    path = _mutated(model, tmp_path, lambda d: d["stats"].__setitem__("refused", [row, {}]))
    capsys.readouterr()
    assert main(["show", str(path)]) == 0
    out = capsys.readouterr().out
    assert "refused proposals: 2" in out and "p9" in out


@pytest.mark.parametrize("command", ["show", "evaluate"])
def test_a_negative_seed_names_the_file_and_field(
    command: str, model: Path, tmp_path: Path, capsys: Capsys
) -> None:
    path = _mutated(model, tmp_path, lambda d: d.__setitem__("seed", -5))
    capsys.readouterr()
    assert main([command, str(path)]) == 2
    err = _one_error(capsys)
    assert str(path) in err and "field seed:" in err and "-5" in err


# --- bug 5: weights whose sum overflows -----------------------------------------------------
def test_weights_whose_sum_overflows_are_refused(
    model: Path, tmp_path: Path, capsys: Capsys
) -> None:
    path = _mutated(
        model, tmp_path, lambda d: d.__setitem__("weights", [1e308] * len(d["weights"]))
    )
    capsys.readouterr()
    assert main(["evaluate", str(path)]) == 2
    err = _one_error(capsys)
    assert str(path) in err and "field weights:" in err and "finite" in err


# --- bug 2: features export keeps an existing file ------------------------------------------
def test_export_refuses_to_overwrite_without_force(
    model: Path, tmp_path: Path, capsys: Capsys
) -> None:
    copy = tmp_path / "policy.json"
    copy.write_bytes(model.read_bytes())
    capsys.readouterr()
    assert main(["features", "export", str(copy), "-o", str(copy)]) == 2
    assert "--force" in _one_error(capsys)
    assert copy.read_bytes() == model.read_bytes(), "the model was overwritten"
    lib = tmp_path / "lib.json"
    assert main(["features", "export", str(model), "-o", str(lib)]) == 0
    assert main(["features", "export", str(model), "-o", str(lib), "--force"]) == 0
    assert json.loads(lib.read_text())["features"]


# --- bug 3: run keeps an earlier run's model and report -------------------------------------
@pytest.mark.parametrize("present", [("policy.json", "report.html"), ("report.html",)])
def test_run_refuses_a_folder_holding_a_run(
    present: tuple[str, ...], tmp_path: Path, capsys: Capsys
) -> None:
    folder = tmp_path / "chase-run"
    folder.mkdir()
    for name in present:
        (folder / name).write_text(f"an earlier Chase run's {name}")
    argv = ["run", "TwoPileNim", "--demos", "0", "--programs", "20", "--generated", "1"]
    assert main([*argv, "--out", str(folder), "--quiet"]) == 2
    err = _one_error(capsys)
    assert str(folder) in err and "--force" in err
    for name in present:
        assert (folder / name).read_text() == f"an earlier Chase run's {name}"
    assert main([*argv, "--out", str(folder), "--quiet", "--force"]) == 0
    assert json.loads((folder / "policy.json").read_text())["task"] == "TwoPileNim"


# --- bug 4: instance files twolip could not read back, and caps -----------------------------
def test_generate_refuses_a_file_over_the_loader_limit(
    tmp_path: Path, capsys: Capsys, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr(safe_io, "MAX_FILE_BYTES", 4000)
    out = tmp_path / "many.json"
    assert main(["generate", "TwoPileNim", "40", "--seed", "1", "-o", str(out)]) == 2
    err = _one_error(capsys)
    assert "4000-byte limit" in err and "split" in err and not out.exists()
    fit = int(err.split("at most ")[1].split()[0])
    assert 0 < fit < 40
    assert main(["generate", "TwoPileNim", str(fit), "--seed", "1", "-o", str(out)]) == 0
    assert out.stat().st_size <= 4000 and len(load_instances(out).ids) == fit
    out.unlink()
    assert main(["generate", "TwoPileNim", str(fit + 1), "--seed", "1", "-o", str(out)]) == 2
    assert not out.exists()


@pytest.mark.parametrize(
    "argv",
    [
        ["generate", "Chase", "100001", "-o", "{tmp}/x.json"],
        ["evaluate", "{tmp}/m.json", "--generated", "100001"],
        ["evaluate", "{tmp}/m.json", "--horizon", "100001"],
    ],
)
def test_counts_beyond_the_caps_are_refused(
    argv: list[str], tmp_path: Path, capsys: Capsys
) -> None:
    with pytest.raises(SystemExit) as info:  # refused by argparse, before any work
        main([a.format(tmp=tmp_path) for a in argv])
    assert info.value.code == 2
    assert "an integer in 1..100000" in capsys.readouterr().err
    assert not (tmp_path / "x.json").exists()


# --- bug 7: a library of another task, an empty library -------------------------------------
LIBRARY_COMMANDS = [
    ["features", "check", "{lib}", "--task", "Chase"],
    ["learn", "Chase", "--features", "{lib}", "--out", "{tmp}/c.json"],
]
"""The two commands that read a library file (placeholders: the library and a tmp folder)."""


@pytest.fixture(scope="module")
def nim_library(nim_model_file: Path) -> Path:
    lib = nim_model_file.parent / "nim-lib.json"
    if not lib.exists():  # the model is the session's: another module may have exported it
        assert main(["features", "export", str(nim_model_file), "-o", str(lib), "--quiet"]) == 0
    return lib


@pytest.mark.parametrize("argv", LIBRARY_COMMANDS, ids=["check", "learn"])
def test_a_library_of_another_task_names_file_and_feature(
    argv: list[str], nim_library: Path, tmp_path: Path, capsys: Capsys
) -> None:
    capsys.readouterr()
    args = [a.format(lib=nim_library, tmp=tmp_path) for a in argv]
    assert main([*args, "--quiet"]) == 2
    err = _one_error(capsys)
    assert str(nim_library) in err and "feature 'p" in err
    assert "another task than Chase" in err
    assert not (tmp_path / "c.json").exists()


@pytest.mark.parametrize("argv", LIBRARY_COMMANDS, ids=["check", "learn"])
def test_an_empty_library_is_refused_at_load(
    argv: list[str], tmp_path: Path, capsys: Capsys
) -> None:
    lib = tmp_path / "empty.json"
    lib.write_text('{"features": []}')
    assert main([a.format(lib=lib, tmp=tmp_path) for a in argv] + ["--quiet"]) == 2
    err = _one_error(capsys)
    assert str(lib) in err and "no features" in err


def test_show_prints_the_settings_that_shaped_the_model(model: Path, capsys: Capsys) -> None:
    assert main(["show", str(model)]) == 0
    line = next(x for x in capsys.readouterr().out.splitlines() if x.startswith("settings: "))
    shown = json.loads(line.removeprefix("settings: "))
    assert shown == json.loads(model.read_text())["settings"]


def test_evaluate_acts_by_the_map_of_a_model_saved_acting_by_its_map(
    model: Path, tmp_path: Path, capsys: Capsys
) -> None:
    from twolip.policy.learned import LearnedPolicy

    saved = tmp_path / "map.json"
    LearnedPolicy.load(model).with_map().save(saved)
    capsys.readouterr()
    assert main(["evaluate", str(saved), "--json"]) == 0
    by_file = json.loads(capsys.readouterr().out)
    assert main(["evaluate", str(model), "--map", "--json"]) == 0
    assert by_file == json.loads(capsys.readouterr().out)
