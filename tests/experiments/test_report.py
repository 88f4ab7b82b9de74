"""The HTML run report: complete, self-contained, hostile feature text shown but never run."""

from __future__ import annotations

import base64
import hashlib
import html
import io
import re
from dataclasses import dataclass
from pathlib import Path

import markupsafe
import numpy as np
import pytest
from PIL import Image

from tests.browser import find_chromium, load_page, page_size
from tests.conftest import fit_library
from twolip.data import collect_demonstrations
from twolip.evaluation import EvaluationReport, evaluate
from twolip.experiments.html import format_value
from twolip.experiments.report import (
    LEGEND_CELL,
    MAX_STEPS,
    _animation_note,
    _panel,
    merge_settings,
    write_report,
)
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


def _esc(text: str) -> str:
    """Text as the report's templates escape it (Jinja2 autoescaping: MarkupSafe)."""
    return str(markupsafe.escape(text))


def _images(text: str) -> list[str]:
    """The animated episodes' images (the token legend's pictures are not episodes)."""
    return re.findall(r'<figure class="clip [a-z]+"><img src="([^"]*)"', text)


def test_report_shows_rule_features_and_history(run: Run) -> None:
    text = run.html
    assert _esc(str(run.policy)) in text
    assert 'id="map-rule"' in text
    for f in run.policy.library:
        assert f">{_esc(f.id)}<" in text
        assert _esc(f.origin) in text
    assert _esc(run.policy.library[0].source) in text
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
    assert _esc(PAYLOAD) in text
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


def _heavy_report(run: Run, path: Path, refusals: int) -> Path:
    """The fixture's run with as many refused proposals as a large guided library has."""
    stats = dict(run.policy.stats)
    stats["refused"] = [
        {
            "stage": "initial",
            "feature_id": f"p{k}",
            "name": f"at_cell_with_value('token_{k % 9}', cell_is_value('other'))",
            "kind": "constant" if k % 5 else "duplicate",
            "reason": f"constant: always False on the {k} examples",
        }
        for k in range(refusals)
    ]
    policy = LearnedPolicy(
        task=run.policy.task,
        library=run.policy.library,
        particles=run.policy.particles,
        weights=run.policy.weights,
        demonstrations=run.policy.demonstrations,
        seed=run.policy.seed,
        settings=run.policy.settings,
        stats=stats,
    )
    return write_report(
        path,
        title="TwoPileNim, many refusals",
        game=run.game,
        policy=policy,
        demonstrations=run.demos,
        evaluations=[run.evaluation],
        rounds=[_round(1, 0.2, 0.1, ["f_evil"]), _round(2, 0.1, 0.1, [])],
        verdicts=[Verdict(f.id, True, "fires") for f in policy.library],
        settings={"task": "TwoPileNim"},
        usage=None,
        results=[{"split": "test", "success": 10, "total": 10, "rate": 1.0}],
    )


def test_refusals_are_counted_by_reason_and_the_rest_folded(run: Run, tmp_path: Path) -> None:
    text = _heavy_report(run, tmp_path / "heavy.html", 3000).read_text(encoding="utf-8")
    library = _section(text, "library")
    assert "3000 proposals did not enter the library" in library
    assert "<tr><td>constant</td><td>2400</td></tr>" in library
    assert "<tr><td>duplicate</td><td>600</td></tr>" in library
    shown, folded = library.split("<summary>the other 2980</summary>")
    assert shown.count("<td>initial</td>") == 20
    assert folded.count("<td>initial</td>") == 2980
    assert '<details id="library-table">' in library  # the whole library, folded


@pytest.mark.skipif(
    find_chromium() is None,
    reason="chromium not found (apt-get install -y chromium); the browser check needs it",
)
def test_the_report_is_a_few_screens_and_never_scrolls_sideways(run: Run, tmp_path: Path) -> None:
    screens = 8
    for path in (run.path, _heavy_report(run, tmp_path / "heavy.html", 4000)):
        size = page_size(path, window=(1280, 800))
        assert size["height"] <= screens * 800, (path.name, size)
        assert size["width"] <= size["view_width"], (path.name, size)


def _section(text: str, anchor: str) -> str:
    start = text.index(f'<section id="{anchor}">')
    return text[start : text.index("</section>", start)]


def test_inline_style_and_script_match_the_csp_hashes(run: Run) -> None:
    text = run.html
    csp = html.unescape(
        re.search(r'http-equiv="Content-Security-Policy" content="([^"]*)"', text)[1]
    )  # type: ignore[index]
    style = re.search(r"<style>(.*?)</style>", text, re.S)[1]  # type: ignore[index]
    script = re.search(r"<script>(.*?)</script>", text, re.S)[1]  # type: ignore[index]
    for body, directive in ((style, "style-src"), (script, "script-src")):
        digest = base64.b64encode(hashlib.sha256(body.encode()).digest()).decode()
        assert f"{directive} 'sha256-{digest}'" in csp


def test_token_legend_shows_each_token_with_its_picture(run: Run) -> None:
    legend = re.search(r'<ul class="legend" id="legend">(.*?)</ul>', run.html, re.S)[1]  # type: ignore[index]
    items = re.findall(r'<li><img src="data:image/png;base64,([^"]*)" alt="([^"]*)"', legend)
    assert [name for _, name in items] == list(run.game.tokens)
    for data, name in items:
        picture = np.asarray(Image.open(io.BytesIO(base64.b64decode(data))).convert("RGB"))
        assert np.array_equal(picture, run.game.sprite(name, LEGEND_CELL))
        assert f"<code>{_esc(name)}</code>" in legend


def test_settings_are_one_table_each_setting_once(run: Run) -> None:
    settings = _section(run.html, "settings")
    assert "Learner settings" not in settings
    table = settings[: settings.index("<h3>Learning statistics</h3>")]
    names = re.findall(r"<tr><td>([^<]*)</td>", table)
    assert len(names) == len(set(names)), "no setting repeated"
    assert "num_particles" in names and "negatives" in names
    assert "nested.a" not in names and "a" in names  # nested settings merged in
    assert names.count("num_negatives") == 1
    rows = merge_settings({"k": 1, "d": {"k": 2, "j": None}}, {"k": 1})
    assert rows == [("k", 1), ("d.k", 2), ("j", None)]
    # a nested part's None for a setting given above: not applied there, one row says so
    assert merge_settings({"n": 40}, {"dataset": {"n": None}}) == [("n", "40 (not used here)")]


def test_learning_statistics_are_a_table_with_rounded_numbers(run: Run) -> None:
    stats = _section(run.html, "settings").split("<h3>Learning statistics</h3>")[1]
    names = re.findall(r"<tr><td>([^<]*)</td>", stats)
    assert set(run.policy.stats) <= set(names)
    assert "{&#34;" not in stats and '{"' not in stats, "no raw JSON"
    assert format_value(0.123456789) == "0.1235"
    assert format_value([0, 1, 2]) == "0, 1, 2"
    assert format_value(None) == "–"


def test_chart_axis_labels_fit_and_notes_read_right() -> None:
    for y_max in (0.0123456, 123456.0, 1.0):
        panel = _panel("R*", [(0, y_max), (1, y_max / 2)], 1)
        label = format_value(panel["y_max"])
        # right-aligned at left - 4 in a 10 px font (digits under 6.5 px wide): inside the box
        assert panel["left"] - 4 - 6.5 * len(label) >= 0
    assert "1 more is not animated" in _animation_note(11, 12, 11, 60)
    assert "2 more are not animated" in _animation_note(10, 12, 10, 60)
    assert _animation_note(1, 1, 12, 60).startswith("1 episode animated")
