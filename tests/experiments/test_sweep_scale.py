"""Sweeps and the main job on generated instances at a chosen board size (``--scale``); units
without a scale keep the keys of the records already stored."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

from twolip.cli import main
from twolip.errors import InvalidSettingsError, SweepError, UnitError
from twolip.experiments import definitions, methods
from twolip.experiments.methods import run_unit
from twolip.experiments.sweep import ResultStore, grid_units
from twolip.experiments.unit import Unit
from twolip.games import get_game
from twolip.splits import evaluation_splits, generated_split

OLD_KEY = (
    '{"gen_seed": 2026, "generated": 100, "horizon": 200, "method": "oracle-dsl", '
    '"num_demos": 10, "options": {}, "seed": 0, "task": "Chase"}'
)
"""A key of results/generated100/results.sqlite, as committed: keys spell the method as the
records stored under its earlier name have it."""
BIG = (1.5, 2.0)
"""TwoPileNim's largest canonical side is 19: longer sides 29..38, above every canonical board."""


def test_a_unit_without_scale_keeps_its_key_and_json() -> None:
    u = Unit("Chase", "dsl", 10, 0, generated=100)
    assert u.key == OLD_KEY
    assert u.to_json() == {
        "task": "Chase",
        "method": "dsl",
        "num_demos": 10,
        "seed": 0,
        "generated": 100,
        "gen_seed": 2026,
        "horizon": 200,
        "options": {},
    }
    assert Unit.from_json(json.loads(OLD_KEY)) == u
    assert Unit("Chase", "oracle-dsl", 10, 0, generated=100) == u  # the earlier name is read
    assert Unit.from_json({**json.loads(OLD_KEY), "scale": None}).key == OLD_KEY


def test_a_unit_with_scale_round_trips_and_is_a_unit_of_its_own() -> None:
    plain = Unit("TwoPileNim", "dsl:50", 2, 1, generated=3)
    u = Unit("TwoPileNim", "dsl:50", 2, 1, generated=3, scale=(1, 2))
    assert u.scale == (1.0, 2.0) and u.to_json()["scale"] == [1.0, 2.0]
    back = Unit.from_json(json.loads(json.dumps(u.to_json())))
    assert back == u and back.key == u.key
    assert u.key != plain.key and '"scale": [1.0, 2.0]' in u.key
    assert Unit.from_json({**plain.to_json(), "scale": [1, 2]}).key == u.key


def test_an_old_record_without_scale_loads() -> None:
    record = {**json.loads(OLD_KEY), "status": "ok", "test_rate": 0.7, "settings_version": "x"}
    unit = Unit.of_record(record)
    assert unit.scale is None and unit.key == OLD_KEY
    assert Unit.of_record({**record, "scale": [1, 2]}).scale == (1.0, 2.0)
    del record["generated"]
    with pytest.raises(KeyError):  # the fields every record has are still required
        Unit.of_record(record)


@pytest.mark.parametrize(
    "scale",
    [[2, 1], [0, 1], [-1, 2], [1], [1, 2, 3], "1,2", 2, [True, 2], ["1", "2"], [1, 10**400]],
)
def test_bad_scales_are_unit_errors(scale: Any) -> None:
    data = {"task": "TwoPileNim", "method": "fcn", "num_demos": 1, "seed": 0, "scale": scale}
    with pytest.raises(UnitError, match=r"'scale'.*expected a \[lo, hi\] pair .*0 < lo <= hi"):
        Unit.from_json(data)


def test_a_scale_the_task_cannot_draw_is_a_unit_error() -> None:
    data = {"task": "StopTheFall", "method": "fcn", "num_demos": 1, "seed": 0, "scale": [1, 3]}
    with pytest.raises(UnitError, match=r"'scale'.*hi <= 2\.13"):
        Unit.from_json(data)


def test_sweep_units_refuse_scales_up_front() -> None:
    with pytest.raises(InvalidSettingsError, match="StopTheFall"):
        grid_units(["TwoPileNim", "StopTheFall"], ["fcn"], [1], 1, generated=2, scale=(1, 3))
    with pytest.raises(SweepError, match="none are generated"):
        grid_units(["TwoPileNim"], ["fcn"], [1], 1, generated=0, scale=BIG)
    with pytest.raises(InvalidSettingsError, match="StopTheFall"):
        definitions.ablation_units(
            ["TwoPileNim"], [1], 1, generated=2, repair_task="StopTheFall", max_rounds=0,
            scale=(1, 3),
        )  # fmt: skip
    made = [
        *definitions.ablation_units(
            ["TwoPileNim"], [1], 1, generated=2, repair_task="TwoPileNim", max_rounds=1, scale=BIG
        ),
        *definitions.transfer_units(1, 1, generated=2, scale=BIG),
    ]
    assert made and all(u.scale == BIG for u in made)


