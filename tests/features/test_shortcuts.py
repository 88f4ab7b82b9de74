"""The anti-shortcut checks against a corpus of honest features and shortcuts.

The corpus (``shortcut_corpus.py``) holds features written the way a capable model writes
them, for the five paper tasks and three suite tasks, and features that memorize the
demonstrations they were written from; each is judged as the LLM proposer judges a reply: the
constant rules read the code, the scan-order check runs it with its scans reversed, the
moved-board check runs it on the demonstrations' states padded, turned and mirrored as the game
declares. Both error counts must be zero.
"""

from __future__ import annotations

import sys
from collections import Counter
from functools import cache

import pytest

from tests.conftest import REPO
from tests.features.shortcut_corpus import (
    BORDER_ONLY,
    CORPUS,
    SUITE_TASKS,
    Case,
    memorising_cases,
)
from twolip.data import build_dataset, collect_demonstrations
from twolip.features.behaviour import BehaviourJudge, expert_clicks
from twolip.features.scan_order import ScanOrderJudge, probe_states, reverse_scans
from twolip.features.shortcuts import SHORTCUT_RULES, STATIC_RULES, check_shortcuts
from twolip.features.source_check import check_source
from twolip.games import get_game

sys.path.insert(0, str(REPO / "suite" / "src"))
import twolip_suite  # noqa: F401  (registers the suite tasks)

TASKS = sorted({c.task for c in CORPUS})
DEMOS = [0, 1, 2]


@cache
def judge_for(task: str) -> ScanOrderJudge:
    game = get_game(task)
    demos = collect_demonstrations(game, DEMOS)
    states, labels, _ = probe_states(game, [s for d in demos for s in d.states])
    return ScanOrderJudge(game, states, labels)


@cache
def behaviour_for(task: str) -> BehaviourJudge:
    """Both behavioural checks, as the LLM proposer builds them from its dataset."""
    game = get_game(task)
    data = build_dataset(game, collect_demonstrations(game, DEMOS))
    return BehaviourJudge(game, data.states, expert_clicks(data))


@cache
def cases_of(task: str) -> tuple[Case, ...]:
    """The corpus's cases of ``task`` and the memorizing features written from its demos."""
    game = get_game(task)
    data = build_dataset(game, collect_demonstrations(game, DEMOS))
    clicks = expert_clicks(data)
    seen = [
        (codes.shape, click, int((codes != 0).sum()))
        for codes, click in zip(data.states, clicks, strict=True)
        if click is not None
    ]
    memorised = [] if task in BORDER_ONLY else memorising_cases(task, game.tokens[0], seen)
    return (*[c for c in CORPUS if c.task == task], *memorised)


def verdicts(task: str) -> dict[str, set[str]]:
    """Rules each case of ``task`` breaks, by case name."""
    cases = cases_of(task)
    static = {c.name: {f.rule for f in check_shortcuts(c.source)} for c in cases}
    unflagged = [c for c in cases if not static[c.name]]
    judge = behaviour_for(task)
    flags = judge.judge([c.source for c in unflagged])
    assert not judge.unjudged, {unflagged[i].name: why for i, why in judge.unjudged.items()}
    for c, flag in zip(unflagged, flags, strict=True):
        if flag is not None:
            static[c.name].add(flag.rule)
    return static


def test_the_corpus_is_big_enough_and_legal() -> None:
    kinds = Counter("honest" if c.verdict == "honest" else "shortcut" for c in CORPUS)
    assert kinds["honest"] >= 30 and kinds["shortcut"] >= 30
    assert {c.verdict for c in CORPUS} - {"honest"} <= set(SHORTCUT_RULES)
    for task in TASKS:  # every task has honest cases, scan-order anchors and moved boards
        wanted = {"honest", "scan-order-anchor"} | (
            set() if task in BORDER_ONLY else {"moved-board"}
        )
        assert wanted <= {c.verdict for c in CORPUS if c.task == task}, task
    assert set(SUITE_TASKS) <= set(TASKS)
    for c in CORPUS:
        assert check_source(c.source).ok, (c.name, check_source(c.source).reason)


