"""The rough edges a new user meets first: version, python -m, pipes, list syntax, options a
command has, the model a learn run would overwrite, defaults shared between commands."""

from __future__ import annotations

import argparse
import json
import logging
import os
import subprocess
import sys
from pathlib import Path

import pytest

import twolip
from twolip.cli import build_parser, main
from twolip.experiments import drive
from twolip.splits import GENERATED_SEED

ROOT = Path(__file__).resolve().parents[2]


def _twolip(*argv: str, **kwargs: object) -> subprocess.CompletedProcess[str]:
    env = {**os.environ, "PYTHONPATH": str(ROOT / "src")}
    return subprocess.run(
        [sys.executable, "-m", "twolip", *argv],
        capture_output=True,
        text=True,
        env=env,
        check=False,
        **kwargs,  # type: ignore[call-overload]
    )


def test_version_through_python_dash_m() -> None:
    out = _twolip("--version")
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == f"twolip {twolip.__version__}"


def test_closed_stdout_gives_no_traceback(tmp_path: Path) -> None:
    """``twolip show MODEL | head``: the reader is gone before twolip writes (a closed pipe)."""
    model = tmp_path / "nim.json"
    argv = ["learn", "TwoPileNim", "--demos", "0", "--programs", "50", "--out", str(model), "-q"]
    assert main(argv) == 0
    read_end, write_end = os.pipe()
    os.close(read_end)
    env = {**os.environ, "PYTHONPATH": str(ROOT / "src")}
    try:
        proc = subprocess.run(
            [sys.executable, "-m", "twolip", "show", str(model)],
            stdout=write_end,
            stderr=subprocess.PIPE,
            text=True,
            env=env,
            check=False,
        )
    finally:
        os.close(write_end)
    assert "Traceback" not in proc.stderr
    assert "BrokenPipeError" not in proc.stderr
    assert proc.returncode == 141


def test_unit_error_names_the_fields_and_no_missing_option(
    capsys: pytest.CaptureFixture[str],
) -> None:
    assert main(["unit", '{"task": "Chase"}']) == 2
    err = capsys.readouterr().err
    assert "--list-units" not in err
    assert "num_demos" in err
    assert err.count("\n") == 1


@pytest.mark.parametrize(
    ("words", "expected"),
    [
        (["1,2,3"], [1, 2, 3]),
        (["1", "2", "3"], [1, 2, 3]),
        (["1,2", "3"], [1, 2, 3]),
    ],
)
def test_one_list_syntax_for_every_list_option(words: list[str], expected: list[int]) -> None:
    parser = build_parser()
    curves = parser.parse_args(
        [
            "curves",
            "--out",
            "x",
            "--num-demos",
            *words,
            "--tasks",
            "Chase,TwoPileNim",
            "StopTheFall",
        ]
    )
    assert curves.num_demos == expected
    assert curves.tasks == ["Chase", "TwoPileNim", "StopTheFall"]
    methods = parser.parse_args(["curves", "--out", "x", "--methods", "fcn", "dsl,cap"])
    assert methods.methods == ["fcn", "dsl", "cap"]
    learn = parser.parse_args(["learn", "TwoPileNim", "--demos", *words])
    assert learn.demos == expected
    strategies = parser.parse_args(["learn", "Chase", "--strategies", "split", "screen-map"])
    assert strategies.strategies == ("split", "screen-map")
    check = parser.parse_args(["features", "check", "f.json", "--task", "Chase", "--demos", *words])
    assert check.demos == expected


def test_a_sweep_reads_the_old_spelling_of_its_counts_with_a_warning(
    caplog: pytest.LogCaptureFixture,
) -> None:
    from twolip.cli.sweeps import _demo_counts

    old = build_parser().parse_args(["curves", "--out", "x", "--demos", "1,3"])
    with caplog.at_level("WARNING", logger="twolip"):
        assert _demo_counts(old) == [1, 3]
    assert "--num-demos" in caplog.text
    new = build_parser().parse_args(["ablate", "--out", "x", "--num-demos", "2"])
    assert _demo_counts(new) == [2]
    assert "--demos" not in _help_of("curves")  # one meaning: --demos names instances


