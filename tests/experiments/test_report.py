"""The HTML run report: complete, self-contained, hostile feature text shown but never run."""

from __future__ import annotations

import base64
import html
import io
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from tests.browser import find_chromium, load_page
from tests.conftest import fit_library
from twolip.data import collect_demonstrations
from twolip.evaluation import EvaluationReport, evaluate
from twolip.experiments.report import MAX_STEPS, write_report
from twolip.features.filtering import Verdict
from twolip.features.library import Feature, FeatureLibrary
from twolip.games import Game, Rollout, get_game
from twolip.games.rollout import rollout_codes
from twolip.induction.loop import RoundRecord
from twolip.induction.oracle import oracle_library
from twolip.learner import PolicyLearner
from twolip.policy.dnf import DNF
from twolip.policy.learned import LearnedPolicy

HOSTILE = "</script><script>alert(1)</script>"
MARKER = "<img src=x onerror=\"document.body.dataset.pwned='yes'\">"
PAYLOAD = f"{HOSTILE}<script>document.body.dataset.pwned='yes'</script>{MARKER}"


@dataclass
class Run:
    game: Game
    policy: LearnedPolicy
    demos: list[tuple[int, Rollout]]
    evaluation: EvaluationReport
    path: Path
    html: str


def _with_hostile_feature(policy: LearnedPolicy) -> LearnedPolicy:
    """The learned policy plus an LLM-style feature whose every text field is an attack."""
    evil = Feature(
        id="f_evil",
        name=f"name {PAYLOAD}",
        kind="source",
        source=f"def feature(state, action):\n    return '{PAYLOAD}'\n",
        description=f"description {PAYLOAD}",
        origin=f"repair-1 {PAYLOAD}",
        log_prior=-12.5,
    )
    library = FeatureLibrary([*policy.library, evil])
    k = len(library) - 1
    # A low-weight particle reading the hostile feature, so it shows in the particle table too.
    particles = [*policy.particles, DNF((((k, True),),))]
    weights = np.append(policy.weights * 0.99, 0.01)
    return LearnedPolicy(
        task=policy.task,
        library=library,
        particles=particles,
        weights=weights,
        demonstrations=policy.demonstrations,
        seed=policy.seed,
        settings=policy.settings,
        stats=policy.stats,
    )


def _round(k: int, r_before: float, r_after: float, accepted: list[str]) -> RoundRecord:
    return RoundRecord(
        round=k,
        proposed=[*accepted, "f_bad"],
        accepted=accepted,
        rejected={"f_bad": f"constant {PAYLOAD}"},
        r_star_before=r_before,
        r_star_after=r_after,
        mixed_before=6 - k,
        mixed_after=5 - k,
        pairs_before=40 - 10 * k,
        pairs_after=30 - 10 * k,
        library_size=50 + k,
        seconds=1.5,
        note=f"note {PAYLOAD}",
    )


@pytest.fixture(scope="module")
def run(tmp_path_factory: pytest.TempPathFactory) -> Run:
    game = get_game("TwoPileNim")
    demos = collect_demonstrations(game, [0, 1])
    learned = fit_library(PolicyLearner(), game, demos, oracle_library(game, 200)).policy_
    assert learned is not None
    canonical = game.canonical_codes()
    test_ids = list(range(10, 20))
    evaluation = evaluate(
        game,
        learned.act,
        [canonical[i] for i in test_ids],
        test_ids,
        split=f"test (canonical 10-19) {PAYLOAD}",
        keep_rollouts=True,
    )
    policy = _with_hostile_feature(learned)
    demo_rollouts = [(i, rollout_codes(game, canonical[i], game.expert_codes)) for i in (0, 1)]
    path = tmp_path_factory.mktemp("report") / "run" / "report.html"
    write_report(
        path,
        title=f"TwoPileNim run {PAYLOAD}",
        game=game,
        policy=policy,
        demonstrations=demo_rollouts,
        evaluations=[evaluation],
        rounds=[_round(1, 0.2, 0.1, ["f_evil"]), _round(2, 0.1, 0.1, [])],
        verdicts=[Verdict(f.id, True, "fires") for f in policy.library]
        + [Verdict("f_gone", False, f"duplicates {PAYLOAD}")],
        settings={"task": "TwoPileNim", f"key {PAYLOAD}": PAYLOAD, "nested": {"a": [1, 2]}},
        usage={"model": f"m {PAYLOAD}", "prompt_tokens": 1234, "cost_usd": 0.0123},
        results=[
            {
                "split": evaluation.split,
                "success": evaluation.success,
                "total": evaluation.total,
                "rate": evaluation.rate,
            }
        ],
    )
    learned.close()
    return Run(game, policy, demo_rollouts, evaluation, path, path.read_text(encoding="utf-8"))


