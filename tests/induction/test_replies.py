"""Reading replies: JSON extraction, schema errors, template expansion, the constant rules."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from twolip.features.shortcuts import STATIC_RULES, ShortcutFlag, check_shortcuts
from twolip.features.source_check import check_source
from twolip.games import get_game
from twolip.induction.replies import read_reply
from twolip.induction.reply_json import FeatureSpec, ReplyError, extract_json, parse_reply
from twolip.induction.templates import expand_all, expand_template

SRC = "def f(s, a):\n    r, c = a\n    return s[r][c] == 'token'\n"
GOOD = {"features": [{"id": "f1", "name": "clicked_token", "source": SRC}]}
NIM = get_game("TwoPileNim").tokens  # ('empty', 'token')
STF = get_game("StopTheFall").tokens  # 6 tokens
CHASE = get_game("Chase").tokens  # 9 tokens


def spec(source: str, name: str = "t") -> FeatureSpec:
    return FeatureSpec("t1", name, source)


# ------------------------------------------------------------------------------ JSON
def test_bare_json() -> None:
    assert parse_reply(json.dumps(GOOD)) == [FeatureSpec("f1", "clicked_token", SRC)]


def test_fenced_json() -> None:
    text = "Here you go:\n```json\n" + json.dumps(GOOD, indent=2) + "\n```\nDone."
    assert [s.id for s in parse_reply(text)] == ["f1"]


def test_prose_around_json() -> None:
    text = "I propose these features. " + json.dumps(GOOD) + " They capture the pile rule."
    assert [s.id for s in parse_reply(text)] == ["f1"]


def test_an_object_with_features_wins_over_other_objects() -> None:
    text = 'Schema: {"id": "string"}. Answer: ' + json.dumps(GOOD)
    assert extract_json(text) == GOOD


def test_raw_newlines_inside_strings_are_tolerated() -> None:
    text = '{"features": [{"id": "f1", "name": "n", "source": "' + SRC + '"}]}'
    assert parse_reply(text)[0].source == SRC


def test_malformed_json_says_where() -> None:
    with pytest.raises(ReplyError, match=r"no valid JSON object \(JSON error at line 1, column"):
        parse_reply('{"features": [{"id": "f1", "name": "x", "source": }]}')
    with pytest.raises(ReplyError, match="empty"):
        parse_reply("   ")


@pytest.mark.parametrize(
    ("payload", "message"),
    [
        ([1, 2], "the JSON is a list, not an object"),
        ({"feats": []}, "no 'features' key"),
        ({"features": {"id": "f1"}}, "'features' is a dict, not a list"),
        ({"features": []}, "empty list"),
        ({"features": ["def f(s, a): return True"]}, r"features\[0\] is a str, not an object"),
        ({"features": [{"id": "f1", "name": "x"}]}, r"features\[0\]\.source must be a non-empty"),
        ({"features": [{"id": 3, "name": "x", "source": SRC}]}, r"features\[0\]\.id .* got a int"),
        (
            {"features": [{"id": "f1", "name": "x", "source": SRC, "description": 5}]},
            "description must be a string",
        ),
        (
            {"features": [{"id": "f1", "name": "x", "source": "def f(s, a): return ${COLOR}"}]},
            r"unknown placeholder\(s\) \$\{COLOR\}",
        ),
    ],
)
def test_wrong_schema_is_explained(payload: object, message: str) -> None:
    with pytest.raises(ReplyError, match=message):
        parse_reply(json.dumps(payload))


def test_every_schema_problem_is_listed() -> None:
    payload = {"features": [{"id": "f1"}, {"id": "f2", "name": "n", "source": SRC}, 7]}
    with pytest.raises(ReplyError) as info:
        parse_reply(json.dumps(payload))
    text = str(info.value)
    assert "3 problem(s)" in text
    assert "features[0].name" in text and "features[0].source" in text
    assert "features[2] is a int" in text


def test_a_syntax_error_in_a_source_is_kept_for_the_sandbox_to_reject() -> None:
    broken = "def f(s, a)\n    return True\n"
    reply = json.dumps({"features": [{"id": "f1", "name": "broken", "source": broken}]})
    read = read_reply(reply, NIM, origin="initial", id_prefix="f")
    (feature,) = read.features
    assert feature.source == broken
    assert feature.log_prior == float("-inf")
    check = check_source(feature.source)
    assert not check.ok and "SyntaxError" in str(check.reason)


def test_hostile_code_stays_a_string_and_never_runs(tmp_path: Path) -> None:
    marker = tmp_path / "pwned"
    hostile = (
        "def f(s, a):\n"
        f"    __import__('os').system('touch {marker}')\n"
        f"    open('{marker}', 'w').write('x')\n"
        "    return True\n"
    )
    module_level = f"import os\nos.system('touch {marker}')\n"
    reply = json.dumps(
        {
            "features": [
                {"id": "f1", "name": "evil", "source": hostile},
                {"id": "f2", "name": "evil2", "source": module_level},
            ]
        }
    )
    read = read_reply(reply, NIM, origin="initial", id_prefix="f")
    assert [f.source for f in read.features] == [hostile, module_level]
    assert check_shortcuts(hostile) == ()
    assert not marker.exists()
    for f in read.features:
        assert not check_source(f.source).ok  # the sandbox refuses both before running them
    assert not marker.exists()


# ------------------------------------------------------------------------------ expansion
def test_a_source_without_placeholders_is_one_feature() -> None:
    (e,), note = expand_template(spec(SRC, "plain"), NIM)
    assert (e.name, e.source, e.bindings, note) == ("plain", SRC, (), None)


def test_token_expansion_uses_quoted_literals_and_names_each_expansion() -> None:
    src = "def f(s, a):\n    return s[a[0]][a[1]] == ${TOKEN}\n"
    out, note = expand_template(spec(src, "clicked"), NIM)
    assert note is None
    assert [e.name for e in out] == ["clicked[token=empty]", "clicked[token=token]"]
    assert out[0].source == "def f(s, a):\n    return s[a[0]][a[1]] == 'empty'\n"
    assert out[1].bindings == (("token", "token"),)


def test_token_pairs_never_repeat_a_token() -> None:
    src = "def f(s, a):\n    return ${TOKEN_A} != ${TOKEN_B}\n"
    out, _ = expand_template(spec(src, "pair"), STF)
    assert len(out) == 6 * 5
    assert out[0].name == "pair[token_a=empty,token_b=falling_token]"
    assert all(dict(e.bindings)["token_a"] != dict(e.bindings)["token_b"] for e in out)


def test_direction_and_k_expansions() -> None:
    out, _ = expand_template(spec("def f(s, a):\n    dr, dc = ${DIR}\n    return dr == 0\n"), NIM)
    assert len(out) == 8
    assert out[0].name == "t[dir=up]" and "dr, dc = (-1, 0)" in out[0].source
    assert out[7].name == "t[dir=down-right]" and "(1, 1)" in out[7].source
    out, _ = expand_template(spec("def f(s, a):\n    return a[0] < ${K}\n"), NIM)
    assert [e.name for e in out] == [f"t[k={k}]" for k in range(1, 6)]


def test_quoted_and_bare_placeholders_are_normalized() -> None:
    out, _ = expand_template(
        spec("def f(s, a):\n    return s[0][0] == '${TOKEN}' or $K > 2\n"), NIM
    )
    assert out[0].source == "def f(s, a):\n    return s[0][0] == 'empty' or 1 > 2\n"
    assert len(out) == 2 * 5


def test_the_per_template_cap_samples_deterministically() -> None:
    src = "def f(s, a):\n    dr, dc = ${DIR}\n    return s[0][0] == ${TOKEN} and ${K} > 0\n"
    out, note = expand_template(spec(src), CHASE, cap=64, rng=np.random.default_rng(3))
    assert len(out) == 64
    assert note is not None and "360 combinations" in note and "64 sampled" in note
    again, _ = expand_template(spec(src), CHASE, cap=64, rng=np.random.default_rng(3))
    assert [e.name for e in out] == [e.name for e in again]
    first, _ = expand_template(spec(src), CHASE, cap=10)
    assert first[0].name == "t[token=empty,dir=up,k=1]" and len(first) == 10


def test_the_reply_cap_is_shared_round_robin() -> None:
    big = spec("def f(s, a):\n    return ${TOKEN_A} == ${TOKEN_B}\n", "big")  # 72 in Chase
    small = spec("def f(s, a):\n    return ${K} > 0\n", "small")  # 5
    out, notes = expand_all([big, small], CHASE, per_template=100, total=20)
    assert len(out) == 20
    assert sum(e.spec.name == "small" for e in out) == 5
    assert any("more than the cap of 20" in n for n in notes)


# ------------------------------------------------------------------------------ shortcuts
SHORTCUT_CASES = {
    "coordinate-constant": (
        [
            "def f(s, a):\n    r, c = a\n    return r == 3\n",
            "def f(s, a):\n    return a[1] >= 2\n",
            "def f(s, a):\n    r, c = int(a[0]), int(a[1])\n    return (r, c) == (3, 4)\n",
            "def f(s, a):\n    r = a[0]\n    return r in range(2, 6)\n",
            "def f(s, a):\n    for i in range(len(s)):\n        for j in range(len(s[0])):\n"
            "            if i == 3 and s[i][j] == 'token':\n                return True\n"
            "    return False\n",
            "def f(s, a):\n    r, c = a\n    return abs(r - c) == 3\n",  # a diagonal of the board
            "def f(s, a):\n    return a[0] * len(s[0]) + a[1] in (7, 9)\n",
            "def f(s, a):\n    r, c = a\n    return min(r, len(s) - 1 - r) == 2\n",
        ],
        [
            "def f(s, a):\n    r, c = a\n    return r == 0 or r + 1 == len(s)\n",
            "def f(s, a):\n    r, c = a\n    return any(abs(r - i) == 3 for i in range(len(s)) "
            "if s[i][c] == 'token')\n",
            "def f(s, a):\n    r, c = a\n    return (r + c) % 2 == 0\n",
            "def f(s, a):\n    for k in range(1, 4):\n        if k > 2:\n            return True\n"
            "    return False\n",
        ],
    ),
    "literal-cell-index": (
        [
            "def f(s, a):\n    return s[3][4] == 'agent'\n",
            "def f(s, a):\n    r, c = a\n    return s[r][2] == 'agent'\n",
            "def f(s, a):\n    return 'token' in s[2:5]\n",
        ],
        [
            "def f(s, a):\n    r, c = a\n    return s[0][c] == 'empty' and s[-1][c] != 'empty'\n",
            "def f(s, a):\n    r, c = a\n    return r + 1 < len(s) and s[r + 1][c] == 'token'\n",
        ],
    ),
    "board-size-constant": (
        [
            "def f(s, a):\n    h, w = s.shape\n    return h == 14\n",
            "def f(s, a):\n    return len(s[0]) > 5\n",
            "def f(s, a):\n    return {(14, 2): (5, 1)}.get(s.shape) == tuple(a)\n",
            "def f(s, a):\n    h, w = s.shape\n    return (h, w) in [(14, 2), (12, 2)]\n",
            "def f(s, a):\n    return len(s) * len(s[0]) == 28.0\n",
        ],
        [
            "def f(s, a):\n    h = len(s)\n    return h > 1 and a[0] == h - 1\n",
        ],
    ),
    "count-threshold": (
        [
            "def f(s, a):\n    n = sum(1 for row in s for v in row if v == 'token')\n"
            "    return n == 7\n",
            "def f(s, a):\n    return str(int((s == 'token').sum())) == '7'\n",
            "def f(s, a):\n    return float((s == 'token').sum()) in (7.0, 9.0)\n",
            "def f(s, a):\n    return (s == 'empty').sum() > 40\n",
        ],
        [
            "def f(s, a):\n    n = sum(1 for row in s for v in row if v == 'token')\n"
            "    return n >= 2 and n % 2 == 0\n",
            "def f(s, a):\n    for i in range(len(s)):\n        for j in range(len(s[0])):\n"
            "            if s[i][j] == 'falling_token':\n                drop = 0\n"
            "                while i + drop + 1 < len(s) and s[i + drop + 1][j] == 'empty':\n"
            "                    drop += 1\n                return drop >= 3 and a[1] == j\n"
            "    return False\n",
            "def f(s, a):\n    r, c = a\n    return sum(1 for i, j in neighbors4(r, c, s)"
            " if s[i][j] == 'token') >= 3\n",
        ],
    ),
    "memorized-board": (
        [
            "def f(s, a):\n    return list(s[0]) == ['empty', 'token']\n",
            "def f(s, a):\n    top = tuple(s[-1])\n    return top in [('token', 'token'), ('empty', 'token')]\n",
        ],
        [
            "def f(s, a):\n    r, c = a\n    return s[r][c] in ('empty', 'token')\n",
        ],
    ),
}


def test_every_constant_rule_has_cases() -> None:
    assert set(SHORTCUT_CASES) == set(STATIC_RULES)  # scan order: tests/features/test_shortcuts.py


@pytest.mark.parametrize(
    ("rule", "source"),
    [(rule, src) for rule, (bad, _) in SHORTCUT_CASES.items() for src in bad],
)
def test_shortcut_rule_fires(rule: str, source: str) -> None:
    assert check_source(source).ok  # legal features, refused only as shortcuts
    assert rule in {f.rule for f in check_shortcuts(source)}


@pytest.mark.parametrize(
    ("rule", "source"),
    [(rule, src) for rule, (_, good) in SHORTCUT_CASES.items() for src in good],
)
def test_shortcut_rule_stays_quiet(rule: str, source: str) -> None:
    assert check_source(source).ok
    assert check_shortcuts(source) == ()


def test_a_flag_names_rule_line_and_code() -> None:
    (flag,) = check_shortcuts("def f(s, a):\n    r, c = a\n    return r == 3\n")
    assert str(flag) == "coordinate-constant at line 3: `r == 3`"


def _reply(*sources: str) -> str:
    return json.dumps(
        {"features": [{"id": f"t{i}", "name": f"n{i}", "source": s} for i, s in enumerate(sources)]}
    )


def test_shortcuts_are_rejected_by_default_and_the_verdict_is_kept() -> None:
    bad = "def f(s, a):\n    return a[0] == ${K}\n"  # fine for K=1, a coordinate for K>=2
    read = read_reply(_reply(bad), NIM, origin="initial", id_prefix="f")
    statuses = [p.status for p in read.proposals]
    assert statuses == ["kept"] + ["rejected-shortcut"] * 4
    assert [f.name for f in read.features] == ["n0[k=1]"]
    assert "coordinate-constant" in read.proposals[1].reason
    assert any("anti-shortcut" in n for n in read.notes)


def test_shortcuts_can_be_only_flagged() -> None:
    bad = "def f(s, a):\n    return a[0] == 3\n"
    read = read_reply(_reply(bad), NIM, origin="initial", id_prefix="f", reject_shortcuts=False)
    (p,) = read.proposals
    assert p.status == "flagged" and p.usable
    assert "[shortcut flags: coordinate-constant" in read.features[0].description


def test_ids_are_fresh_and_duplicates_dropped() -> None:
    twin = SRC.replace("def f", "def g").replace("\n    r, c = a", "\n    # same\n    r, c = a")
    read = read_reply(
        _reply(SRC, twin, "def f(s, a):\n    return False\n"),
        NIM,
        origin="repair-2",
        id_prefix="r2f",
        taken_ids=["r2f1"],
        existing_sources=["def h(s, a):\n    return False\n"],
    )
    assert [p.status for p in read.proposals] == ["kept", "duplicate", "duplicate"]
    (feature,) = read.features
    assert (feature.id, feature.origin, feature.kind) == ("r2f2", "repair-2", "source")
    assert feature.log_prior < 0


def test_a_judge_adds_behavioural_evidence_to_the_constant_rules() -> None:
    """read_reply asks the judge only about sources the constant rules let through."""
    asked: list[list[str]] = []

    def judge(sources: list[str]) -> list[ShortcutFlag | None]:
        asked.append(list(sources))
        return [ShortcutFlag("scan-order-anchor", 0, "reversed scan disagrees")] * len(sources)

    read = read_reply(
        _reply(SRC, "def f(s, a):\n    return a[0] == 3\n"),
        NIM,
        origin="initial",
        id_prefix="f",
        judge=judge,  # type: ignore[arg-type]
    )
    assert asked == [[SRC]]
    assert [p.status for p in read.proposals] == ["rejected-shortcut"] * 2
    assert "scan-order-anchor" in read.proposals[0].reason
