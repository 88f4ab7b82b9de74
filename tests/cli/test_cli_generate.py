"""``twolip generate`` and ``evaluate --scale``: instances at a chosen size, clear errors."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from twolip.cli import main
from twolip.games import get_game, load_instances


def test_generate_writes_scaled_instances(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "big.json"
    argv = ["generate", "StopTheFall", "6", "--seed", "3", "--scale", "1,2", "-o", str(out)]
    assert main(argv) == 0
    assert "wrote 6 StopTheFall instances" in capsys.readouterr().out
    game = get_game("StopTheFall")
    inst = load_instances(out)
    lo, hi = game.side_range((1, 2))
    assert inst.task == "StopTheFall" and inst.ids == list(range(6))
    assert all(lo <= max(c.shape) <= hi for c in inst.codes)
    expected = game.generate_codes(6, np.random.default_rng(3), (1, 2))
    assert all((a == b).all() for a, b in zip(inst.codes, expected, strict=True))
    about = json.loads(out.read_text())["about"]  # how to make the file again
    assert about["generator_seed"] == 3 and about["scale"] == [1.0, 2.0]
    assert main(argv) == 2, "an existing file is kept without --force"
    assert main([*argv, "--force"]) == 0


def test_generate_default_sizes_match_the_library(tmp_path: Path) -> None:
    out = tmp_path / "usual.json"
    assert main(["generate", "Chase", "4", "--seed", "5", "-o", str(out), "--quiet"]) == 0
    grids = get_game("Chase").generate(4, seed=5)
    assert all((a == b).all() for a, b in zip(load_instances(out).grids, grids, strict=True))


def test_evaluate_on_scaled_generated_instances(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    model = tmp_path / "nim.json"
    learn = ["learn", "TwoPileNim", "--demos", "0,1", "--programs", "50", "--out", str(model)]
    assert main([*learn, "--quiet"]) == 0
    capsys.readouterr()
    argv = ["evaluate", str(model), "--generated", "4", "--scale", "1,2", "--json"]
    assert main(argv) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["total"] == 4 and "longer side 19..38" in report["split"]
    assert main(["evaluate", str(model), "--scale", "1,2"]) == 2


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["generate", "Chase", "3", "--scale", "2,1", "-o", "x.json"], "0 < LO <= HI"),
        (["generate", "Chase", "3", "--scale", "big", "-o", "x.json"], "two numbers"),
        (["generate", "StopTheFall", "3", "--scale", "1,3", "-o", "x.json"], "hi <= 2.13"),
        (["generate", "Chase", "0", "-o", "x.json"], "an integer in 1..100000"),
        (
            ["generate", "Chase", "1", "--seed", "-1", "-o", "x.json"],
            "seed must be an integer in 0..",
        ),
        (
            ["generate", "Chase", "1", "--seed", "0", "--scale", "0.19,0.2", "-o", "x.json"],
            "no layout with longer side 4..4 the expert solves in 1000 draws; ask for a larger",
        ),
    ],
)
def test_bad_generate_arguments_exit_2(tmp_path: Path, argv: list[str], message: str) -> None:
    proc = subprocess.run(
        [sys.executable, "-m", "twolip.cli", *argv],
        capture_output=True,
        text=True,
        timeout=120,
        cwd=tmp_path,
    )
    assert proc.returncode == 2, proc.stderr
    assert "Traceback" not in proc.stderr and message in proc.stderr
    assert not (tmp_path / "x.json").exists()


@pytest.mark.parametrize(
    ("where", "given", "named"),
    [
        (["--instances", "INST"], ["--scale", "1,2"], "--scale"),
        (["--instances", "INST"], ["--gen-seed", "1"], "--gen-seed"),
        (["--split", "train"], ["--gen-seed", "1", "--scale", "1,2"], "--scale and --gen-seed"),
        ([], ["--gen-seed", "1"], "--gen-seed"),
    ],
)
def test_evaluate_refuses_generation_options_it_would_ignore(
    where: list[str],
    given: list[str],
    named: str,
    nim_model_file: Path,
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
) -> None:
    """Without --generated, --scale and a --gen-seed would change nothing: refused, not ignored."""
    from twolip.games import save_instances
    from twolip.splits import GENERATED_SEED

    inst = tmp_path / "inst.json"
    save_instances(inst, "TwoPileNim", get_game("TwoPileNim").generate(2, seed=4))
    where = [str(inst) if w == "INST" else w for w in where]
    assert main(["evaluate", str(nim_model_file), *where, *given, "--json"]) == 2
    captured = capsys.readouterr()
    assert f"only generated instances use {named}; add --generated N" in captured.err
    assert captured.out == ""
    default = ["--gen-seed", str(GENERATED_SEED)]  # the default, given explicitly: no change
    assert main(["evaluate", str(nim_model_file), *where, *default, "--json"]) == 0