def _help_of(command: str) -> str:
    parser = build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return sub.choices[command].format_help()


@pytest.mark.parametrize(
    "argv",
    [
        ["curves", "--out", "x", "--tasks", "Chase,Nope"],
        ["curves", "--out", "x", "--num-demos", "1,x"],
        ["curves", "--out", "x", "--tasks", "Chase", "--tasks", "Chase"],
        ["curves", "--out", "x", "--num-demos", "1", "--num-demos", "2"],
        ["learn", "Chase", "--demos", "0", "--demos", "1"],
        ["curves", "--out", "x", "--demos", "1,x"],
        ["learn", "Chase", "--strategies", "split,nope"],
        ["learn", "Chase", "--pair-features-above", "-1"],
        ["learn", "Chase", "--pair-features-above", "many"],
        ["learn", "Chase", "--pair-rounds", "2"],  # a constant of the refit, not an option
        # options a command would ignore are not offered at all
        ["transfer", "--out", "x", "--tasks", "Chase"],
        ["transfer", "--out", "x", "--demos", "3"],
        ["transfer", "--out", "x", "--model", "gpt-4.1"],
        ["ablate", "--out", "x", "--base-url", "http://localhost:1/v1"],
        ["ablate", "--out", "x", "--offline"],
    ],
)
def test_bad_or_ignored_options_exit_2(argv: list[str]) -> None:
    with pytest.raises(SystemExit) as info:
        build_parser().parse_args(argv)
    assert info.value.code == 2