def _images(text: str) -> list[str]:
    return re.findall(r'<img src="([^"]*)"', text)


def test_report_shows_rule_features_and_history(run: Run) -> None:
    text = run.html
    assert html.escape(str(run.policy)) in text
    assert 'id="map-rule"' in text
    for f in run.policy.library:
        assert f">{html.escape(f.id)}<" in text
        assert html.escape(f.origin) in text
    assert html.escape(run.policy.library[0].source) in text
    assert "<svg" in text
    assert "R*" in text
    assert "mixed buckets" in text
    assert "1234" in text
    assert f"{run.evaluation.success}" in text


def test_hostile_text_is_escaped(run: Run) -> None:
    text = run.html
    assert HOSTILE not in text
    assert PAYLOAD not in text
    assert "<img src=x" not in text
    assert html.escape(PAYLOAD) in text
    # The report's own script is the only one.
    assert text.count("<script") == 1
    assert text.count("</script>") == 1


def test_report_is_self_contained_and_small(run: Run) -> None:
    text = run.html
    images = _images(text)
    assert len(images) == len(run.demos) + len(run.evaluation.rollouts)
    assert all(src.startswith("data:image/gif;base64,") for src in images)
    for attr in re.findall(r'(?:src|href)="([^"]*)"', text):
        assert attr.startswith(("data:", "#")), attr
    assert "http://" not in text.replace('xmlns="http://www.w3.org/2000/svg"', "")
    assert "https://" not in text
    assert run.path.stat().st_size < 5_000_000


def test_animations_are_capped(run: Run, tmp_path: Path) -> None:
    state = run.game.canonical_codes()[0]
    # Alternating clicks keep consecutive frames distinct, so Pillow cannot merge them.
    long = Rollout(states=[state] * 101, actions=[(0, 0), (1, 0)] * 50)
    path = write_report(
        tmp_path / "capped.html",
        title="capped",
        game=run.game,
        policy=run.policy,
        demonstrations=[(0, long), *run.demos],
        evaluations=[run.evaluation],
        rounds=[],
        verdicts=[],
        settings={},
        usage=None,
        results=[],
        max_animations=2,
    )
    text = path.read_text(encoding="utf-8")
    images = _images(text)
    assert len(images) == 2
    gif = Image.open(io.BytesIO(base64.b64decode(images[0].split(",", 1)[1])))
    assert getattr(gif, "n_frames", 1) == MAX_STEPS + 1
    assert f"first {MAX_STEPS} shown" in text
    assert "No repair rounds ran" in text
    assert "No LLM was used" in text


@pytest.mark.skipif(
    find_chromium() is None,
    reason="chromium not found (apt-get install -y chromium); the browser check needs it",
)
def test_report_loads_cleanly_in_chromium(run: Run) -> None:
    dom, console = load_page(run.path)
    assert console == []
    assert 'data-loaded="yes"' in dom
    assert "data-pwned" not in dom
    assert re.search(r'<pre id="js-errors" hidden="">\s*</pre>', dom)
    assert html.escape(str(run.policy), quote=False) in dom
    assert html.escape(HOSTILE, quote=False) in dom
