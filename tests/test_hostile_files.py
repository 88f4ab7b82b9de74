"""Bad files: every known hostile case is one message and exit 2 (or, for a
bad feature source, one refused feature while the run goes on), never a traceback or a hang."""

from __future__ import annotations

import copy
import json
import os
import threading
from pathlib import Path
from typing import Any

import pytest

from twolip import safe_io
from twolip.cli import main
from twolip.errors import FeatureFileError, ModelFileError, SourceParseError, TwolipError
from twolip.features.library import FeatureLibrary, source_log_prior
from twolip.features.source_check import check_source
from twolip.features.source_parse import parse_source
from twolip.induction.replies import ReplyError, read_reply
from twolip.policy.learned import LearnedPolicy

PARSE_BOMBS = {
    "not-4000": "def f(s, a):\n    return " + "not " * 4000 + "True\n",
    "minus-15000": "def f(s, a):\n    return " + "-" * 15000 + "1\n",
    "plus-6000": "def f(s, a):\n    return " + "+".join(["1"] * 6000) + "\n",
    "lambda-2000": "def f(s, a):\n    return " + "lambda: " * 2000 + "1\n",
    "lone-surrogate": "def f(s, a):\n    return '\ud800' == s[0][0]\n",
}
GOOD = "def f(s, a):\n    return s[a[0]][a[1]] == 'empty'\n"
DEEP = "[" * 100_000 + "]" * 100_000


def _write(path: Path, data: Any) -> Path:
    text = data if isinstance(data, str) else json.dumps(data)
    path.write_text(text, encoding="utf-8", errors="surrogatepass")
    return path


def _one_error(capsys: pytest.CaptureFixture[str]) -> str:
    err = capsys.readouterr().err.strip()
    assert "Traceback" not in err
    assert len(err.splitlines()) == 1, err
    assert err.startswith("twolip: error: ")
    return err


@pytest.mark.parametrize("name", sorted(PARSE_BOMBS))
def test_parse_bomb_is_one_refused_feature(name: str) -> None:
    source = PARSE_BOMBS[name]
    with pytest.raises(SourceParseError):
        parse_source(source)
    assert source_log_prior(source) == float("-inf")
    check = check_source(source)
    assert not check.ok and check.reason
    lib = FeatureLibrary.from_json(
        {"features": [{"id": "bomb", "source": source}, {"id": "ok", "source": GOOD}]}
    )
    assert [f.id for f in lib] == ["bomb", "ok"]