def test_pair_features_above_takes_a_number_none_or_the_learners_default(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    parser = build_parser()
    assert (
        parser.parse_args(["learn", "Chase", "--pair-features-above", "none"]).pair_features_above
        is None
    )
    assert (
        parser.parse_args(["learn", "Chase", "--pair-features-above", "7"]).pair_features_above == 7
    )
    assert "pair_features_above" not in parser.parse_args(["learn", "Chase"])
    out = tmp_path / "m.json"
    argv = ["learn", "TwoPileNim", "--demos", "0,1,2,3,4,5", "--out", str(out), "-q"]
    assert main([*argv, "--pair-features-above", "none"]) == 0
    assert json.loads(out.read_text())["settings"]["learning"]["pair_features_above"] is None
    assert main([*argv, "--force"]) == 0
    assert json.loads(out.read_text())["settings"]["learning"]["pair_features_above"] == 20
    # the LPP baseline keeps its own rules: the option is refused, not ignored
    assert main([*argv, "--force", "--proposer", "lpp", "--pair-features-above", "5"]) == 2
    # where the refit never runs, its options are refused, not ignored
    model = str(out)
    library = tmp_path / "lib.json"
    assert main(["features", "export", model, "--out", str(library)]) == 0
    for extra, who in (
        (["--features", str(library)], "a library reused"),
        (["--offline"], "LLM proposer"),
    ):
        capsys.readouterr()
        assert main([*argv, "--force", *extra, "--pair-features-above", "2"]) == 2
        err = capsys.readouterr().err
        assert who in err and "never refit with pair features" in err
    dsl = ["--proposer", "dsl", "--programs", "40", "--pair-features-above", "2"]
    assert main([*argv, "--force", *dsl]) == 0


def test_evaluate_and_run_share_the_generated_seed() -> None:
    parser = build_parser()
    run = parser.parse_args(["run"])
    evaluate = parser.parse_args(["evaluate", "m.json", "--generated", "5"])
    assert run.gen_seed == evaluate.gen_seed == GENERATED_SEED


def test_learn_never_overwrites_a_different_model(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "nim.json"
    base = ["learn", "TwoPileNim", "--demos", "0,1", "--programs", "100", "--out", str(out), "-q"]
    assert main(base) == 0
    first = out.read_text()
    # the same settings again: the same model, written again
    assert main(base) == 0
    assert json.loads(out.read_text())["settings"] == json.loads(first)["settings"]
    first = out.read_text()
    # different settings: refused, the old model kept, the way out named
    capsys.readouterr()
    assert main([*base, "--particles", "5"]) == 2
    err = capsys.readouterr().err
    assert "--force" in err
    assert "--out" in err
    assert out.read_text() == first
    # the same settings from another starting library: a different model, refused
    lib_a, lib_b, reused = tmp_path / "a.json", tmp_path / "b.json", tmp_path / "reused.json"
    assert main(["features", "export", str(out), "-o", str(lib_a), "-q"]) == 0
    library = json.loads(lib_a.read_text())
    library["features"] = library["features"][:-1]
    lib_b.write_text(json.dumps(library))
    reuse = ["learn", "TwoPileNim", "--demos", "0,1", "--out", str(reused), "-q", "--features"]
    assert main([*reuse, str(lib_a)]) == 0
    kept = reused.read_text()
    assert main([*reuse, str(lib_b)]) == 2
    assert reused.read_text() == kept
    assert main([*reuse, str(lib_a)]) == 0
    # a file that is no model is refused too
    other = tmp_path / "notes.json"
    other.write_text("my notes")
    assert main([*base[:-3], "--out", str(other), "-q"]) == 2
    assert other.read_text() == "my notes"
    # --force overwrites
    assert main([*base, "--particles", "5", "--force"]) == 0
    assert json.loads(out.read_text())["settings"]["num_particles"] == 5


def test_fcn_is_skipped_with_a_message_without_torch(
    monkeypatch: pytest.MonkeyPatch, caplog: pytest.LogCaptureFixture
) -> None:
    monkeypatch.setattr(drive, "torch_available", lambda: False)
    with caplog.at_level(logging.WARNING, logger="twolip"):
        kept = drive.skip_unavailable(["guided", "fcn", "dsl:100"])
    assert kept == ["guided", "dsl:100"]
    assert "twolip[fcn]" in caplog.text
    monkeypatch.setattr(drive, "torch_available", lambda: True)
    assert drive.skip_unavailable(["fcn"]) == ["fcn"]


def test_games_imports_a_module_whose_games_every_command_then_knows(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    games = tmp_path / "my_cli_games.py"
    games.write_text(
        "from twolip.games import register\n"
        "from twolip_flagrun import FlagRun\n\n\n"
        "class FlagRunViaOption(FlagRun):\n"
        '    """FlagRun under another name."""\n\n\n'
        'register("FlagRunViaOption", FlagRunViaOption)\n'
    )
    from twolip.games import unregister

    try:
        assert main(["--games", str(games), "games", "list"]) == 0
        assert "FlagRunViaOption" in capsys.readouterr().out
        model = tmp_path / "m.json"
        argv = ["learn", "flagrunviaoption", "--demos", "0", "--out", str(model)]
        assert main(["--games", "my_cli_games", *argv]) == 0
        assert json.loads(model.read_text())["task"] == "FlagRunViaOption"
    finally:
        unregister("FlagRunViaOption")
        sys.modules.pop("my_cli_games", None)


@pytest.mark.parametrize(
    ("module", "message"),
    [
        ("no_such_module_here", "--games: cannot import 'no_such_module_here'"),
        ("missing_file.py", "--games: no file missing_file.py"),
    ],
)
def test_games_that_cannot_be_imported_exit_2(
    module: str, message: str, capsys: pytest.CaptureFixture[str]
) -> None:
    with pytest.raises(SystemExit) as exit_:
        main(["--games", module, "games", "list"])
    assert exit_.value.code == 2
    assert message in capsys.readouterr().err


def test_a_games_module_that_fails_is_named_with_its_error(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    broken = tmp_path / "broken_cli_games.py"
    broken.write_text("raise RuntimeError('half-written game')\n")
    with pytest.raises(SystemExit) as exit_:
        main(["--games", str(broken), "games", "list"])
    assert exit_.value.code == 2
    err = capsys.readouterr().err
    assert "importing 'broken_cli_games' failed: RuntimeError: half-written game" in err
