"""Sweep tables and their refusals: labels that ignore how a unit ran, dashes for a split with
no instances, no legend of nothing, settings merged in any order, and the sweeps that have
nothing to show (only error records, unreadable records) or cannot write their tables."""

from __future__ import annotations

import csv
import logging
import math
import warnings
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from tests.experiments.test_hostile_sweeps import _exit
from twolip.errors import OutputError
from twolip.experiments import definitions, outputs
from twolip.experiments.report import merge_settings
from twolip.experiments.sweep import ResultStore
from twolip.experiments.unit import RUN_OPTIONS, Unit, settings_version

NIM = ["--tasks", "TwoPileNim", "--methods", "dsl:100", "--num-demos", "1"]


def _ok(unit: Unit, **extra: Any) -> dict[str, Any]:
    return {
        **unit.to_json(),
        "status": "ok",
        "test_rate": 0.5,
        "train_rate": 1.0,
        "learn_seconds": 0.1,
        "features": 10,
        "settings_version": settings_version(),
        **extra,
    }


# ------------------------------------------------------------------ labels and tables
def test_run_only_options_do_not_split_a_method_into_rows() -> None:
    base = {"task": "TwoPileNim", "method": "llm", "num_demos": 1, "status": "ok"}
    base |= {"test_rate": 1.0, "train_rate": 1.0, "learn_seconds": 1.0}
    first = {**base, "seed": 0, "options": {"llm_model": "m"}}
    resumed = {**base, "seed": 1, "options": {"llm_model": "m", "llm_timeout_s": 60.0}}
    resumed["options"] |= dict.fromkeys(RUN_OPTIONS - {"llm_timeout_s"}, 3)
    rows = outputs.summarize([first, resumed])
    assert [(r["method"], r["seeds"]) for r in rows] == [("llm[llm_model=m]", 2)]
    # an option that shapes the unit still gives a row of its own
    other = {**base, "seed": 0, "options": {"llm_model": "n"}}
    assert len(outputs.summarize([first, other])) == 2


def test_a_split_with_no_instance_is_a_dash_not_nan() -> None:
    row = {"task": "T", "method": "m", "num_demos": 1, "seeds": 2, "features_mean": 5.0}
    row |= {"generated_mean": float("nan"), "generated_se": float("nan")}
    row |= {"test_mean": 0.5, "test_se": 0.1}
    assert "nan" not in outputs.markdown_table([row], "generated")
    assert "| T | m | – | 5 |" in outputs.markdown_table([row], "generated")
    assert "0.50 ± 0.10" in outputs.markdown_table([row], "test")


def test_a_figure_of_nothing_has_no_legend_and_no_warning(
    tmp_path: Path, caplog: pytest.LogCaptureFixture
) -> None:
    row = {"task": "T", "method": "m", "num_demos": 1, "seeds": 0, "features_mean": 5.0}
    row |= {"test_mean": float("nan"), "test_se": float("nan")}
    with warnings.catch_warnings(record=True) as caught, caplog.at_level(logging.DEBUG):
        warnings.simplefilter("always")
        fig = outputs.plot_curves([row], tmp_path / "c.png")
        outputs.plot_features([row], tmp_path / "f.png")
        outputs.plot_bars({"test": {}}, tmp_path / "b.png", "success", "t")
    assert not [w for w in caught if "legend" in str(w.message)]
    assert "legend" not in caplog.text
    assert fig.axes[0].get_legend() is None
    row |= {"seeds": 1, "test_mean": 0.5, "test_se": 0.0}
    assert outputs.plot_curves([row], tmp_path / "c.png").axes[0].get_legend() is not None


def test_an_unwritable_table_is_an_output_error(tmp_path: Path) -> None:
    (tmp_path / "summary.csv").mkdir()
    with pytest.raises(OutputError, match=r"summary table .* it is a directory"):
        outputs.write_summary_csv([], tmp_path / "summary.csv")
    (tmp_path / "f.png").mkdir()
    with pytest.raises(OutputError, match="figure"):
        outputs._save(outputs._figure((2, 2))[0], tmp_path / "f.png")


# ------------------------------------------------------------------ merge_settings
@pytest.mark.parametrize(
    ("parts", "expected"),
    [
        (({"n": 40, "dataset": {"n": None}},), [("n", "40 (not used here)")]),
        (({"dataset": {"n": None}, "n": 40},), [("n", "40 (not used here)")]),
        (({"k": 1, "dataset": {"k": 2}},), [("k", 1), ("dataset.k", 2)]),
        (({"dataset": {"k": 2}, "k": 1},), [("k", 1), ("dataset.k", 2)]),
        (({"a": {"k": None}, "b": {"k": 3}},), [("k", "3 (not used here)")]),
        (({"b": {"k": 3}, "a": {"k": None}},), [("k", "3 (not used here)")]),
        (({"dataset": {"k": 2}}, {"k": 1}), [("k", 1), ("dataset.k", 2)]),
    ],
)
def test_merge_settings_does_not_depend_on_key_order(
    parts: tuple[dict[str, Any], ...], expected: list[tuple[str, Any]]
) -> None:
    assert sorted(merge_settings(*parts), key=str) == sorted(expected, key=str)


