"""Episode files: the format round-trips, learning from a file is learning from the same
episodes, and a bad file stops the command with the file, the episode and the step named."""

from __future__ import annotations

import io
import json
import re
from pathlib import Path
from typing import Any

import gymnasium
import numpy as np
import pytest

from twolip.cli import main
from twolip.episodes import RecordEpisodes, expert_episodes, load_episodes, save_episodes
from twolip.errors import EpisodeFileError, ModelFileError
from twolip.games import get_game
from twolip.policy.learned import LearnedPolicy

TASK = "FlagRun"
DEMOS = [0, 1, 2]


@pytest.fixture
def expert_file(tmp_path: Path) -> Path:
    demos, meta = expert_episodes(get_game(TASK), DEMOS)
    return save_episodes(tmp_path / "expert.json", TASK, demos, meta)


def _without_timings(model: dict[str, Any]) -> dict[str, Any]:
    model.pop("versions", None)
    model["settings"].pop("learning", None)
    stats = model["stats"]
    for key in ("learn_seconds", "learned_by"):
        stats.pop(key, None)
    for record in [*stats.get("strategies", []), *stats.get("rounds", [])]:
        record.pop("seconds", None)
    return model


def test_episodes_round_trip_through_a_file(expert_file: Path) -> None:
    game = get_game(TASK)
    episodes = load_episodes(expert_file)
    expected, _ = expert_episodes(game, DEMOS)
    assert episodes.task == TASK and episodes.ids == DEMOS
    assert episodes.metadata[1] == {"recorded_by": "expert", "instance": 1}
    assert len(episodes.sha256) == 64
    for got, want in zip(episodes, expected, strict=True):
        assert got.actions == want.actions and got.success
        assert all(np.array_equal(a, b) for a, b in zip(got.states, want.states, strict=True))


def test_learning_from_a_file_gives_the_model_of_the_same_expert_episodes(
    expert_file: Path, tmp_path: Path
) -> None:
    from_expert, from_file = tmp_path / "expert-model.json", tmp_path / "file-model.json"
    demos = ",".join(map(str, DEMOS))
    assert main(["learn", TASK, "--demos", demos, "--out", str(from_expert), "-q"]) == 0
    argv = ["learn", "flagrun", "--demos-file", str(expert_file), "--out", str(from_file), "-q"]
    assert main(argv) == 0
    expert_model = json.loads(from_expert.read_text())
    file_model = json.loads(from_file.read_text())
    recorded = file_model.pop("episodes")
    assert "episodes" not in expert_model
    assert _without_timings(file_model) == _without_timings(expert_model)
    assert recorded["source"] == "expert.json" and len(recorded["episodes"]) == len(DEMOS)
    assert recorded["sha256"] == load_episodes(expert_file).sha256
    policy = LearnedPolicy.load(from_file)  # the recorded episodes are replayed on load
    assert policy.demonstrations == DEMOS and policy.episodes == recorded


def _write(path: Path, document: Any) -> Path:
    path.write_text(document if isinstance(document, str) else json.dumps(document))
    return path


def _episode_file(expert_file: Path) -> dict[str, Any]:
    data: dict[str, Any] = json.loads(expert_file.read_text())
    return data


