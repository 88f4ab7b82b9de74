"""Instance files: round trip, and every broken file named with its instance and problem."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from twolip.errors import InstanceFileError, InvalidSettingsError
from twolip.games import get_game, load_instances, save_instances


def test_round_trip(tmp_path: Path) -> None:
    game = get_game("StopTheFall")
    grids = game.generate(4, seed=1)
    path = tmp_path / "stf.json"
    save_instances(path, "StopTheFall", grids, ids=[3, 5, 8, 13])
    inst = load_instances(path)
    assert inst.task == "StopTheFall" and inst.ids == [3, 5, 8, 13]
    assert all((a == b).all() for a, b in zip(inst.grids, grids, strict=True))
    assert all((game.decode(c) == g).all() for c, g in zip(inst.codes, grids, strict=True))


def _write(tmp_path: Path, data: object) -> Path:
    path = tmp_path / "broken.json"
    path.write_text(data if isinstance(data, str) else json.dumps(data))
    return path


STF = get_game("StopTheFall").canonical_instances()[0].tolist()
CHASE = get_game("Chase").canonical_instances()[0].tolist()


def _two_agents() -> list[list[str]]:
    rows = [row[:] for row in CHASE]
    for r, row in enumerate(rows):
        for c, tok in enumerate(row):
            if tok == "empty" and "agent" in {rows[r][c - 1], rows[r - 1][c]}:
                rows[r][c] = "agent"
                return rows
    raise AssertionError("no free cell next to the agent")


@pytest.mark.parametrize(
    ("data", "match"),
    [
        ("{not json", "not JSON"),
        ([1, 2], "expected a JSON object"),
        ({"task": "Tetris", "instances": []}, "unknown task 'Tetris'"),
        ({"task": "StopTheFall", "instances": []}, "non-empty list"),
        ({"task": "StopTheFall", "instances": [{"id": 0}]}, "instance #0"),
        ({"task": "StopTheFall", "instances": [{"id": 0, "grid": [["lava"]]}]}, "unknown token"),
        (
            {"task": "StopTheFall", "instances": [{"id": 0, "grid": [["empty"], []]}]},
            "row 1 is empty",
        ),
        (
            {
                "task": "StopTheFall",
                "instances": [{"id": 0, "grid": [["empty"], ["empty", "empty"]]}],
            },
            "ragged",
        ),
        (
            {"task": "StopTheFall", "instances": [{"id": 0, "grid": [["empty"] * 65] * 2}]},
            "larger than the 64x64",
        ),
        (
            {"task": "StopTheFall", "instances": [{"id": 0, "grid": [["empty"] * 3] * 3}]},
            "falling_token",
        ),
        (
            {"task": "Chase", "instances": [{"id": 7, "grid": _two_agents()}]},
            "instance id 7.*agent",
        ),
        (
            {"task": "StopTheFall", "instances": [{"id": 0, "grid": STF}, {"id": 0, "grid": STF}]},
            "duplicate id 0",
        ),
        (
            {"task": "StopTheFall", "instances": [{"id": "a", "grid": STF}]},
            "'id' must be an integer",
        ),
        (
            {"task": "StopTheFall", "instances": [{"id": -1, "grid": STF}]},
            "'id' must be an integer >= 0, got -1",
        ),
    ],
)
def test_broken_files_are_named(tmp_path: Path, data: object, match: str) -> None:
    path = _write(tmp_path, data)
    with pytest.raises(InstanceFileError, match=match) as info:
        load_instances(path)
    assert str(path) in str(info.value)


def test_missing_file() -> None:
    with pytest.raises(InstanceFileError, match="no such instance file"):
        load_instances("/nonexistent/instances.json")


@pytest.mark.parametrize(
    ("grids", "ids", "match"),
    [
        ([STF, STF], [3, 3], "unique, got 3 more than once"),
        ([], None, "at least one grid"),
        ([STF], ["a"], "integers >= 0, got 'a'"),
        ([STF], [2.7], "integers >= 0, got 2.7"),
        ([STF], [-1], "integers >= 0, got -1"),
        ([STF], [0, 1], "1 grids but 2 ids"),
    ],
)
def test_save_refuses_what_load_would_refuse(
    tmp_path: Path, grids: list[object], ids: list[object] | None, match: str
) -> None:
    """Every file save_instances writes loads again: it refuses the ids load refuses."""
    path = tmp_path / "out.json"
    with pytest.raises(InvalidSettingsError, match=match):
        save_instances(path, "StopTheFall", grids, ids=ids)  # type: ignore[arg-type]
    assert not path.exists()


def test_save_takes_numpy_numbers_in_about_and_any_iterable_of_grids(tmp_path: Path) -> None:
    """A seed read from numpy, or grids made on the fly, are what a script naturally passes."""
    path = tmp_path / "out.json"
    about = {"seed": np.int64(3), "scale": np.array([1.0, 2.0])}
    save_instances(path, "StopTheFall", (g for g in [STF, STF]), about=about)
    assert json.loads(path.read_text())["about"] == {"seed": 3, "scale": [1.0, 2.0]}
    assert load_instances(path).ids == [0, 1]


@pytest.mark.parametrize(
    ("grids", "about", "match"),
    [
        (3, None, "grids must be a list .* got int"),
        ([STF], {"s": {1}}, "about must hold JSON values"),
        ([STF], {"x": float("nan")}, "about must hold JSON values"),  # the loader refuses NaN
    ],
)
def test_save_refuses_grids_and_about_it_cannot_write(
    tmp_path: Path, grids: object, about: dict[str, object] | None, match: str
) -> None:
    path = tmp_path / "out.json"
    with pytest.raises(InvalidSettingsError, match=match):
        save_instances(path, "StopTheFall", grids, about=about)  # type: ignore[arg-type]
    assert not path.exists()