def test_run_unit_evaluates_on_boards_of_the_scale(monkeypatch: pytest.MonkeyPatch) -> None:
    game = get_game("TwoPileNim")
    lo, hi = game.side_range(BIG)
    assert lo > game.canonical_max_side
    seen: list[int] = []

    def spy(game: Any, act: Any, codes: list[Any], *args: Any, **kwargs: Any) -> Any:
        if kwargs["split"] == "generated":
            seen.extend(max(c.shape) for c in codes)
        return real(game, act, codes, *args, **kwargs)

    real = methods.evaluate
    monkeypatch.setattr(methods, "evaluate", spy)
    [unit] = grid_units(["TwoPileNim"], ["dsl:50"], [1], 1, generated=3, scale=BIG)
    record = run_unit(unit)
    assert record["status"] == "ok" and record["generated_total"] == 3
    assert record["scale"] == list(BIG)
    assert len(seen) == 3 and all(lo <= s <= hi for s in seen)
    usual = generated_split(game, 3, unit.gen_seed)
    assert not all(lo <= max(c.shape) <= hi for c in usual.codes), "the scale made the sizes"


def test_curves_with_scale_records_the_scale(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "big"
    argv = ["curves", "--tasks", "TwoPileNim", "--methods", "dsl:50", "--num-demos", "1"]
    argv += ["--seeds", "1", "--generated", "2", "--jobs", "1", "--out", str(out), "--quiet"]
    assert main([*argv, "--scale", "1.5,2"]) == 0
    [record] = ResultStore(out / "results.sqlite").records()
    assert record["status"] == "ok" and record["scale"] == list(BIG)
    assert record["generated_total"] == 2
    unit = Unit.of_record(record)
    game = get_game("TwoPileNim")
    lo, hi = game.side_range(BIG)
    gen = evaluation_splits(game, unit.generated, unit.gen_seed, unit.scale)[-1]
    assert gen.name == "generated" and all(lo <= max(c.shape) <= hi for c in gen.codes)
    # the same sweep without --scale is another unit, run beside it, not the finished one
    assert main(argv) == 0
    records = ResultStore(out / "results.sqlite").records()
    assert sorted(str(r.get("scale")) for r in records) == ["None", str(list(BIG))]


def test_run_with_scale_evaluates_larger_boards(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "run"
    argv = ["run", "TwoPileNim", "--demos", "0,1", "--programs", "50", "--generated", "2"]
    assert main([*argv, "--scale", "1.5,2", "--out", str(out), "--quiet"]) == 0
    assert "generated (2, seed 2026, longer side 29..38)" in capsys.readouterr().out
    assert (out / "report.html").exists()


@pytest.mark.parametrize("command", ["curves", "ablate", "transfer", "run"])
@pytest.mark.parametrize(
    ("text", "message"), [("big", "two numbers"), ("2,1", "0 < LO <= HI"), ("1,nan", "0 < LO")]
)
def test_malformed_scale_exits_2(
    command: str, text: str, message: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    argv = [command, "--scale", text]
    if command != "run":
        argv += ["--out", str(tmp_path / "sweep")]
    with pytest.raises(SystemExit) as info:
        main(argv)
    assert info.value.code == 2
    err = capsys.readouterr().err
    assert "--scale" in err and message in err
    assert not (tmp_path / "sweep").exists()


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["curves", "--tasks", "StopTheFall", "--scale", "1,3"], "hi <= 2.13"),
        (["curves", "--tasks", "Chase", "--generated", "0", "--scale", "1,2"], "generated > 0"),
        (["ablate", "--repair-task", "StopTheFall", "--scale", "1,3"], "hi <= 2.13"),
        (["run", "StopTheFall", "--scale", "1,3"], "hi <= 2.13"),
        (["run", "Chase", "--generated", "0", "--scale", "1,2"], "add --generated N"),
    ],
)
def test_a_scale_the_tasks_cannot_draw_exits_2_before_running(
    argv: list[str], message: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "out"
    assert main([*argv, "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("twolip: error: ") and message in err
    assert not out.exists(), "refused before anything ran"


def test_malformed_scale_is_one_message_not_a_traceback(tmp_path: Path) -> None:
    proc = subprocess.run(
        [sys.executable, "-m", "twolip.cli", "curves", "--scale", "1", "--out", "x"],
        capture_output=True,
        text=True,
        timeout=120,
        cwd=tmp_path,
    )
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr and "expected a scale LO,HI" in proc.stderr


def test_a_scaled_unit_runs_elsewhere_and_imports(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    unit = Unit("TwoPileNim", "dsl:50", 1, 0, generated=1, scale=BIG)
    capsys.readouterr()
    assert main(["unit", json.dumps(unit.to_json())]) == 0
    line = capsys.readouterr().out
    printed = tmp_path / "remote.jsonl"
    printed.write_text(line)
    out = tmp_path / "results"
    assert main(["records", "import", str(printed), "--out", str(out)]) == 0
    assert ResultStore(out / "results.sqlite").done() == {unit.key}
    bad = tmp_path / "bad.jsonl"
    bad.write_text(json.dumps({**json.loads(line), "seed": 1, "scale": [2, 1]}) + "\n")
    assert main(["records", "import", str(bad), "--out", str(out)]) == 2
    assert "not a unit's record: unit field 'scale'" in capsys.readouterr().err