@pytest.mark.parametrize("name", ["not-4000", "lone-surrogate"])
def test_features_check_goes_on_past_a_parse_bomb(
    name: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    lib = {"features": [{"id": "bomb", "source": PARSE_BOMBS[name]}, {"id": "ok", "source": GOOD}]}
    path = _write(tmp_path / "lib.json", lib)
    assert main(["features", "check", str(path), "--task", "TwoPileNim", "--demos", "0"]) == 0
    out = capsys.readouterr().out
    bomb = next(line for line in out.splitlines() if line.startswith("bomb"))
    assert "rejected" in bomb and ("nested" in bomb or "surrogate" in bomb)
    assert any(line.startswith("ok") for line in out.splitlines())


@pytest.mark.parametrize("name", sorted(PARSE_BOMBS))
def test_parse_bomb_in_an_llm_reply_is_refused_not_fatal(name: str) -> None:
    reply = json.dumps({"features": [{"id": "b", "name": "b", "source": PARSE_BOMBS[name]}]})
    read = read_reply(reply, ["empty", "a"], origin="initial", id_prefix="f")
    assert len(read.proposals) == 1
    assert read.proposals[0].feature.log_prior == float("-inf")
    assert not check_source(read.proposals[0].feature.source).ok


def test_deep_json_reply_is_a_reply_error() -> None:
    for text in (DEEP, '{"features": ' + DEEP + "}"):
        with pytest.raises(ReplyError, match="nested too deeply"):
            read_reply(text, ["empty"], origin="initial", id_prefix="f")


@pytest.mark.parametrize(
    ("argv", "name"),
    [
        (["show", "{p}"], "model"),
        (["features", "check", "{p}", "--task", "TwoPileNim"], "library"),
        (["features", "export", "{p}", "-o", "{p}.out"], "model"),
    ],
)
def test_deep_json_files(
    argv: list[str], name: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = _write(tmp_path / f"{name}.json", DEEP)
    assert main([a.format(p=path) for a in argv]) == 2
    assert "nested too deeply" in _one_error(capsys)


def test_deep_json_instance_file(
    model_file: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = _write(tmp_path / "inst.json", DEEP)
    assert main(["evaluate", str(model_file), "--instances", str(path)]) == 2
    assert str(path) in _one_error(capsys)


def test_device_and_fifo_are_refused_without_reading(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    for path in ("/dev/zero", str(fifo)):
        done: list[int] = []
        t = threading.Thread(target=lambda p=path, d=done: d.append(main(["show", p])), daemon=True)
        t.start()
        t.join(20)
        assert done == [2], f"show {path} hung or failed"
        assert "not a regular file" in _one_error(capsys)


def test_size_cap(tmp_path: Path) -> None:
    path = _write(tmp_path / "big.json", "[" + "0," * 600 + "0]")
    with pytest.raises(FeatureFileError, match="limit"):
        safe_io.load(path, FeatureFileError, "feature library file", max_bytes=1000)


# ------------------------------------------------------------------------------ models
@pytest.fixture
def model_file(nim_model_file: Path) -> Path:
    return nim_model_file


def _set(key: str, value: Any) -> Any:
    return lambda m: m.__setitem__(key, value)


def _weights(value: Any) -> Any:
    return lambda m: m.__setitem__("weights", [value] * len(m["particles"]))


MODEL_CASES: dict[str, tuple[Any, str]] = {
    "settings-null": (_set("settings", None), "field settings"),
    "settings-true": (_set("settings", True), "field settings"),
    "settings-nan": (_set("settings", float("nan")), "field settings: NaN"),
    "stats-null": (_set("stats", None), "field stats"),
    "stats-true": (_set("stats", True), "field stats"),
    "stats-nan": (_set("stats", {"r": float("nan")}), "field stats.r: NaN"),
    "weights-null": (_set("weights", None), "field weights"),
    "weights-true": (_set("weights", True), "field weights"),
    "weights-nan": (_weights(float("nan")), "NaN is not a finite"),
    "weights-inf": (_weights(float("inf")), "Infinity is not a finite"),
    "weights-negative": (_weights(-1.0), "field weights[0]"),
    "weights-string": (_weights("1"), "field weights[0]"),
    "weights-bool-item": (_weights(True), "field weights[0]"),
    "weights-all-zero": (_weights(0.0), "field weights"),
    "literal-index-10**30": (
        lambda m: m["particles"][0].append([[10**30, True]]),
        "field particles[0]",
    ),
    "literal-index-negative": (
        lambda m: m["particles"][0].append([[-1, True]]),
        "field particles[0]",
    ),
    "log-prior-10**400": (
        lambda m: m["features"][0].__setitem__("log_prior", 10**400),
        "field features[0].log_prior: an integer of 401 digits",
    ),
    "log-prior-nan": (
        lambda m: m["features"][0].__setitem__("log_prior", float("nan")),
        "field features[0].log_prior: NaN",
    ),
    "log-prior-string": (
        lambda m: m["features"][0].__setitem__("log_prior", "0"),
        "features[0].log_prior",
    ),
    "unparseable-dsl": (
        lambda m: m["features"][0].update(kind="dsl", source="at_action_cell(nonsense("),
        "features[0].source",
    ),
    "format-version-missing": (lambda m: m.pop("format_version"), "format_version"),
    "format-version-99": (_set("format_version", 99), "format_version"),
    "demonstrations-999": (_set("demonstrations", [999]), "demonstrations[0]"),
    "demonstrations-null": (_set("demonstrations", None), "demonstrations"),
    "task-unknown": (_set("task", "Tetris"), "field task"),
    "features-empty": (_set("features", []), "field features"),
    "particles-dict": (_set("particles", {}), "field particles"),
    "seed-string": (_set("seed", "0"), "field seed"),
}


@pytest.mark.parametrize("case", sorted(MODEL_CASES))
def test_model_validation(
    case: str, model_file: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    mutate, expected = MODEL_CASES[case]
    data = copy.deepcopy(json.loads(model_file.read_text()))
    mutate(data)
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(data))  # NaN and Infinity as Python's json writes them
    with pytest.raises(ModelFileError) as info:
        LearnedPolicy.load(path)
    assert str(path) in str(info.value) and expected in str(info.value)
    assert main(["show", str(path)]) == 2
    assert expected in _one_error(capsys)


def test_non_finite_statistics_save_as_null_and_load(model_file: Path, tmp_path: Path) -> None:
    policy = LearnedPolicy.load(model_file)
    policy.stats["r_star"] = float("nan")
    policy.settings["backoff"] = float("-inf")
    path = tmp_path / "again.json"
    policy.save(path)
    again = LearnedPolicy.load(path)
    assert again.stats["r_star"] is None and again.settings["backoff"] is None


def test_good_model_still_loads(model_file: Path) -> None:
    policy = LearnedPolicy.load(model_file)
    again = LearnedPolicy.from_json(policy.to_json())
    assert again.to_json()["particles"] == policy.to_json()["particles"]


def test_a_model_recording_a_retired_setting_loads_and_an_unknown_one_does_not(
    model_file: Path, tmp_path: Path
) -> None:
    """Older models record ``pair_rounds``, now a constant of the pair refit: read and
    ignored; a setting no version had is still refused."""
    data = json.loads(model_file.read_text())
    data["settings"]["learning"]["pair_rounds"] = 2
    old = tmp_path / "old.json"
    old.write_text(json.dumps(data))
    assert (
        LearnedPolicy.load(old).to_json()["particles"]
        == json.loads(model_file.read_text())["particles"]
    )
    data["settings"]["learning"]["pair_turns"] = 2
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps(data))
    with pytest.raises(ModelFileError, match="unknown learning setting"):
        LearnedPolicy.load(bad)


# ------------------------------------------------------------------------------ outputs
@pytest.mark.parametrize("out", ["/proc/x/model.json", "{dir}"])
def test_unwritable_out_for_learn_and_export(
    out: str, model_file: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    target = out.format(dir=tmp_path)
    assert main(["features", "export", str(model_file), "-o", target]) == 2
    _one_error(capsys)
    argv = ["learn", "TwoPileNim", "--demos", "0", "--programs", "20", "--quiet"]
    assert main([*argv, "--out", target]) == 2
    _one_error(capsys)


def test_output_error_is_a_twolip_error(tmp_path: Path) -> None:
    with pytest.raises(TwolipError, match="directory"):
        safe_io.write_text(tmp_path, "x", "model")


@pytest.mark.parametrize(
    "argv",
    [
        ["curves", "--tasks", "TwoPileNim", "--methods", "fcn", "--num-demos", "1", "--seeds", "1"],
        ["ablate", "--tasks", "TwoPileNim", "--num-demos", "1", "--seeds", "1"],
        ["run", "TwoPileNim", "--demos", "0", "--programs", "20", "--quiet"],
    ],
    ids=["curves", "ablate", "run"],
)
@pytest.mark.parametrize("out", ["/proc/x", "{file}"], ids=["proc", "a-file"])
def test_unwritable_out_folder(
    argv: list[str], out: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    a_file = tmp_path / "plain.txt"
    a_file.write_text("not a folder")
    assert main([*argv, "--out", out.format(file=a_file)]) == 2
    assert "cannot" in _one_error(capsys)
    assert a_file.read_text() == "not a folder"


@pytest.mark.parametrize(
    "command",
    [
        ["learn", "TwoPileNim", "--out"],
        ["curves", "--out"],
        ["run", "--out"],
        ["features", "export", "m.json", "-o"],
    ],
)
def test_empty_out_is_refused(command: list[str]) -> None:
    with pytest.raises(SystemExit) as info:
        main([*command, ""])
    assert info.value.code == 2
