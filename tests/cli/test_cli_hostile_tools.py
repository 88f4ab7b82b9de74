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
    if not lib.exists():  # the model is the test run's: another module may have exported it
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


# --- an interrupted run, the model file's schema, fresh malformed settings -------------------
def test_ctrl_c_while_the_report_is_written_leaves_no_half_run(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: Capsys
) -> None:
    """The model and its report appear together or not at all, so the same command, rerun,
    is not refused as "already holds a run"."""
    import twolip.experiments.report as report

    def interrupted(*args: Any, **kwargs: Any) -> None:
        raise KeyboardInterrupt

    out = tmp_path / "run"
    argv = ["run", "TwoPileNim", "--demos", "0", "--generated", "0", "--out", str(out), "-q"]
    with monkeypatch.context() as patch:
        patch.setattr(report, "write_report", interrupted)
        assert main(argv) == 130
    assert not (out / "policy.json").exists() and not (out / "report.html").exists()
    assert list(out.iterdir()) == []  # no staging folder left either
    capsys.readouterr()
    assert main(argv) == 0
    assert (out / "policy.json").exists() and (out / "report.html").exists()
    assert [p.name for p in out.iterdir() if p.name.startswith(".")] == []


@pytest.mark.parametrize(
    ("where", "name", "value", "said"),
    [
        ("settings", "eps_fn", 5.0, "eps_fn must be a finite number in (0, 0.5)"),
        ("settings", "num_particles", -3, "num_particles must be an integer in 1..10000"),
        ("settings", "likelihood", "psychic", "likelihood must be one of"),
        ("settings", "tree_seeds", [-1], "tree_seeds must be"),
        ("settings", "num_negatives", "40", "field settings.num_negatives"),
        ("settings", "unknown_knob", 1, "field settings.unknown_knob"),
        ("stats", "r_star", 2.5, "field stats.r_star"),
        ("stats", "examples", -1, "field stats.examples"),
        ("stats", "llm_usage", {"requests": "many"}, "field stats.llm_usage.requests"),
        ("stats", "learned_by", 7, "field stats.learned_by"),
        ("versions", "numpy", 2, "field versions.numpy"),
    ],
)
def test_every_setting_and_statistic_is_checked_on_load(
    where: str, name: str, value: Any, said: str, model: Path, tmp_path: Path, capsys: Capsys
) -> None:
    path = _mutated(model, tmp_path, lambda d: d[where].__setitem__(name, value))
    capsys.readouterr()
    assert main(["show", str(path)]) == 2
    err = _one_error(capsys)
    assert str(path) in err and said in err


@pytest.mark.parametrize("field", ["extra_field", "timings"])
def test_a_model_file_field_no_twolip_writes_is_refused(
    field: str, model: Path, tmp_path: Path, capsys: Capsys
) -> None:
    path = _mutated(model, tmp_path, lambda d: d.__setitem__(field, {}))
    capsys.readouterr()
    assert main(["evaluate", str(path)]) == 2
    assert f"field {field}" in _one_error(capsys)


def test_learning_settings_in_a_model_are_checked_as_a_run_checks_them(
    model: Path, tmp_path: Path, capsys: Capsys
) -> None:
    path = _mutated(model, tmp_path, lambda d: d["settings"]["learning"].__setitem__("rounds", -4))
    capsys.readouterr()
    assert main(["show", str(path)]) == 2
    assert "rounds must be an integer in 0..100" in _one_error(capsys)


@pytest.mark.parametrize(
    ("argv", "said"),
    [
        (["--strategies", "split,split"], "listed twice"),
        (["--strategies", "split", "screen-map", "split"], "listed twice"),
    ],
)
def test_a_strategy_listed_twice_is_refused(
    argv: list[str], said: str, tmp_path: Path, capsys: Capsys
) -> None:
    with pytest.raises(SystemExit) as info:
        main(["learn", "TwoPileNim", *argv, "--out", str(tmp_path / "m.json")])
    assert info.value.code == 2
    assert said in capsys.readouterr().err
    assert not (tmp_path / "m.json").exists()


def test_a_task_or_strategy_listed_twice_is_refused_from_python_too() -> None:
    from twolip.errors import InvalidSettingsError
    from twolip.experiments import definitions
    from twolip.pipeline import LearnSettings

    with pytest.raises(InvalidSettingsError, match="task Chase is listed twice"):
        definitions.curve_units(["Chase", "Chase"], ["fcn"], [1], 1, generated=0, llm={})
    with pytest.raises(InvalidSettingsError, match="guided strategy split is listed twice"):
        LearnSettings(guided_strategies=("split", "split"))


class _OneEndlessLine:
    """Standard input holding one line that does not end (``< /dev/zero``), then nothing."""

    def __init__(self) -> None:
        self.given = False

    def readline(self, limit: int = -1) -> str:
        if self.given:
            return ""
        self.given = True
        return "0" * (limit if limit > 0 else safe_io.MAX_FILE_BYTES + 1)


def test_typed_clicks_are_read_with_a_cap(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: Capsys
) -> None:
    monkeypatch.setattr("sys.stdin", _OneEndlessLine())
    out = tmp_path / "e.json"
    assert main(["record", "TwoPileNim", "--instance", "0", "-o", str(out)]) == 2
    assert "a line of more than" in capsys.readouterr().err
    assert not out.exists()


@pytest.mark.parametrize(
    ("name", "value"), [("description", 5), ("origin", ["initial"]), ("colour", "red")]
)
def test_each_feature_field_is_checked_on_load(
    name: str, value: Any, model: Path, tmp_path: Path, capsys: Capsys
) -> None:
    path = _mutated(model, tmp_path, lambda d: d["features"][0].__setitem__(name, value))
    capsys.readouterr()
    assert main(["show", str(path)]) == 2
    assert f"field features.0.{name}" in _one_error(capsys)
