"""The command line: learn -> evaluate -> show, and clear errors (exit 2, no traceback)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from twolip.cli import main
from twolip.data import collect_demonstrations
from twolip.games import get_game, save_instances


@pytest.fixture(scope="module")
def model(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("cli") / "nim.json"
    assert (
        main(
            [
                "learn",
                "TwoPileNim",
                "--demos",
                "0,1",
                "--programs",
                "200",
                "--out",
                str(out),
                "--quiet",
            ]
        )
        == 0
    )
    return out


def test_learn_writes_a_model(model: Path, capsys: pytest.CaptureFixture[str]) -> None:
    data = json.loads(model.read_text())
    assert data["task"] == "TwoPileNim" and data["demonstrations"] == [0, 1]


def test_evaluate_json(model: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["evaluate", str(model), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert set(out) >= {"task", "success", "total", "rate", "instances"}
    assert out["total"] == 10 and out["task"] == "TwoPileNim"
    assert out["rate"] == out["success"] / 10
    assert [i["instance"] for i in out["instances"]] == list(range(10, 20))


@pytest.mark.parametrize("by_map", [False, True])
def test_evaluate_json_counts_abstention(
    by_map: bool, model: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """The JSON's abstention is the policy's own (not a 0 for states never checked)."""
    from twolip.evaluation import evaluate
    from twolip.policy.learned import LearnedPolicy
    from twolip.splits import canonical_split

    assert main(["evaluate", str(model), "--json", *(["--map"] if by_map else [])]) == 0
    out = json.loads(capsys.readouterr().out)
    policy = LearnedPolicy.load(model).with_map(by_map)
    game = get_game(policy.task)
    test = canonical_split(game, "test")
    direct = evaluate(
        game,
        policy.act,
        test.codes,
        test.ids,
        split="test",
        seed=policy.seed,
        abstains=policy.abstains,
    )
    policy.close()
    assert out["abstain_rate"] == direct.abstain_rate
    assert [i["abstained"] for i in out["instances"]] == [e.abstained for e in direct.episodes]


def test_evaluate_generated_and_instance_file(
    model: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["evaluate", str(model), "--generated", "5", "--gen-seed", "1", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["total"] == 5
    game = get_game("TwoPileNim")
    path = tmp_path / "inst.json"
    save_instances(path, "TwoPileNim", game.generate(3, seed=4), ids=[7, 8, 9])
    assert main(["evaluate", str(model), "--instances", str(path)]) == 0
    text = capsys.readouterr().out
    assert "instance   7" in text and "TwoPileNim on" in text


def test_show_prints_the_rule(model: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["show", str(model)]) == 0
    text = capsys.readouterr().out
    assert "MAP rule:" in text and "at_" in text
    data = json.loads(model.read_text())
    n = len(data["features"])
    assert f"library: {n} features ({n} dsl)" in text
    assert not any(f"  {f['id']:<8} dsl" in text for f in data["features"])  # a summary
    assert main(["show", str(model), "--all"]) == 0
    text = capsys.readouterr().out
    for f in data["features"]:
        assert f"  {f['id']:<8} dsl" in text


def test_features_check(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    lib = {
        "features": [
            {
                "id": "f1",
                "name": "token",
                "source": "def f(s, a):\n    return s[a[0]][a[1]] == 'token'\n",
            },
            {
                "id": "f2",
                "name": "same",
                "source": "def g(s, a):\n    return 'token' == s[a[0]][a[1]]\n",
            },
            {
                "id": "f3",
                "name": "evil",
                "source": "def h(s, a):\n    import os\n    return True\n",
            },
            {"id": "f4", "name": "const", "source": "def k(s, a):\n    return True\n"},
        ]
    }
    path = tmp_path / "lib.json"
    path.write_text(json.dumps(lib))
    assert main(["features", "check", str(path), "--task", "TwoPileNim", "--demos", "0,1"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].startswith("f1\tkept")
    assert lines[1].startswith("f2\trejected\tduplicates f1")
    assert lines[2].startswith("f3\trejected") and "import" in lines[2]
    assert lines[3].startswith("f4\trejected\tconstant")
    assert lines[4].startswith("kept 1 of 4; mixed buckets")
    assert "R* = " in lines[4]


def test_features_check_reports_shortcuts(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from tests.features.shortcut_corpus import CORPUS

    chosen = ("top_of_pile", "first_token", "row_five")
    cases = {c.name: c for c in CORPUS if c.task == "TwoPileNim"}
    lib = {
        "features": [
            {"id": f"f{i}", "name": n, "source": cases[n].source} for i, n in enumerate(chosen)
        ]
    }
    path = tmp_path / "lib.json"
    path.write_text(json.dumps(lib))
    assert main(["features", "check", str(path), "--task", "TwoPileNim", "--demos", "0,1"]) == 0
    shortcuts = [ln for ln in capsys.readouterr().out.splitlines() if "\tshortcut\t" in ln]
    assert len(shortcuts) == 2
    assert shortcuts[0].startswith("f1\tshortcut\tscan-order-anchor: its answer depends")
    assert shortcuts[1].startswith("f2\tshortcut\tcoordinate-constant at line 3")


@pytest.mark.parametrize(
    "argv",
    [
        ["learn", "NoSuchTask"],
        ["learn", "TwoPileNim", "--demos", "0,x"],
        ["learn", "TwoPileNim", "--demos", "25"],
        ["learn", "TwoPileNim", "--features", "/nonexistent.json"],
        ["evaluate", "/nonexistent-model.json"],
        ["learn", "TwoPileNim", "--num-demos", "0"],
        ["learn", "TwoPileNim", "--strategies", "split,bogus"],
    ],
)
def test_bad_arguments_exit_2_without_traceback(argv: list[str]) -> None:
    proc = subprocess.run(
        [sys.executable, "-m", "twolip.cli", *argv], capture_output=True, text=True, timeout=120
    )
    assert proc.returncode == 2, proc.stderr
    assert "Traceback" not in proc.stderr
    assert "error" in proc.stderr


def test_bad_instance_file_is_named(model: Path, tmp_path: Path) -> None:
    path = tmp_path / "broken.json"
    path.write_text(
        '{"task": "TwoPileNim", "instances": [{"id": 0, "grid": [["empty", "token", "token"]]}]}'
    )
    proc = subprocess.run(
        [sys.executable, "-m", "twolip.cli", "evaluate", str(model), "--instances", str(path)],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 2
    assert "broken.json" in proc.stderr and "instance id 0" in proc.stderr
    assert "Traceback" not in proc.stderr


def test_learn_guided_records_the_strategy_it_chose(tmp_path: Path) -> None:
    out = tmp_path / "nim-guided.json"
    argv = ["learn", "TwoPileNim", "--demos", "0,1,2", "--strategies", "split,screen-map"]
    assert main([*argv, "--rounds", "2", "--out", str(out), "--quiet"]) == 0
    stats = json.loads(out.read_text())["stats"]
    trials = [t for t in stats["strategies"] if "not_run" not in t]
    assert [t["strategy"] for t in stats["strategies"]] == ["split", "screen-map"]
    best = max(t["held_out_accuracy"] for t in trials)
    if len(trials) == 1:
        assert best == 1.0  # the search ends at a perfect held-out score
    first_best = next(t["strategy"] for t in trials if t["held_out_accuracy"] == best)
    assert stats["strategy"] == first_best
    assert f"strategy {first_best}," in stats["feature_source"]


def _broken_show(args: object) -> int:
    raise RuntimeError("a deliberate bug")


def test_a_bug_is_not_a_usage_error(
    model: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    """Only TwolipError means bad input (exit 2); anything else says it is a bug and where its
    traceback went (exit 1), or raises with TWOLIP_DEBUG=1."""
    import twolip.cli

    monkeypatch.setattr(twolip.cli, "cmd_show", _broken_show)
    monkeypatch.delenv("TWOLIP_DEBUG", raising=False)
    assert main(["show", str(model)]) == 1
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "internal error" in err and "a deliberate bug" in err
    log = Path(err.split("traceback is in ")[1].split(" ")[0])
    try:
        assert "Traceback" in log.read_text() and "_broken_show" in log.read_text()
    finally:
        log.unlink()
    monkeypatch.setenv("TWOLIP_DEBUG", "1")
    with pytest.raises(RuntimeError, match="deliberate"):
        main(["show", str(model)])


def test_a_typed_error_is_one_line_and_exit_2(
    model: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    from twolip.errors import InvalidSettingsError

    def bad(args: object) -> int:
        raise InvalidSettingsError("expected a count >= 1, got 0; pass --top 1 or more")

    import twolip.cli

    monkeypatch.setattr(twolip.cli, "cmd_show", bad)
    assert main(["show", str(model)]) == 2
    assert capsys.readouterr().err == (
        "twolip: error: expected a count >= 1, got 0; pass --top 1 or more\n"
    )


@pytest.mark.parametrize(("mode", "mirrored"), [("guided", True), ("never", False)])
def test_learn_symmetries_says_whether_the_moved_images_are_learned_from(
    tmp_path: Path, mode: str, mirrored: bool
) -> None:
    out = tmp_path / f"nim-{mode}.json"
    argv = ["learn", "TwoPileNim", "--demos", "0,1", "--rounds", "1", "--symmetries", mode]
    assert main([*argv, "--out", str(out), "--quiet"]) == 0
    model = json.loads(out.read_text())
    assert model["settings"].get("symmetries", False) is mirrored
    steps = sum(len(d.actions) for d in collect_demonstrations(get_game("TwoPileNim"), [0, 1]))
    assert model["stats"]["states"] == (2 if mirrored else 1) * steps


def test_learn_the_lpp_baseline(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "lpp.json"
    argv = ["learn", "TwoPileNim", "--demos", "0,1", "--proposer", "lpp", "--out", str(out), "-q"]
    assert main(argv) == 0
    assert "proposer: lpp (the LPP baseline: oracle grammar, first 31 programs" in (
        capsys.readouterr().out
    )
    model = json.loads(out.read_text())
    assert model["settings"]["ties"] == "first"
    assert model["settings"]["learning"]["programs"] == 31
    assert model["settings"]["dataset"]["equivalent"] == "negative"


@pytest.mark.parametrize(
    ("extra", "expected"),
    [
        (["--negatives", "sampled"], "--negatives cannot change them"),
        (["--strategies", "split"], "--strategies cannot change them"),
        (["--symmetries", "always"], "drop --symmetries always"),
        (["--features", "x.json"], "--proposer lpp enumerates the grammar"),
    ],
)
def test_lpp_refuses_options_that_would_change_its_choices(
    extra: list[str], expected: str, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["learn", "TwoPileNim", "--demos", "0,1", "--proposer", "lpp", *extra]) == 2
    assert expected in capsys.readouterr().err
