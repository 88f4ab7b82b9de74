"""Contract tests over every sweep method in the registry: a new method is tested the day it is
registered. Each runs as a unit twice: it succeeds, its record is plain JSON, and the same unit
(same seed and settings) gives the same record. LLM methods get a scripted loopback reply: this
checks the wiring, never what a model would achieve."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest

from tests.experiments.test_sweep_llm import FEATURES, NIM_POLICY
from tests.llm_server import FakeOpenAIServer
from twolip.experiments.methods import METHODS, run_unit
from twolip.experiments.unit import Unit

LLM_REPLIES = {"llm": FEATURES, "cap": NIM_POLICY, "vlm": '{"row": 0, "col": 0}'}
"""A scripted reply for every LLM method; a new one must add its own here."""
TASK_OF = {"transfer": "ReachTheCorner"}
RULE_METHODS = ("guided", "dsl", "lpp", "transfer", "llm")
"""Methods that act by a learned rule, which can abstain: their records say how often."""
VOLATILE = ("learn_seconds", "eval_seconds", "llm_usage")
"""Timings, the process, and the LLM's bill (the second run is answered from the cache)."""


def _unit(method: str, options: dict[str, Any]) -> Unit:
    name = "dsl:200" if method == "dsl" else method
    return Unit(
        TASK_OF.get(method, "TwoPileNim"),
        name,
        1,
        3,
        generated=2,
        horizon=30,
        options=tuple(sorted({"rounds": 1, **options}.items())),
    )


def _stable(record: dict[str, Any]) -> dict[str, Any]:
    return {k: v for k, v in record.items() if k not in VOLATILE}


@pytest.mark.parametrize("method", sorted(METHODS))
def test_every_method_runs_and_is_deterministic(
    method: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    if method == "fcn":
        pytest.importorskip("torch")
    options: dict[str, Any] = {}
    server = None
    if METHODS[method].needs_llm:
        assert method in LLM_REPLIES, f"add a scripted reply for the LLM method {method}"
        monkeypatch.setenv("OPENAI_API_KEY", "test")
        server = FakeOpenAIServer(default={"content": LLM_REPLIES[method]}).__enter__()
        options = {"llm_base_url": server.base_url, "llm_cache": str(tmp_path / "cache.sqlite")}
    try:
        first = run_unit(_unit(method, options))
        second = run_unit(_unit(method, options))
    finally:
        if server is not None:
            server.__exit__(None, None, None)
    assert first["status"] == "ok", first.get("traceback")
    assert json.loads(json.dumps(first, default=str)) == json.loads(json.dumps(first))
    for split in ("train", "test", "generated"):
        assert 0 <= first[f"{split}_success"] <= first[f"{split}_total"]
        if method in RULE_METHODS:
            assert 0 <= first[f"{split}_abstain_rate"] <= 1
    assert _stable(first) == _stable(second)
    if method == "fcn":  # its weights depend on the torch release
        import torch

        assert first["torch_version"] == torch.__version__


def test_an_unknown_method_is_a_failed_record_not_a_crash() -> None:
    record = run_unit(Unit("TwoPileNim", "no-such-method", 1, 0, generated=0))
    assert record["status"] == "error" and "no-such-method" in record["error"]
