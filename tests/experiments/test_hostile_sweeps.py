"""Hostile sweeps: nothing finished, bad flags, bad unit options, junk imported records, a
bad scheduler address, and environment failures (no key, no server) that must not stick as
results. Each is refused with one message and exit 2, before any work where it can be."""

from __future__ import annotations

import importlib
import inspect
import json
import pickle
import pkgutil
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

import pytest

import twolip
from twolip import safe_io
from twolip.bounds import BOUNDS
from twolip.cli import main
from twolip.errors import (
    LLMConnectionError,
    MissingAPIKeyError,
    ResultStoreError,
    SweepError,
    TwolipError,
    UnitError,
    UnknownTaskError,
)
from twolip.experiments import definitions
from twolip.experiments.method_options import MAX_PROGRAMS
from twolip.experiments.methods import METHODS, Method, MethodOutput, run_unit
from twolip.experiments.sweep import ResultStore, SweepStoppedError, check_methods, run_sweep
from twolip.experiments.unit import Unit

NIM = ["--tasks", "TwoPileNim", "--num-demos", "1", "--seeds", "1"]


def _exit(argv: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str]:
    """(exit status, stderr) of one command line; argparse's refusals included."""
    capsys.readouterr()
    try:
        code = main(argv)
    except SystemExit as exc:
        code = int(exc.code) if isinstance(exc.code, int) else 2
    return code, capsys.readouterr().err


def _refused(argv: list[str], capsys: pytest.CaptureFixture[str], expected: str) -> str:
    code, err = _exit(argv, capsys)
    assert code == 2, err
    assert expected in err, err
    assert "Traceback" not in err and "internal error" not in err
    return err


