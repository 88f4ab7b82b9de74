"""The CAP+Demo baseline and the sandbox's policy mode, against a loopback OpenAI-compatible server.

Every reply here is scripted by the test: these tests check plumbing (prompting, code extraction,
re-prompting, the sandbox, caching, transcripts, wasted steps), never results. Nothing in them is
what an LLM wrote or a measure of how well an LLM writes policies; the "good" policy is the
TwoPileNim expert's rule written as code by hand.
"""

from __future__ import annotations

import json
import os
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from tests.llm_server import FakeOpenAIServer
from twolip.baselines.cap import CaPPolicy, extract_code, policy_prompt
from twolip.data import Demonstration, collect_demonstrations
from twolip.errors import (
    CaPError,
    CodeExtractionError,
    LLMResponseError,
    OfflineCacheMissError,
    TwolipError,
)
from twolip.evaluation import evaluate
from twolip.features.sandbox import FeatureSandbox
from twolip.features.sandbox_worker import SAFE_BUILTIN_NAMES
from twolip.features.source_check import check_policy_source, check_source
from twolip.features.workers import SandboxLimits
from twolip.games import get_game
from twolip.llm.client import LLMClient
from twolip.llm.config import LLMConfig
from twolip.splits import TEST_SPLIT

NIM = get_game("TwoPileNim")
LIMITS = SandboxLimits(memory_mb=256, wall_seconds_per_feature=0.3)

# The TwoPileNim expert's rule, written by hand for these tests.
EXPERT = '''def policy(s):
    """Equalise the piles: take from the taller pile at the lowest empty row."""
    h, w = len(s), len(s[0])
    r = max(i for i in range(h) for j in range(w) if s[i][j] == 'empty')
    if s[r][0] == 'token':
        return (r, 0)
    if s[r][1] == 'token':
        return (r, 1)
    return (r + 1, 0)
'''


def fenced(code: str, prose: str = "Here is the policy.") -> str:
    return f"{prose}\n\n```python\n{code}```\n\nIt follows the demonstrations."


def only_on_first_height(body: str) -> str:
    """The expert's rule on grids as tall as the first demonstrated state, ``body`` elsewhere
    (so the test run passes and the test instances, of other heights, get ``body``)."""
    lines = EXPERT.splitlines()
    return "\n".join(
        [lines[0], lines[1], f"    if len(s) != {HEIGHT}:", f"        {body}", *lines[2:]]
    )


pytestmark = pytest.mark.usefixtures("llm_env")


@pytest.fixture
def server(silent_server: FakeOpenAIServer) -> FakeOpenAIServer:
    return silent_server


@pytest.fixture(scope="module")
def demos() -> list[Demonstration]:
    return collect_demonstrations(NIM, [0, 1])


HEIGHT = 14  # of demonstration 0's first state; no test instance is this tall


@pytest.fixture(scope="module")
def box() -> Iterator[FeatureSandbox]:
    with FeatureSandbox(LIMITS, workers=1) as sandbox:
        yield sandbox


def make_client(server: FakeOpenAIServer, tmp_path: Path, **changes: Any) -> LLMClient:
    options: dict[str, Any] = {
        "base_url": server.base_url,
        "cache_path": tmp_path / "cache.sqlite",
        "backoff_s": 0.001,
        "timeout_s": 5.0,
        "max_retries": 0,
    }
    options.update(changes)
    return LLMClient(LLMConfig(**options))


def make_policy(
    server: FakeOpenAIServer, tmp_path: Path, demos: list[Demonstration], **kwargs: Any
) -> CaPPolicy:
    return CaPPolicy(make_client(server, tmp_path), NIM, demos, limits=LIMITS, **kwargs)


def run_test_split(policy: CaPPolicy, horizon: int = 200, n: int = len(TEST_SPLIT)) -> Any:
    """The first ``n`` held-out canonical instances (a timed-out step costs a worker restart)."""
    canonical = NIM.canonical_codes()
    ids = TEST_SPLIT[:n]
    return evaluate(
        NIM, policy.act, [canonical[i] for i in ids], ids, split="test", horizon=horizon
    )