@pytest.mark.parametrize(
    ("damage", "message"),
    [
        (
            lambda d: d["episodes"][1]["actions"].insert(0, [0, 99]),
            r"episode 1, step 0: the click \[0, 99\] is off the \d+x\d+ grid",
        ),
        (
            lambda d: d["episodes"][2]["actions"].append([0, 0]),
            r"episode 2, step \d+: the click \[0, 0\] comes after the game ended",
        ),
        (
            lambda d: d["episodes"][0]["actions"].__setitem__(0, [1, "b"]),
            r"episode 0, step 0: expected a click \[row, col\] of two whole numbers",
        ),
        (
            lambda d: d["episodes"][0]["actions"].__setitem__(0, [True, 0]),
            r"episode 0, step 0: expected a click",
        ),
        (
            lambda d: d["episodes"][1]["grid"][0].__setitem__(0, "dragon"),
            r"episode 1: the grid: FlagRun: unknown token\(s\) 'dragon'",
        ),
        (lambda d: d["episodes"][1]["grid"].pop(), r"episode 1: the grid: FlagRun: invalid grid"),
        (
            lambda d: d.__setitem__("task", "FlagRan"),
            r"unknown task 'FlagRan': did you mean 'FlagRun'",
        ),
        (lambda d: d["episodes"][2].__setitem__("id", 0), r"episode #2: id 0 is used twice"),
        (
            lambda d: d["episodes"][0].__setitem__("actions", []),
            r"episode 0: 'actions' must be a non-empty list",
        ),
        (
            lambda d: d.__setitem__("format", "other"),
            r'not a twolip episode file \(expected a JSON object with "format": "twolip-episodes"\)',
        ),
    ],
)
def test_a_bad_episode_file_is_refused_with_its_place_named(
    expert_file: Path,
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    damage: Any,
    message: str,
) -> None:
    data = _episode_file(expert_file)
    damage(data)
    bad = _write(tmp_path / "bad.json", data)
    out = tmp_path / "model.json"
    assert main(["learn", TASK, "--demos-file", str(bad), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"twolip: error: {bad}") and re.search(message, err), err
    assert "Traceback" not in err
    assert not out.exists(), "nothing is learned from a file that did not validate"


def test_truncated_and_foreign_episode_files_are_refused(
    expert_file: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    cut = _write(tmp_path / "cut.json", expert_file.read_text()[:-40])
    assert main(["learn", TASK, "--demos-file", str(cut)]) == 2
    assert re.search(rf"{cut}: not JSON \(line \d+, column \d+", capsys.readouterr().err)
    assert main(["learn", "Chase", "--demos-file", str(expert_file)]) == 2
    assert "holds episodes of FlagRun, not of Chase" in capsys.readouterr().err
    assert main(["learn", TASK, "--demos-file", str(tmp_path / "missing.json")]) == 2
    assert "missing.json" in capsys.readouterr().err


def test_an_unfinished_episode_is_learned_from_with_a_warning(
    expert_file: Path, caplog: pytest.LogCaptureFixture
) -> None:
    from twolip.episodes import parse_episodes

    data = _episode_file(expert_file)
    longest = max(range(len(DEMOS)), key=lambda k: len(data["episodes"][k]["actions"]))
    assert len(data["episodes"][longest]["actions"]) > 1
    data["episodes"][longest]["actions"] = data["episodes"][longest]["actions"][:1]
    with caplog.at_level("WARNING"):
        episodes = parse_episodes(data, "f.json")
    assert [e.success for e in episodes] == [k != longest for k in range(len(DEMOS))]
    assert f"episode(s) {DEMOS[longest]} end before the game is won" in caplog.text


def test_the_gymnasium_wrapper_records_each_episode(tmp_path: Path) -> None:
    game = get_game(TASK)
    path = tmp_path / "played.json"
    env = RecordEpisodes(gymnasium.make(f"twolip/{TASK}-v0", instance=4), path, {"by": "test"})
    for _ in range(2):
        _, info = env.reset()
        done = False
        while not done:
            _, _, terminated, truncated, info = env.step(game.expert(info["grid"]))
            done = terminated or truncated
    env.close()
    episodes = load_episodes(path)
    expected, _ = expert_episodes(game, [4])
    assert episodes.ids == [0, 1] and episodes.metadata == [{"by": "test"}] * 2
    assert episodes[1].actions == expected[0].actions and episodes[1].success


def test_record_writes_typed_clicks_and_appends(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    game = get_game(TASK)
    expected, _ = expert_episodes(game, [2, 5])
    path = tmp_path / "mine.json"
    clicks = " ".join(f"{r},{c}" for r, c in expected[0].actions)
    assert main(["record", TASK, "--instance", "2", "--clicks", clicks, "-o", str(path)]) == 0
    assert main(["record", TASK, "--instance", "5", "--expert", "-o", str(path)]) == 2
    assert "pass --append" in capsys.readouterr().err
    assert main(["record", TASK, "--instance", "5", "--expert", "-o", str(path), "--append"]) == 0
    typed = ["0 99", "nonsense", *(f"{r} {c}" for r, c in expected[0].actions)]
    monkeypatch.setattr("sys.stdin", io.StringIO("\n".join(typed) + "\n"))
    argv = ["record", "flagrun", "--instance", "2", "-o", str(path), "--append"]
    assert main(argv) == 0
    shown = capsys.readouterr().out
    assert "(0, 99) is off the" in shown and "expected a click as two whole numbers" in shown
    assert "the game ended after" in shown
    episodes = load_episodes(path)
    assert episodes.ids == [0, 1, 2]
    assert [m["recorded_by"] for m in episodes.metadata] == ["typed clicks", "expert", "a person"]
    assert episodes[0].actions == episodes[2].actions == expected[0].actions
    assert episodes[1].actions == expected[1].actions
    before = path.read_bytes()
    assert main(["record", TASK, "--clicks", "1,1 9,99", "-o", str(path), "--append"]) == 2
    assert "--clicks, click 1: (9, 99) is off the" in capsys.readouterr().err
    assert path.read_bytes() == before, "a refused recording leaves the file as it was"


def test_report_replays_a_models_recorded_episodes(expert_file: Path, tmp_path: Path) -> None:
    model = tmp_path / "m.json"
    assert main(["learn", TASK, "--demos-file", str(expert_file), "--out", str(model), "-q"]) == 0
    report = tmp_path / "r.html"
    assert main(["report", str(model), "--out", str(report), "--generated", "5", "-q"]) == 0
    text = report.read_text()
    assert "FlagRun" in text and text.count("data:image/gif") >= len(DEMOS)


def test_a_model_whose_recorded_episodes_were_changed_does_not_load(
    expert_file: Path, tmp_path: Path
) -> None:
    model = tmp_path / "m.json"
    assert main(["learn", TASK, "--demos-file", str(expert_file), "--out", str(model), "-q"]) == 0
    data = json.loads(model.read_text())
    data["episodes"]["episodes"][0]["actions"].append([0, 99])
    bad = _write(tmp_path / "bad.json", data)
    with pytest.raises(ModelFileError, match=r"field episodes: episode 0, step \d+"):
        LearnedPolicy.load(bad)
    data["episodes"]["episodes"][0]["actions"].pop()
    data["demonstrations"] = [0, 1, 7]
    with pytest.raises(ModelFileError, match=r"field demonstrations: expected the ids"):
        LearnedPolicy.load(_write(tmp_path / "bad2.json", data))
    from twolip.episodes import parse_episodes

    with pytest.raises(EpisodeFileError, match="'episodes' must be a non-empty list"):
        parse_episodes({"format": "twolip-episodes", "version": 1, "task": TASK}, "x")
