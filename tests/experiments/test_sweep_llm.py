"""The LLM methods of the sweeps (llm, cap, vlm) run as units against a loopback server.

Replies are scripted: this checks that the units wire the client, cache and usage through,
never what a model would achieve.
"""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path
from typing import Any

import pytest

from tests.llm_server import FakeOpenAIServer
from twolip.errors import LLMConnectionError
from twolip.experiments.methods import run_unit
from twolip.experiments.unit import Unit

NIM_POLICY = '''```python
def policy(s):
    """Equalise the piles."""
    h, w = len(s), len(s[0])
    r = max(i for i in range(h) for j in range(w) if s[i][j] == 'empty')
    if s[r][0] == 'token':
        return (r, 0)
    if s[r][1] == 'token':
        return (r, 1)
    return (r + 1, 0)
```'''

FEATURES = json.dumps(
    {
        "features": [
            {
                "id": "a",
                "name": "token",
                "source": "def f(s, a):\n    return s[a[0]][a[1]] == 'token'\n",
            },
            {
                "id": "b",
                "name": "bottom",
                "source": "def f(s, a):\n    return a[0] == len(s) - 1\n",
            },
        ]
    }
)


@pytest.fixture(autouse=True)
def _key(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("OPENAI_API_KEY", "test")


def _unit(method: str, server: FakeOpenAIServer, tmp_path: Path) -> Unit:
    opts = {"llm_base_url": server.base_url, "llm_cache": str(tmp_path / "c.sqlite"), "rounds": 1}
    return Unit(
        "TwoPileNim", method, 2, 0, generated=2, horizon=20, options=tuple(sorted(opts.items()))
    )


def _with_options(unit: Unit, **changes: Any) -> Unit:
    return replace(unit, options=tuple(sorted({**dict(unit.options), **changes}.items())))


@pytest.mark.parametrize(
    ("method", "reply"),
    [("cap", NIM_POLICY), ("llm", FEATURES), ("vlm", '{"row": 0, "col": 0}')],
)
def test_llm_method_units(method: str, reply: str, tmp_path: Path) -> None:
    with FakeOpenAIServer(default={"content": reply}) as server:
        rec = run_unit(_unit(method, server, tmp_path))
        assert rec["status"] == "ok", rec.get("traceback")
        assert len(server.requests) >= 1
        n = len(server.requests)
        again = run_unit(_unit(method, server, tmp_path))
        assert len(server.requests) == n, "the second run is answered from the cache"
    for key in ("test_success", "train_success", "generated_success"):
        assert rec[key] == again[key]
    if method == "cap":
        assert rec["test_success"] == 10  # the scripted policy is the expert's rule
    # vlm asks while acting: its bill counts every request of the evaluation
    assert rec["llm_usage"]["requests"] == n
    assert again["llm_usage"]["requests"] == 0 and again["llm_usage"]["cache_hits"] >= 1


def test_llm_timeout_and_retries_reach_the_units_client_and_not_the_key(tmp_path: Path) -> None:
    import time

    from twolip.cli import build_parser
    from twolip.cli.common import llm_options

    parser = build_parser()
    plain = parser.parse_args(["curves", "--model", "m", "--out", str(tmp_path)])
    assert not {"llm_timeout_s", "llm_total_timeout_s", "llm_retries"} & set(llm_options(plain))
    given = parser.parse_args(
        [
            "curves",
            "--out",
            str(tmp_path),
            "--model",
            "m",
            "--llm-timeout",
            "0.5",
            "--llm-retries",
            "0",
        ]
    )
    opts = llm_options(given)
    assert (opts["llm_timeout_s"], opts["llm_retries"]) == (0.5, 0)
    with FakeOpenAIServer(default={"content": NIM_POLICY, "delay": 5.0}) as server:
        base = _unit("cap", server, tmp_path)
        timed = _with_options(base, llm_timeout_s=0.5, llm_retries=0)
        assert timed.key == base.key, "how a unit runs is not what it computes"
        t0 = time.monotonic()
        # a timed-out endpoint is the environment's failure: raised, never a stored result
        with pytest.raises(LLMConnectionError, match=r"0\.5 s"):
            run_unit(timed)
        assert time.monotonic() - t0 < 4.0, "the unit's client did not use the 0.5 s timeout"
        assert len(server.requests) == 1, "--llm-retries 0: no retry"


def test_a_server_lost_in_a_later_repair_round_is_not_recorded_as_a_result(
    tmp_path: Path,
) -> None:
    """Round 0 is answered, round 1 meets a rejected key: learning alone would go on with the
    rounds done, but a sweep must not store that shortened run as the method's result."""
    from twolip.errors import LLMAuthenticationError

    refused = {"status": 401, "error": {"message": "Incorrect API key provided."}}
    with FakeOpenAIServer(default=refused) as server:
        server.script([{"content": FEATURES}])
        base = _unit("llm", server, tmp_path)
        unit = _with_options(base, rounds=3)
        with pytest.raises(LLMAuthenticationError):
            run_unit(unit)
        assert len(server.requests) >= 2, "the failure came after the first round"


def _sandbox_workers() -> set[int]:
    """Pids of this process's sandbox worker children (from /proc, as the sandbox tests)."""
    import os

    found = set()
    for proc in Path("/proc").glob("[0-9]*"):
        try:
            ppid = int((proc / "stat").read_text().rsplit(")", 1)[1].split()[1])
            cmdline = (proc / "cmdline").read_bytes()
        except (OSError, IndexError, ValueError):  # a process that ended meanwhile
            continue
        if ppid == os.getpid() and b"sandbox_worker" in cmdline:
            found.add(int(proc.name))
    return found


def _recording_closes(monkeypatch: pytest.MonkeyPatch) -> list[list[Any]]:
    """Per LLM client the units make, a list that gets an entry each time it is closed."""
    from twolip.experiments import methods

    closes: list[list[Any]] = []
    real = methods._llm_client

    def recorded(unit: Unit) -> Any:
        client = real(unit)
        calls: list[Any] = []
        close = client.close
        client.close = lambda: (calls.append(1), close())[1]
        closes.append(calls)
        return client

    monkeypatch.setattr(methods, "_llm_client", recorded)
    return closes


def test_a_cap_fit_that_raises_leaves_no_sandbox_worker_or_open_client(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The first reply fails its test run (so the sandbox worker starts), the second meets a
    rejected key: the unit raises, and nothing it started is left running."""
    from twolip.errors import LLMAuthenticationError

    closes = _recording_closes(monkeypatch)
    bad = "```python\ndef policy(s):\n    return (-5, -5)\n```"
    refused = {"status": 401, "error": {"message": "Incorrect API key provided."}}
    before = _sandbox_workers()
    with FakeOpenAIServer(default=refused) as server:
        server.script([{"content": bad}])
        unit = _with_options(_unit("cap", server, tmp_path), llm_retries=0)
        with pytest.raises(LLMAuthenticationError):
            run_unit(unit)
        assert len(server.requests) == 2, "the failure came after a test run"
    assert _sandbox_workers() == before
    assert len(closes) == 1 and closes[0], "the unit's client was not closed"


def test_a_vlm_policy_that_cannot_be_made_closes_its_client(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from twolip.baselines import vlm

    def refuse(*args: Any, **kwargs: Any) -> None:
        raise ValueError("no policy")

    closes = _recording_closes(monkeypatch)
    monkeypatch.setattr(vlm.VLMPolicy, "__init__", refuse)
    with FakeOpenAIServer(default={"content": '{"row": 0, "col": 0}'}) as server:
        rec = run_unit(_unit("vlm", server, tmp_path))
    assert rec["status"] == "error" and "no policy" in rec["error"]
    assert len(closes) == 1 and closes[0], "the unit's client was not closed"