# ------------------------------------------------------------------------------ sandbox
def test_policy_check_uses_the_feature_rules_with_one_parameter() -> None:
    assert check_policy_source(EXPERT).ok
    assert check_policy_source(EXPERT).function_name == "policy"
    assert not check_source(EXPERT).ok  # a policy is not a feature, nor the reverse
    assert not check_policy_source("def f(s, a):\n    return True\n").ok
    cases = {
        "def policy(s, a):\n    return (0, 0)\n": "one positional parameter",
        "def policy(s=1):\n    return (0, 0)\n": "one positional parameter",
        "def choose(s):\n    return (0, 0)\n": "must be named policy",
        "def g(s):\n    return 0\ndef policy(s):\n    return (0, 0)\n": "inside policy",
        "import os\ndef policy(s):\n    return (0, 0)\n": "forbidden: import",
        "def policy(s):\n    return ().__class__.__bases__[0]\n": "'__'",
        "def policy(s):\n    return open('x', 'w')\n": "forbidden: name 'open'",
        "def policy(s):\n    return s.base\n": "attribute 'base'",
        "def policy(s):\n    return eval('(0, 0)')\n": "forbidden: name 'eval'",
        "def policy(s)\n    return (0, 0)\n": "SyntaxError",
    }
    for source, reason in cases.items():
        check = check_policy_source(source)
        assert not check.ok and reason in str(check.reason), (source, check.reason)


@pytest.mark.parametrize(
    ("body", "expected"),
    [
        ("return (1, 0)", ((1, 0), None)),
        ("return [1, 1]", ((1, 1), None)),
        ("r = (s == 'token').nonzero()\n    return r[0][0], r[1][0]", ((0, 1), None)),
        ("return (s == 'token').nonzero()[0][:2]", ((0, 1), None)),
        ("return (2, 0)", (None, "returned (2, 0), off the 2x2 grid")),
        ("return (0, -1)", (None, "returned (0, -1), off the 2x2 grid")),
        ("return (10 ** 5000, 0)", (None, "off the 2x2 grid")),
        ("return (1.0, 0)", (None, "holding float, not two ints")),
        ("return (True, 0)", (None, "holding bool, not two ints")),
        ("return (0, 0, 0)", (None, "tuple of length 3, not a pair")),
        ("return None", (None, "returned NoneType, not a pair")),
        ("return 'up'", (None, "returned str, not a pair")),
        ("return 1 // 0", (None, "raised ZeroDivisionError while choosing an action")),
        ("return policy(s)", (None, "raised RecursionError")),
        ("x = [0] * 10 ** 10\n    return (0, 0)", (None, "ran out of memory")),
    ],
)
def test_call_policy_returns_a_cell_or_why_not(
    box: FeatureSandbox, body: str, expected: tuple[Any, str | None]
) -> None:
    grid = np.array([["empty", "token"], ["token", "token"]], dtype=object)
    cell, error = box.call_policy(f"def policy(s):\n    {body}\n", grid)
    want_cell, want_error = expected
    assert cell == want_cell
    if want_error is None:
        assert error is None
        assert cell is not None and all(type(x) is int for x in cell)
    else:
        assert error is not None and want_error in error


def test_call_policy_contains_a_loop_and_keeps_serving(box: FeatureSandbox) -> None:
    grid = np.array([["empty"], ["token"]], dtype=object)
    box.call_policy("def policy(s):\n    return (0, 0)\n", grid)
    before = box.worker_pids
    cell, error = box.call_policy("def policy(s):\n    while True:\n        pass\n", grid)
    assert cell is None and error == "timed out after 0.3 s"
    for pid in before:  # the overrunning worker was killed and reaped
        with pytest.raises(ProcessLookupError):
            os.kill(pid, 0)
    assert box.call_policy("def policy(s):\n    return (1, 0)\n", grid) == ((1, 0), None)
    grid_feature = "def f(s, a):\n    return s[a[0]][a[1]] == 'token'\n"
    (out,) = box.evaluate_grid([grid_feature], grid)  # features still work on the same sandbox
    assert out.values is not None and out.values.tolist() == [[False], [True]]


def test_call_policy_is_cheap_per_step(box: FeatureSandbox) -> None:
    grid = NIM.decode(NIM.canonical_codes()[0])
    box.call_policy(EXPERT, grid)  # defines it in the worker
    start = time.perf_counter()
    for _ in range(200):
        cell, error = box.call_policy(EXPERT, grid)
    assert error is None and cell == NIM.expert_codes(NIM.canonical_codes()[0])
    assert time.perf_counter() - start < 3.0  # one round trip each, no redefinition