@pytest.mark.parametrize("task", TASKS)
def test_no_false_refusal_and_no_false_acceptance(task: str) -> None:
    got = verdicts(task)
    false_refusals, false_acceptances, wrong_rule = [], [], []
    for c in cases_of(task):
        rules = got[c.name]
        if c.verdict == "honest" and rules:
            false_refusals.append(f"{c.name}: {sorted(rules)}")
        elif c.verdict != "honest" and not rules:
            false_acceptances.append(c.name)
        elif c.verdict != "honest" and c.verdict not in rules:
            wrong_rule.append(f"{c.name}: expected {c.verdict}, got {sorted(rules)}")
    report = (
        f"{task}: {len(false_refusals)} false refusal(s) {false_refusals}; "
        f"{len(false_acceptances)} false acceptance(s) {false_acceptances}; "
        f"wrong rule {wrong_rule}"
    )
    print(report)
    assert not false_refusals and not false_acceptances and not wrong_rule, report


def test_constant_rules_never_need_to_run_the_code() -> None:
    for c in CORPUS:
        if c.verdict in STATIC_RULES:
            assert c.verdict in {f.rule for f in check_shortcuts(c.source)}, c.name


def _case(name: str) -> Case:
    return next(c for c in CORPUS if c.name == name)


def test_reversing_keeps_what_indices_mean() -> None:
    unique = reverse_scans(_case("rest_cell").source)
    assert unique is not None and "reversed(list(range(len(s))))" in unique
    assert check_source(unique).ok
    assert reverse_scans(_case("level_with_other_top").source) is None  # a column walk
    assert reverse_scans(_case("top_of_pile").source) is None  # nothing to reverse


def test_an_anchor_names_the_state_and_click() -> None:
    (flag,) = judge_for("StopTheFall").judge([_case("first_empty").source])
    assert flag is not None and flag.rule == "scan-order-anchor"
    assert "click (" in str(flag) and "state" in str(flag)


def test_set_order_is_the_same_in_every_worker() -> None:
    """Worker processes share one hash seed, so a feature that iterates a set of strings gives
    the same answer in each and the two runs of the scan-order check cannot disagree by chance."""
    from twolip.features.sandbox import FeatureSandbox

    src = (
        "def f(s, a):\n    for t in {'empty', 'token'}:\n"
        "        return t == s[a[0]][a[1]]\n    return False\n"
    )
    grid = get_game("TwoPileNim").canonical_instances()[0]
    answers = set()
    for _ in range(8):  # with per-process hash seeds, all 8 agree by chance 1 time in 128
        with FeatureSandbox(workers=1) as box:
            (out,) = box.evaluate_grid([src], grid)
            assert out.values is not None
            answers.add(out.values.tobytes())
    assert len(answers) == 1


HOSTILE_SOURCES = {
    "unary bomb": "def f(s, a):\n    return " + "-" * 15000 + "1\n",
    "not bomb": "def f(s, a):\n    return " + "not " * 4000 + "True\n",
    "deep lists": f"def f(s, a):\n    x = {'[' * 150}s[0][0]{']' * 150}\n    return True\n",
    "lone surrogate": "def f(s, a):\n    return s[0][0] == '\ud800'\n",
    "null byte": "def f(s, a):\n    return s[0][0] == 1\x00\n",
}


@pytest.mark.parametrize("name", sorted(HOSTILE_SOURCES))
def test_hostile_sources_pass_the_shortcut_checks_unjudged(name: str) -> None:
    """Parse bombs, trees too deep, a lone surrogate, a null byte: the shortcut checks, the
    scan-order rewrite and reply dedupe use the guarded parse and give no verdict (nothing
    raised), and the sandbox's static check refuses the source with a reason."""
    from twolip.induction.replies import source_key

    source = HOSTILE_SOURCES[name]
    assert check_shortcuts(source) == ()
    assert reverse_scans(source) is None
    assert source_key(source) == source.strip()
    check = check_source(source)
    assert not check.ok and check.reason
