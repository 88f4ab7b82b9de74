"""The LLM methods of the sweeps (twolip-llm, cap, vlm) run as units against a loopback server.

Replies are scripted: this checks that the units wire the client, cache and usage through,
never what a model would achieve.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from tests.llm_server import FakeOpenAIServer
from twolip.experiments.units import Unit, run_unit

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


@pytest.mark.parametrize(
    ("method", "reply"),
    [("cap", NIM_POLICY), ("twolip-llm", FEATURES), ("vlm", '{"row": 0, "col": 0}')],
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
    if method != "vlm":
        assert rec["llm_usage"]["requests"] >= 1