# ------------------------------------------------------------------------------ extraction
def test_extract_code_takes_the_last_python_block_that_defines_policy() -> None:
    assert extract_code(fenced(EXPERT)) == EXPERT
    two = fenced("def policy(s):\n    return (0, 0)\n") + "\nFixed:\n" + fenced(EXPERT)
    assert extract_code(two) == EXPERT
    other = "```json\n{}\n```\n" + fenced(EXPERT) + "```\nprint(1)\n```"
    assert extract_code(other) == EXPERT
    assert extract_code("Sure:\n" + EXPERT) == EXPERT  # no fence at all
    assert extract_code("```python\n" + EXPERT) == EXPERT  # cut off by the length limit
    indented = "```python\n" + "".join("    " + ln + "\n" for ln in EXPERT.splitlines()) + "```"
    assert extract_code(indented) == EXPERT
    with pytest.raises(CodeExtractionError, match="no code defining"):
        extract_code("I cannot tell what the expert does.")


def test_prompt_holds_the_environment_demonstrations_and_the_contract(
    demos: list[Demonstration],
) -> None:
    messages = policy_prompt(NIM, demos, prompt_chars=24_000)
    assert [m["role"] for m in messages] == ["system", "user"]
    user = messages[1]["content"]
    for section in ("# ENVIRONMENT", "# POLICY INTERFACE", "# DEMONSTRATIONS", "# TASK"):
        assert section in user
    assert NIM.rules in user
    assert "the expert clicks (5, 1), which holds token" in user
    assert "def policy(s)" in user and "```python" in user and "docstring" in user
    assert ", ".join(SAFE_BUILTIN_NAMES) in user
    assert "imports" in user
    assert sum(len(m["content"]) for m in messages) <= 24_000
    small = policy_prompt(NIM, demos, prompt_chars=9_000)
    assert sum(len(m["content"]) for m in small) <= 9_000
    assert "Omitted to fit the prompt budget" in small[1]["content"]


# ------------------------------------------------------------------------------ fit and act
def test_a_good_policy_wins_the_test_instances(
    server: FakeOpenAIServer, tmp_path: Path, demos: list[Demonstration]
) -> None:
    server.script([{"content": fenced(EXPERT)}])
    with make_policy(server, tmp_path, demos) as policy:
        assert policy.fit() is policy
        assert policy.source == EXPERT and policy.attempts == 1 and not policy.gave_up
        report = run_test_split(policy)
        assert report.success == report.total == 10
        assert all(e.wasted == 0 for e in report.episodes)
    assert len(server.requests) == 1
    assert server.requests[0]["temperature"] == 0.0


def test_a_syntax_error_is_sent_back_and_the_next_reply_used(
    server: FakeOpenAIServer, tmp_path: Path, demos: list[Demonstration]
) -> None:
    broken = EXPERT.replace("def policy(s):", "def policy(s)")
    server.script([{"content": fenced(broken)}, {"content": fenced(EXPERT)}])
    transcripts = tmp_path / "transcripts"
    with make_policy(server, tmp_path, demos, transcript_dir=transcripts) as policy:
        policy.fit()
        assert policy.source == EXPERT and policy.attempts == 2
        assert len(policy.errors) == 1 and "SyntaxError line 1" in policy.errors[0]
    second = server.requests[1]["messages"]
    assert [m["role"] for m in second] == ["system", "user", "assistant", "user"]
    assert second[2]["content"] == fenced(broken)
    assert "SyntaxError line 1" in second[3]["content"] and "def policy(s)" in second[3]["content"]
    records = [
        json.loads(line) for line in (transcripts / "cap_transcript.jsonl").read_text().splitlines()
    ]
    assert [r.get("attempt") for r in records] == [1, 2, None]
    assert "SyntaxError" in records[0]["error"] and records[0]["code"] == broken.strip() + "\n"
    assert records[1]["error"] is None and records[1]["reply"] == fenced(EXPERT)
    assert records[2] == {"final": True, "attempts": 2, "source": EXPERT, "gave_up": False}


def test_hostile_replies_are_refused_and_every_step_is_wasted(
    server: FakeOpenAIServer, tmp_path: Path, demos: list[Demonstration]
) -> None:
    marker = tmp_path / "escaped"
    hostile = [
        f"import os\ndef policy(s):\n    os.system('touch {marker}')\n    return (0, 0)\n",
        "def policy(s):\n    k = ().__class__.__bases__[0].__subclasses__()\n    return (0, 0)\n",
        "def policy(s):\n    while True:\n        pass\n",
    ]
    server.script([{"content": fenced(code)} for code in hostile])
    with make_policy(server, tmp_path, demos) as policy:
        policy.fit()
        assert policy.source is None and policy.gave_up and policy.attempts == 3
        assert "forbidden: import" in policy.errors[0]
        assert "'__'" in policy.errors[1]
        assert "timed out" in policy.errors[2]
        report = run_test_split(policy, horizon=5)
        assert report.success == 0
        assert all(e.wasted == e.steps == 5 for e in report.episodes)
        assert policy.wasted_steps == 50
    assert len(server.requests) == 3
    assert not marker.exists()