# ------------------------------------------------------------------ sweeps refused
@pytest.mark.parametrize("command", ["curves", "ablate", "transfer"])
def test_a_sweep_of_only_error_records_exits_2_and_writes_nothing(
    command: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    units = {
        "curves": lambda: definitions.curve_units(
            ["TwoPileNim"], ["dsl:100"], [1], 2, generated=0, llm={}
        ),
        "ablate": lambda: definitions.ablation_units(
            ["TwoPileNim"], [1], 1, generated=0, repair_task="TwoPileNim", max_rounds=0
        ),
        "transfer": lambda: definitions.transfer_units(1, 1, generated=0),
    }[command]()
    store = ResultStore(tmp_path / "results.sqlite")
    for u in units:
        store.put(u, {**u.to_json(), "status": "error", "error": "ValueError: boom"})
    argv = {
        "curves": ["curves", *NIM, "--seeds", "2"],
        "ablate": ["ablate", "--tasks", "TwoPileNim", "--num-demos", "1", "--seeds", "1"],
        "transfer": ["transfer", "--num-demos", "1", "--seeds", "1"],
    }[command]
    if command == "ablate":
        argv += ["--repair-task", "TwoPileNim", "--max-rounds", "0"]
    code, err = _exit(
        [*argv, "--generated", "0", "--jobs", "1", "--quiet", "--out", str(tmp_path)], capsys
    )
    assert code == 2, err
    assert f"all {len(units)} of its record(s) are error records" in err
    assert "ValueError: boom" in err and "--retry-errors" in err
    assert "legend" not in err and "Traceback" not in err
    assert (
        sorted(p.name for p in tmp_path.iterdir() if not p.name.startswith("results.sqlite")) == []
    )


def test_a_record_that_is_no_unit_is_named_to_delete(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    (unit,) = definitions.curve_units(["TwoPileNim"], ["dsl:100"], [1], 1, generated=0, llm={})
    ResultStore(tmp_path / "results.sqlite").put(unit, {"status": "ok", "task": "TwoPileNim"})
    argv = ["curves", *NIM, "--seeds", "1", "--generated", "0", "--jobs", "1", "--quiet"]
    code, err = _exit([*argv, "--out", str(tmp_path)], capsys)
    assert code == 2, err
    assert "cannot be read as the record of their unit" in err
    assert "no field 'method'" in err and "DELETE FROM results" in err
    assert "rerun the same command" in err


def test_an_unwritable_summary_and_no_generated_instances(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    units = definitions.curve_units(["TwoPileNim"], ["dsl:100"], [1], 2, generated=0, llm={})
    store = ResultStore(tmp_path / "results.sqlite")
    for u in units:
        store.put(u, _ok(u))
    argv = ["curves", *NIM, "--seeds", "2", "--generated", "0", "--jobs", "1", "--quiet"]
    code, err = _exit([*argv, "--out", str(tmp_path)], capsys)
    assert code == 0, err
    generated = (tmp_path / "results.md").read_text().split("## Generated instances")[1]
    assert "nan" not in generated and "| TwoPileNim | dsl:100 | – | 10 |" in generated
    (tmp_path / "summary.csv").unlink()
    (tmp_path / "summary.csv").mkdir()
    code, err = _exit([*argv, "--out", str(tmp_path)], capsys)
    assert code == 2, err
    assert "cannot write the summary table" in err and "it is a directory" in err
    assert "internal error" not in err


def test_summary_csv_numbers_are_rounded_to_three_places(tmp_path: Path) -> None:
    row = dict.fromkeys(outputs.SUMMARY_FIELDS)
    row.update(task="Chase", method="fcn", num_demos=1, seeds=10, errors=0)
    row.update(test_mean=0.030000000000000006, test_se=0.01527525231651947, features_mean=math.nan)
    row.update(learn_seconds_mean=np.float64(2.40449))
    path = tmp_path / "summary.csv"
    outputs.write_summary_csv([row], path)
    (written,) = list(csv.DictReader(path.open()))
    assert written["test_mean"] == "0.03"
    assert written["test_se"] == "0.015"
    assert written["learn_seconds_mean"] == "2.404"
    assert written["features_mean"] == "nan"
    assert written["num_demos"] == "1"
