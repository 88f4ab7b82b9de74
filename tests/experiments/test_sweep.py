"""Sweeps: units are pure, results land in SQLite as they finish, reruns skip finished units."""

from __future__ import annotations

from concurrent.futures import Executor, Future
from pathlib import Path
from typing import Any

import pytest

from twolip.cli import main
from twolip.experiments import outputs
from twolip.experiments.methods import run_unit
from twolip.experiments.sweep import ResultStore, grid_units, run_sweep
from twolip.experiments.unit import Unit


class InlineExecutor(Executor):
    """Runs units in this process: another executor can run the same units."""

    def __init__(self) -> None:
        self.calls = 0

    def submit(self, fn: Any, /, *args: Any, **kwargs: Any) -> Future[Any]:
        self.calls += 1
        fut: Future[Any] = Future()
        fut.set_result(fn(*args, **kwargs))
        return fut


def test_unit_json_round_trip() -> None:
    u = Unit("TwoPileNim", "dsl:50", 2, 1, generated=3, options=(("rounds", 2),))
    assert Unit.from_json(u.to_json()) == u
    assert Unit.from_json(u.to_json()).key == u.key


def test_run_unit_is_deterministic() -> None:
    u = Unit("TwoPileNim", "dsl:100", 2, 0, generated=3)
    a, b = run_unit(u), run_unit(u)
    for key in ("test_success", "train_success", "generated_success", "features", "rule"):
        assert a[key] == b[key]
    assert a["status"] == "ok" and a["test_total"] == 10 and a["generated_total"] == 3


def test_unknown_method_is_a_failed_record_not_a_crash() -> None:
    rec = run_unit(Unit("TwoPileNim", "no-such-method", 1, 0))
    assert rec["status"] == "error" and "unknown method" in rec["error"]


def test_sweep_resumes(tmp_path: Path) -> None:
    store = ResultStore(tmp_path / "results.sqlite")
    units = grid_units(["TwoPileNim"], ["dsl:50"], [1, 2], 2, generated=2)
    ex = InlineExecutor()
    first = run_sweep(units[:2], store, executor=ex)
    assert len(first) == 2 and ex.calls == 2
    rest = run_sweep(units, store, executor=ex)
    assert len(rest) == 2 and ex.calls == 4, "finished units are skipped"
    assert run_sweep(units, store, executor=ex) == [] and ex.calls == 4
    rows = outputs.summarize(store.records())
    assert [(r["num_demos"], r["seeds"]) for r in rows] == [(1, 2), (2, 2)]
    table = outputs.markdown_table(rows)
    assert table.splitlines()[0] == "| task | method | 1 demo | 2 demos | features |"
    assert "± " in table


@pytest.mark.parametrize("cmd", ["curves"])
def test_curves_command_writes_outputs(tmp_path: Path, cmd: str) -> None:
    out = tmp_path / "sweep"
    argv = [
        cmd,
        "--tasks",
        "TwoPileNim",
        "--methods",
        "dsl:50",
        "guided",
        "--num-demos",
        "1,2",
        "--seeds",
        "1",
        "--generated",
        "2",
        "--jobs",
        "1",
        "--out",
        str(out),
        "--quiet",
    ]
    assert main(argv) == 0
    for name in (
        "results.sqlite",
        "summary.csv",
        "results.md",
        "fig3_test_success.png",
        "figA2_train_success.png",
        "fig2_features.png",
    ):
        assert (out / name).exists(), name
    assert main(argv) == 0  # rerun: nothing left to do, outputs rewritten


def test_ablate_and_transfer_commands_write_figures(tmp_path: Path) -> None:
    out = tmp_path / "abl"
    common = ["--seeds", "1", "--generated", "1", "--jobs", "1", "--quiet"]
    argv = [
        "ablate",
        "--tasks",
        "TwoPileNim",
        "--num-demos",
        "1",
        "--repair-task",
        "TwoPileNim",
        "--max-rounds",
        "1",
        "--out",
        str(out),
        *common,
    ]
    assert main(argv) == 0
    assert (out / "fig4b_map_vs_mixture.png").exists()
    assert (out / "figA3_repair_rounds.png").exists()
    assert "use_map=True" in (out / "ablation.md").read_text()
    out = tmp_path / "tr"
    assert main(["transfer", "--num-demos", "1", "--out", str(out), *common]) == 0
    assert (out / "fig4a_transfer.png").exists()
    text = (out / "transfer.md").read_text()
    assert "transfer" in text and "guided" in text


def test_methods_have_one_name_and_the_earlier_names_are_read(tmp_path: Path) -> None:
    from twolip.errors import SweepError
    from twolip.experiments.sweep import check_methods

    assert check_methods(["twolip-guided", "oracle-dsl:50", "twolip-llm", "lpp"]) == [
        "guided",
        "dsl:50",
        "llm",
        "lpp",
    ]
    with pytest.raises(SweepError, match="twice"):
        check_methods(["guided", "twolip-guided"])
    old = Unit.from_json(
        {"task": "TwoPileNim", "method": "oracle-dsl:50", "num_demos": 1, "seed": 0}
    )
    new = Unit("TwoPileNim", "dsl:50", 1, 0)
    assert old == new and old.to_json()["method"] == "dsl:50"
    # a record stored under the earlier name is found under the unit's key and read by name
    store = ResultStore(tmp_path / "results.sqlite")
    record = {**new.to_json(), "method": "oracle-dsl:50", "status": "ok"}
    store.put(new, record)
    store.check_rows()
    assert new.key in store.done()
    assert [r["method"] for r in store.records()] == ["dsl:50"]


def test_an_alias_of_an_llm_method_keeps_its_llm_options() -> None:
    from twolip.experiments.definitions import curve_units

    llm = {"llm_model": "local-model"}
    (alias,) = curve_units(["TwoPileNim"], ["twolip-llm"], [1], 1, generated=0, llm=llm)
    (named,) = curve_units(["TwoPileNim"], ["llm"], [1], 1, generated=0, llm=llm)
    assert alias == named and dict(alias.options)["llm_model"] == "local-model"