@pytest.mark.parametrize(
    ("body", "reason"),
    [
        ("while True:\n            pass", "timed out"),
        ("return policy(s)", "RecursionError"),
        ("x = [0] * 10 ** 10", "ran out of memory"),
        ("return (len(s), 0)", "off the"),
        ("return (0.5, 0)", "not two ints"),
    ],
)
def test_code_that_fails_after_the_test_run_wastes_steps(
    server: FakeOpenAIServer,
    tmp_path: Path,
    demos: list[Demonstration],
    body: str,
    reason: str,
) -> None:
    server.script([{"content": fenced(only_on_first_height(body))}])
    with make_policy(server, tmp_path, demos) as policy:
        policy.fit()
        assert policy.source is not None and policy.attempts == 1
        report = run_test_split(policy, horizon=2, n=3)
        assert report.success == 0
        assert all(e.wasted == e.steps == 2 for e in report.episodes)
        assert sum(policy.step_errors.values()) == policy.wasted_steps == 6
        assert all(reason in r for r in policy.step_errors)
        first = demos[0].states[0]  # the sandbox still serves the states the code handles
        assert policy.act(first, np.random.default_rng(0)) == demos[0].actions[0]


def test_off_grid_replies_are_sent_back_then_the_policy_gives_up(
    server: FakeOpenAIServer, tmp_path: Path, demos: list[Demonstration]
) -> None:
    off = "def policy(s):\n    return (len(s), 0)\n"
    server.script([{"content": fenced(off)}, {"content": "no code"}])
    with make_policy(server, tmp_path, demos, max_attempts=2) as policy:
        policy.fit()
        assert policy.gave_up and policy.attempts == 2
        assert "returned (14, 0), off the 14x2 grid" in policy.errors[0]
        assert "no code defining" in policy.errors[1]
        assert policy.act(demos[0].states[0], np.random.default_rng(0)) is None
    assert "off the 14x2 grid" in server.requests[1]["messages"][-1]["content"]


def test_a_second_fit_with_the_same_config_makes_no_request(
    server: FakeOpenAIServer, tmp_path: Path, demos: list[Demonstration]
) -> None:
    broken = EXPERT.replace("return (r, 0)", "return (r, 0")
    server.script([{"content": fenced(broken)}, {"content": fenced(EXPERT)}])
    with make_policy(server, tmp_path, demos) as first:
        first.fit()
    assert len(server.requests) == 2
    client = make_client(server, tmp_path)
    with CaPPolicy(client, NIM, demos, limits=LIMITS) as again:
        again.fit()
        assert again.source == EXPERT and again.attempts == 2
    assert len(server.requests) == 2
    assert client.usage.requests == 0 and client.usage.cache_hits == 2


def test_llm_errors_propagate(
    server: FakeOpenAIServer, tmp_path: Path, demos: list[Demonstration]
) -> None:
    server.script([{"status": 500}])
    with make_policy(server, tmp_path, demos) as policy, pytest.raises(LLMResponseError):
        policy.fit()
    offline = CaPPolicy(make_client(server, tmp_path, offline=True), NIM, demos, limits=LIMITS)
    with offline, pytest.raises(OfflineCacheMissError):
        offline.fit()
    assert issubclass(OfflineCacheMissError, TwolipError)


def test_arguments_and_order_are_checked(
    server: FakeOpenAIServer, tmp_path: Path, demos: list[Demonstration]
) -> None:
    client = make_client(server, tmp_path)
    with pytest.raises(ValueError, match="at least one demonstration"):
        CaPPolicy(client, NIM, [])
    with pytest.raises(ValueError, match="max_attempts"):
        CaPPolicy(client, NIM, demos, max_attempts=0)
    with pytest.raises(ValueError, match="token code"):
        CaPPolicy(
            client,
            get_game("TwoPileNim"),
            [Demonstration(0, [np.full((2, 2), 5, np.int8)], [(0, 0)], False)],
        )
    with CaPPolicy(client, NIM, demos) as policy, pytest.raises(CaPError, match="fit"):
        policy.act(demos[0].states[0], np.random.default_rng(0))
    assert not server.requests