# ------------------------------------------------------------------ 1: nothing finished
def test_curves_with_every_method_skipped_says_so_and_writes_nothing(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "x1"
    argv = ["curves", *NIM, "--methods", "llm", "--out", str(out), "--quiet"]
    err = _refused(argv, capsys, "no finished record to show")
    assert "skipped" in err
    assert not list(out.glob("*.png")) and not (out / "summary.csv").exists()


def test_curves_whose_units_all_time_out_says_so(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "x2"
    argv = ["curves", *NIM, "--methods", "guided", "--jobs", "1", "--generated", "2"]
    argv += ["--unit-timeout", "0.01", "--out", str(out), "--quiet"]
    _refused(argv, capsys, "none of its 1 unit(s) finished")
    assert not list(out.glob("*.png")) and not (out / "results.md").exists()


def test_an_ablation_with_only_repair_records_writes_what_it_has(tmp_path: Path) -> None:
    """A sweep stopped early may hold the repair-round units and no MAP/mixture one."""
    rounds = [
        {
            "task": "ReachForTheStar",
            "method": "guided",
            "num_demos": 10,
            "seed": 0,
            "status": "ok",
            "options": {"rounds": r},
            "train_rate": 1.0,
            "test_rate": 0.5,
            "learn_seconds": 1.0,
            "mixed_buckets": 0,
            "collision_pairs": 0,
        }
        for r in (0, 1)
    ]
    definitions.write_ablation(rounds, tmp_path)
    assert (tmp_path / "figA3_repair_rounds.png").exists()
    assert not (tmp_path / "fig4b_map_vs_mixture.png").exists()


# ------------------------------------------------------------------ 2: repair task, pickling
def _error_classes() -> list[type[TwolipError]]:
    for info in pkgutil.walk_packages(twolip.__path__, "twolip."):
        if not info.name.endswith("__main__"):
            try:  # every module that may declare one (an optional extra's may not import)
                importlib.import_module(info.name)
            except ImportError:
                continue
    found: list[type[TwolipError]] = []
    todo: list[type[TwolipError]] = [TwolipError]
    while todo:
        cls = todo.pop()
        found.append(cls)
        todo += cls.__subclasses__()
    return sorted(set(found), key=lambda c: f"{c.__module__}.{c.__qualname__}")


def _sample(param: inspect.Parameter) -> Any:
    return ("a", "b") if "tuple" in str(param.annotation) else "x"


def test_every_twolip_error_survives_pickling() -> None:
    """A worker's exception crosses to the driver pickled: one that cannot be rebuilt breaks
    the whole process pool (every unit then reports a dead worker)."""
    classes = _error_classes()
    assert UnknownTaskError in classes and len(classes) > 20
    for cls in classes:
        own = next(c for c in cls.__mro__ if "__init__" in vars(c))
        ours = own.__module__.startswith("twolip")  # else a builtin's: one message
        params = list(inspect.signature(own.__init__).parameters.values()) if ours else []
        required = [
            p
            for p in params[1:]  # less self
            if p.default is p.empty and p.kind not in (p.VAR_POSITIONAL, p.VAR_KEYWORD)
        ]
        exc = cls(*[_sample(p) for p in required]) if required else cls("a message")
        back = pickle.loads(pickle.dumps(exc))
        assert type(back) is cls and str(back) == str(exc), cls
    back = pickle.loads(pickle.dumps(UnknownTaskError("bogus", ("a",))))
    assert (back.name, back.known) == ("bogus", ("a",))


def test_an_unknown_repair_task_is_refused_before_any_unit(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "a"
    _refused(["ablate", "--repair-task", "bogus", "--out", str(out)], capsys, "bogus")
    assert not out.exists()
    with pytest.raises(UnknownTaskError, match="bogus"):
        definitions.ablation_units(
            ["TwoPileNim"], [1], 1, generated=0, repair_task="bogus", max_rounds=1
        )


# ------------------------------------------------------------------ 3: scheduler address
@pytest.mark.parametrize("address", ["notanaddress", "tcp://[::1"])
def test_a_malformed_scheduler_address_is_a_usage_error(
    address: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    pytest.importorskip("distributed")
    argv = ["curves", *NIM, "--methods", "fcn", "--generated", "0", "--executor", "dask"]
    argv += ["--scheduler", address, "--out", str(tmp_path / "d"), "--quiet"]
    _refused(argv, capsys, "is not a Dask scheduler address")


# ------------------------------------------------------------------ 4: imported records
@pytest.fixture(scope="module")
def record() -> dict[str, Any]:
    """A real record, as `twolip unit` prints it (strict JSON)."""
    rec = safe_io.finite(run_unit(Unit("TwoPileNim", "dsl:50", 1, 0, generated=2)))
    assert rec["status"] == "ok"
    return dict(rec)


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("features", "many"),
        ("learn_seconds", "x"),
        ("test_rate", "abc"),
        ("test_rate", 1e308),
        ("test_rate", None),
        ("train_rate", -0.5),
        ("generated_success", 99),
        ("status", 5),
        ("status", "bogus"),
        ("mixed_buckets", "0"),
    ],
)
def test_records_with_junk_results_are_refused_by_field(
    field: str,
    value: Any,
    record: dict[str, Any],
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
) -> None:
    path = tmp_path / "r.jsonl"
    path.write_text(json.dumps({**record, field: value}) + "\n")
    out = tmp_path / "res"
    err = _refused(["records", "import", str(path), "--out", str(out)], capsys, f"{path}:1:")
    assert repr(field) in err and err.count("\n") == 1
    assert not (out / "results.sqlite").exists() or not ResultStore(out / "results.sqlite").done()


def test_an_ok_record_without_its_rates_is_refused_and_a_real_one_imports(
    record: dict[str, Any], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = tmp_path / "r.jsonl"
    path.write_text(json.dumps({k: v for k, v in record.items() if k != "test_rate"}) + "\n")
    out = tmp_path / "res"
    _refused(["records", "import", str(path), "--out", str(out)], capsys, "test_rate")
    path.write_text(json.dumps(record) + "\n")
    assert _exit(["records", "import", str(path), "--out", str(out)], capsys)[0] == 0
    error = {**record, "status": "error", "error": "RuntimeError: boom", "seed": 1}
    for name in ("test_rate", "train_rate", "generated_rate"):
        del error[name]
    path.write_text(json.dumps(error) + "\n")
    assert _exit(["records", "import", str(path), "--out", str(out)], capsys)[0] == 0


# ------------------------------------------------------------------ 5, 6: sizes and bounds
@pytest.mark.parametrize(
    ("argv", "expected"),
    [
        (["ablate", "--generated", "-2"], "0..100000"),
        (["transfer", "--generated", "-2"], "0..100000"),
        (["curves", "--generated", "100001"], "0..100000"),
        (["run", "--generated", "-5"], "0..100000"),
        (["ablate", "--max-rounds", "-1"], "0..100"),
        (["ablate", "--max-rounds", "101"], "0..100"),
        (["curves", *NIM, "--methods", "dsl:99999999999999999999999"], "1..100000"),
        (["curves", *NIM, "--methods", f"lpp:{MAX_PROGRAMS + 1}"], "1..100000"),
        (["curves", *NIM, "--methods", "dsl:\u00b2"], "dsl:N"),
    ],
)
def test_out_of_range_sizes_are_refused(
    argv: list[str], expected: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "o"
    _refused([*argv, "--out", str(out), "--quiet"], capsys, expected)
    assert not (out / "results.sqlite").exists()


def test_every_sweep_checks_its_generated_count() -> None:
    with pytest.raises(SweepError, match="generated"):
        definitions.ablation_units(
            ["TwoPileNim"], [1], 1, generated=-2, repair_task="TwoPileNim", max_rounds=1
        )
    with pytest.raises(SweepError, match="generated"):
        definitions.transfer_units(1, 1, generated=-2)
    with pytest.raises(SweepError, match="generated"):
        definitions.curve_units(["TwoPileNim"], ["fcn"], [1], 1, generated=10**6, llm={})
    assert check_methods([f"dsl:{MAX_PROGRAMS}"]) == [f"dsl:{MAX_PROGRAMS}"]


# ------------------------------------------------------------------ 7: unit options
UNIT = {"task": "TwoPileNim", "method": "guided", "num_demos": 1, "seed": 0}


@pytest.mark.parametrize(
    ("options", "expected"),
    [
        ({"bogus": 1}, "'bogus' unknown to method"),
        ({"use_map": "false"}, "'use_map' must be True or False"),
        ({"rounds": "x"}, "'rounds' must be an integer"),
        ({"rounds": -1}, "'rounds' must be an integer"),
        ({"rounds": True}, "'rounds' must be an integer"),
    ],
)
def test_bad_unit_options_are_refused_when_the_unit_is_parsed(
    options: dict[str, Any], expected: str, capsys: pytest.CaptureFixture[str]
) -> None:
    with pytest.raises(UnitError, match=expected):
        Unit.from_json({**UNIT, "options": options})
    _refused(["unit", json.dumps({**UNIT, "options": options})], capsys, expected)


@pytest.mark.parametrize(
    ("method", "options", "expected"),
    [
        ("fcn", {"rounds": 2}, "expected no options"),
        ("transfer", {"source": "Nope"}, "'source' must be one of"),
        ("cap", {"llm_timeout_s": 0}, "'llm_timeout_s'"),
        ("cap", {"llm_offline": 1}, "'llm_offline'"),
        ("dsl:0", {}, "1..100000"),
    ],
)
def test_options_and_budgets_are_checked_per_method(
    method: str, options: dict[str, Any], expected: str
) -> None:
    with pytest.raises(UnitError, match=expected):
        Unit.from_json({**UNIT, "method": method, "options": options})


def test_the_units_of_every_sweep_parse_back(tmp_path: Path) -> None:
    """The options the sweeps themselves write (MAP/mixture, rounds, transfer, LLM) pass."""
    llm = {
        "llm_model": "m",
        "llm_api_key_env": "K",
        "llm_base_url": "http://127.0.0.1:1/v1",
        "llm_cache": str(tmp_path / "c.sqlite"),
        "llm_offline": True,
        "llm_max_concurrent": 2,
        "llm_timeout_s": 0.5,
        "llm_total_timeout_s": 60.0,
        "llm_retries": 0,
    }
    units = [
        *definitions.ablation_units(
            ["TwoPileNim"], [1], 1, generated=2, repair_task="TwoPileNim", max_rounds=2
        ),
        *definitions.transfer_units(1, 1, generated=2),
        *definitions.curve_units(
            ["TwoPileNim"], ["llm", "cap", "vlm", "dsl:50"], [1], 1, generated=2,
            llm=llm,
        ),
    ]  # fmt: skip
    for u in units:
        assert Unit.from_json(u.to_json()) == u


def test_a_plugin_method_keeps_its_own_options(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(METHODS, "test-any", Method("test-any", _corner))
    unit = Unit.from_json({**UNIT, "method": "test-any", "options": {"whatever": [1]}})
    assert unit.option("whatever", None) == [1]


# ------------------------------------------------------------------ 8: the environment
def _corner(unit: Unit, demo_ids: list[int]) -> MethodOutput:
    return MethodOutput(act=lambda codes, rng: (0, 0))


def _needs_key(unit: Unit, demo_ids: list[int]) -> MethodOutput:
    import os

    if not os.environ.get("TEST_HOSTILE_KEY"):
        raise MissingAPIKeyError("no API key: expected TEST_HOSTILE_KEY to be set")
    return _corner(unit, demo_ids)


def test_an_environment_error_stops_the_sweep_and_is_never_recorded(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setitem(METHODS, "test-corner", Method("test-corner", _corner))
    monkeypatch.setitem(METHODS, "test-key", Method("test-key", _needs_key))
    monkeypatch.delenv("TEST_HOSTILE_KEY", raising=False)
    units = [
        Unit("TwoPileNim", m, 1, s, generated=0, horizon=3)
        for m in ("test-corner", "test-key")
        for s in range(2)
    ]
    store = ResultStore(tmp_path / "results.sqlite")
    pool = ThreadPoolExecutor(1)
    with pytest.raises(SweepStoppedError, match="TEST_HOSTILE_KEY") as info:
        run_sweep(units, store, executor=pool)
    assert "rerun the same command" in str(info.value)
    kept = store.records()
    assert [r["method"] for r in kept] == ["test-corner", "test-corner"], "no error record"
    assert all(r["status"] == "ok" for r in kept)
    monkeypatch.setenv("TEST_HOSTILE_KEY", "k")  # fixed: the rerun runs the units left
    ran = run_sweep(units, store, executor=pool)
    assert sorted(r["method"] for r in ran) == ["test-key", "test-key"]
    pool.shutdown()
    monkeypatch.delenv("TEST_HOSTILE_KEY")
    with pytest.raises(MissingAPIKeyError):  # `twolip unit` prints no record for it either
        run_unit(units[-1])


class _UnpicklableError(Exception):
    def __init__(self) -> None:  # rebuilt from its args, it fails: as the OpenAI SDK's errors
        super().__init__("a", "b")


def _no_server(unit: Unit, demo_ids: list[int]) -> MethodOutput:
    try:
        raise _UnpicklableError
    except _UnpicklableError as exc:
        raise LLMConnectionError("cannot connect to the LLM server") from exc


def test_an_environment_error_crosses_the_process_pool_without_its_cause(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Where Dask (tblib) is loaded, a worker's exception is pickled with its causes; one that
    cannot be rebuilt would break the pool, so the error is raised without them."""
    monkeypatch.setitem(METHODS, "test-no-server", Method("test-no-server", _no_server))
    unit = Unit("TwoPileNim", "test-no-server", 1, 0, generated=0, horizon=3)
    with pytest.raises(LLMConnectionError) as info:
        run_unit(unit)
    assert info.value.__cause__ is None and info.value.__context__ is None
    store = ResultStore(tmp_path / "results.sqlite")
    with pytest.raises(SweepStoppedError, match="LLMConnectionError"):
        run_sweep([unit], store, jobs=1)  # the local process pool
    assert store.records() == []


def test_an_llm_sweep_without_a_key_warns_then_stops_at_its_first_request(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    """Not refused up front (a rerun the cache answers needs no key), but warned, and the
    first request the cache cannot answer stops the sweep without recording the unit."""
    monkeypatch.delenv("OPENAI_API_KEY", raising=False)
    out = tmp_path / "k"
    argv = ["curves", "--tasks", "StopTheFall", "--methods", "llm,dsl:20"]
    argv += ["--num-demos", "1,2", "--seeds", "2", "--base-url", "http://127.0.0.1:1/v1"]
    argv += ["--llm-cache", str(tmp_path / "cache.sqlite"), "--jobs", "1"]
    argv += ["--model", "m", "--out", str(out)]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert "no API key in OPENAI_API_KEY" in err and "MissingAPIKeyError" in err
    methods = {r["method"] for r in ResultStore(out / "results.sqlite").records()}
    assert "llm" not in methods, "the key's absence is never a result"


def test_a_refused_connection_stops_the_sweep_and_the_rerun_retries(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.setenv("OPENAI_API_KEY", "test")
    out = tmp_path / "c"
    argv = ["curves", *NIM, "--methods", "llm", "--generated", "0", "--jobs", "1"]
    argv += ["--base-url", "http://127.0.0.1:1/v1", "--model", "m", "--llm-retries", "0"]
    argv += ["--llm-cache", str(tmp_path / "cache.sqlite"), "--out", str(out), "--quiet"]
    _refused(argv, capsys, "LLMConnectionError")
    assert ResultStore(out / "results.sqlite").records() == []
    assert not (out / "results.md").exists()


# ------------------------------------------------- bounds, methods, stores and standard input
_RECORD_BOUNDS = [("seed", 2**63), ("seed", 2**32), ("gen_seed", 2**63), ("num_demos", 11)]


@pytest.mark.parametrize(("field", "value"), _RECORD_BOUNDS)
def test_records_beyond_the_bounds_are_refused_not_a_crash(
    field: str, value: int, record: dict[str, Any], tmp_path: Path, capsys: Any
) -> None:
    """A seed of 2**63 once reached SQLite (integer overflow: an internal error)."""
    path = tmp_path / "r.jsonl"
    path.write_text(json.dumps({**record, field: value}) + "\n")
    out = tmp_path / "res"
    err = _refused(["records", "import", str(path), "--out", str(out)], capsys, f"{path}:1:")
    assert BOUNDS[field].message(f"unit field {field!r}", value) in err
    assert not out.exists()


@pytest.mark.parametrize(("field", "value"), [*_RECORD_BOUNDS, ("horizon", 0)])
def test_twolip_unit_refuses_fields_beyond_the_bounds(
    field: str, value: int, capsys: pytest.CaptureFixture[str]
) -> None:
    unit = {"task": "TwoPileNim", "method": "dsl:10", "num_demos": 1, "seed": 0}
    err = _refused(["unit", json.dumps({**unit, field: value})], capsys, "must be an integer in")
    assert BOUNDS[field].message(f"unit field {field!r}", value) in err


@pytest.mark.parametrize(
    "argv",
    [
        ["learn", "Chase", "--programs", "100000000"],
        ["learn", "Chase", "--rounds", "101"],
        ["learn", "Chase", "--particles", "1000000"],
        ["learn", "Chase", "--num-negatives", "1000000"],
        ["learn", "Chase", "--queries", "1000000"],
        ["learn", "Chase", "--num-demos", "11"],
        ["learn", "Chase", "--seed", str(2**32)],
        ["learn", "Chase", "--max-requests", "0"],
        ["run", "Chase", "--gen-seed", str(2**63)],
        ["curves", "--seeds", "99999999999", "--out", "x"],
        ["curves", "--jobs", "100000", "--out", "x"],
        ["curves", "--max-concurrent", "100000", "--out", "x"],
        ["transfer", "--num-demos", "11", "--out", "x"],
        ["show", "m.json", "--top", "1000000000"],
        ["games", "check", "Chase", "--generated", "1000000000"],
        ["evaluate", "m.json", "--generated", "0"],
    ],
)
def test_every_count_option_has_an_upper_bound(
    argv: list[str], capsys: pytest.CaptureFixture[str]
) -> None:
    """Refused by argparse, with the bounds table's message: counts that once exhausted memory
    with no output (``curves --seeds`` of eleven digits, ``learn --programs 10**8``)."""
    from twolip.cli import build_parser

    with pytest.raises(SystemExit) as info:
        build_parser().parse_args(argv)
    assert info.value.code == 2
    assert "must be an integer in" in capsys.readouterr().err


def test_one_message_for_a_seed_from_every_door(
    nim_model_file: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """The command line, a unit's JSON, a model file and the Python API refuse a seed past
    numpy's range with the bounds table's words."""
    from twolip.errors import InvalidSettingsError, ModelFileError
    from twolip.learner import PolicyLearner
    from twolip.policy.model_schema import check_model

    value = 2**32
    said = BOUNDS["seed"].message("seed", value)
    _refused(["learn", "TwoPileNim", "--seed", str(value)], capsys, said)
    unit = {"task": "TwoPileNim", "method": "dsl:10", "num_demos": 1, "seed": value}
    with pytest.raises(UnitError) as in_unit:
        Unit.from_json(unit)
    with pytest.raises(InvalidSettingsError) as in_python:
        PolicyLearner(seed=value).check_settings()
    model = {**json.loads(nim_model_file.read_text()), "seed": value}
    with pytest.raises(ModelFileError) as in_file:
        check_model(model, "m.json")
    for error in (in_unit.value, in_python.value, in_file.value):
        assert said.removeprefix("seed ") in str(error)


@pytest.mark.parametrize("method", ["", "bogus", " guided"])
def test_twolip_unit_refuses_a_method_that_does_not_exist(
    method: str, capsys: pytest.CaptureFixture[str]
) -> None:
    unit = {"task": "TwoPileNim", "method": method, "num_demos": 1, "seed": 0}
    _refused(["unit", json.dumps(unit)], capsys, "unknown method")


def test_records_of_a_method_that_does_not_exist_are_refused(
    record: dict[str, Any], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = tmp_path / "r.jsonl"
    path.write_text(json.dumps({**record, "method": "telepathy"}) + "\n")
    out = tmp_path / "res"
    _refused(["records", "import", str(path), "--out", str(out)], capsys, "unknown method")
    assert not out.exists()


class _EndlessStdin:
    """Standard input that never ends (``< /dev/zero``), as text and as bytes."""

    class _Bytes:
        def read(self, n: int = -1) -> bytes:
            return b"\n" * (n if n > 0 else safe_io.MAX_FILE_BYTES + 1)

    buffer = _Bytes()

    def read(self, n: int = -1) -> str:
        return "\n" * (n if n > 0 else safe_io.MAX_FILE_BYTES + 1)


def test_records_from_standard_input_stop_at_the_file_cap(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.setattr("sys.stdin", _EndlessStdin())
    out = tmp_path / "res"
    _refused(["records", "import", "-", "--out", str(out)], capsys, "byte limit")
    assert not out.exists()


def test_a_refused_import_creates_no_folder_and_no_database(
    record: dict[str, Any], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = tmp_path / "r.jsonl"
    path.write_text(json.dumps({**record, "test_rate": 2.0}) + "\n")
    out = tmp_path / "new" / "results"
    _refused(["records", "import", str(path), "--out", str(out)], capsys, "test_rate")
    assert not (tmp_path / "new").exists()


def _other_tables(path: Path) -> None:
    import sqlite3

    con = sqlite3.connect(path)
    con.execute("CREATE TABLE notes (text TEXT)")
    con.execute("INSERT INTO notes VALUES ('mine')")
    con.commit()
    con.close()


def _results_of_other_columns(path: Path) -> None:
    import sqlite3

    con = sqlite3.connect(path)
    con.execute("CREATE TABLE results (key TEXT PRIMARY KEY, payload BLOB)")
    con.commit()
    con.close()


@pytest.mark.parametrize("make", [_other_tables, _results_of_other_columns])
def test_a_database_of_another_schema_is_refused_and_left_byte_for_byte(
    make: Any, record: dict[str, Any], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "res"
    out.mkdir()
    db = out / "results.sqlite"
    make(db)
    before = db.read_bytes()
    path = tmp_path / "r.jsonl"
    path.write_text(json.dumps(record) + "\n")
    _refused(["records", "import", str(path), "--out", str(out)], capsys, "left untouched")
    assert db.read_bytes() == before
    assert sorted(p.name for p in out.iterdir()) == ["results.sqlite"]  # no -wal, no -shm


def test_an_empty_database_file_is_refused_with_the_recovery_advice(
    record: dict[str, Any], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "res"
    out.mkdir()
    (out / "results.sqlite").touch()
    path = tmp_path / "r.jsonl"
    path.write_text(json.dumps(record) + "\n")
    argv = ["records", "import", str(path), "--out", str(out)]
    err = _refused(argv, capsys, "an empty file (0 bytes)")
    assert "results.sqlite.damaged" in err and "rerun the same command" in err
    assert (out / "results.sqlite").stat().st_size == 0


def test_a_row_whose_key_is_not_its_records_unit_is_refused_before_any_unit_runs(
    record: dict[str, Any], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """Otherwise the row's key counts as finished and the record's own unit runs again: the
    same unit twice in summary.csv."""
    import sqlite3

    store = ResultStore(tmp_path / "results.sqlite")
    unit = Unit.of_record(record)
    store.put(unit, record)
    other = Unit("TwoPileNim", "dsl:50", 1, 1, generated=2)
    con = sqlite3.connect(store.path)
    con.execute("UPDATE results SET key = ?", (other.key,))
    con.commit()
    con.close()
    with pytest.raises(ResultStoreError, match="the record of another unit") as err:
        store.done()
    assert "DELETE FROM results" in str(err.value)
    assert _exit(["records", "import", "-", "--out", str(tmp_path)], capsys)[0] == 2
