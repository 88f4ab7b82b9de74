"""The run report: one self-contained HTML file per ``twolip run``.

Everything is inline (CSS, one fixed script, images as base64 data URIs), so the file can be
archived or mailed alone and opens offline. Feature sources and names come from LLMs and are
hostile text: every string from the run goes through :func:`html.escape`, the script never
reads data into markup, and a Content-Security-Policy lets only the report's own script (by
hash) run and blocks every network request.
"""

from __future__ import annotations

import base64
import hashlib
import html
import json
import math
import tempfile
from collections import Counter
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from twolip.evaluation import EvaluationReport
from twolip.features.filtering import Verdict
from twolip.games import Game, Rollout
from twolip.games.render import Image, render_codes, save_gif
from twolip.induction.loop import RoundRecord
from twolip.policy.learned import LearnedPolicy

MAX_STEPS = 60
"""Steps animated per episode; longer episodes show their first ``MAX_STEPS`` clicks."""
FPS = 4.0
MAX_IMAGE_SIDE = 320
"""Longest side of an animation in pixels; the cell size shrinks to fit (down to ``MIN_CELL``)."""
MIN_CELL = 8
MAX_CELL = 20
TOP_PARTICLES = 10
_HOLD_FRAMES = 3
"""Extra copies of the last frame, so the loop pauses on the outcome (Pillow merges them)."""


class Markup(str):
    """Text that is already safe HTML (built here from escaped parts); never wrap run data."""


def _e(value: object) -> str:
    return html.escape(str(value), quote=True)


def _cell(value: object) -> str:
    return value if isinstance(value, Markup) else _e(_fmt(value))


def _fmt(value: object) -> str:
    if isinstance(value, bool) or value is None:
        return str(value)
    if isinstance(value, float | np.floating):
        f = float(value)
        return f"{f:.4g}" if math.isfinite(f) else str(f)
    if isinstance(value, str | int | np.integer):
        return str(value)
    return json.dumps(value, default=str, ensure_ascii=False)


def _table(headers: Sequence[str], rows: Iterable[Sequence[object]], cls: str = "") -> Markup:
    attr = f' class="{_e(cls)}"' if cls else ""
    head = "".join(f"<th>{_e(h)}</th>" for h in headers)
    body = "".join("<tr>" + "".join(f"<td>{_cell(v)}</td>" for v in row) + "</tr>" for row in rows)
    return Markup(f"<table{attr}><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>")


def _kv_table(data: Mapping[str, Any], key: str = "setting") -> Markup:
    return _table([key, "value"], ((str(k), v) for k, v in data.items()), "kv")


def _pre(text: str, cls: str = "") -> Markup:
    attr = f' class="{_e(cls)}"' if cls else ""
    return Markup(f"<pre{attr}>{_e(text)}</pre>")


# --------------------------------------------------------------------------- animations
@dataclass
class _Clip:
    """One animated episode, ready to embed."""

    label: str
    caption: str
    gif: bytes
    outcome: str
    """``success``, ``failure`` or ``demo`` (the CSS class of its frame)."""


def _cell_size(shape: tuple[int, ...]) -> int:
    return max(MIN_CELL, min(MAX_CELL, MAX_IMAGE_SIDE // max(shape)))


def _frames(game: Game, rollout: Rollout, max_steps: int) -> list[Image]:
    """The first ``max_steps`` clicks as frames (click outlined), then the state they lead to."""
    n = min(len(rollout.states), max_steps + 1)
    cell = _cell_size(rollout.states[0].shape)
    frames = [
        render_codes(
            game.tokens,
            rollout.states[t],
            rollout.actions[t] if t < len(rollout.actions) else None,
            cell=cell,
        )
        for t in range(n)
    ]
    return frames + [frames[-1]] * _HOLD_FRAMES


def _gif(game: Game, rollout: Rollout, folder: Path, max_steps: int) -> bytes:
    path = save_gif(_frames(game, rollout, max_steps), folder / "clip.gif", fps=FPS)
    return path.read_bytes()


def _steps_caption(rollout: Rollout, max_steps: int) -> str:
    steps = rollout.num_steps
    shown = f" (first {max_steps} shown)" if steps > max_steps else ""
    return f"{steps} step{'s' if steps != 1 else ''}{shown}"


def _held_out_order(report: EvaluationReport) -> list[int]:
    """Episode indices to animate: failures first (the interesting ones), then successes."""
    n = min(len(report.episodes), len(report.rollouts))
    fails = [i for i in range(n) if not report.episodes[i].success]
    wins = [i for i in range(n) if report.episodes[i].success]
    return fails + wins


def _clips(
    game: Game,
    demonstrations: Sequence[tuple[int, Rollout]],
    evaluations: Sequence[EvaluationReport],
    budget: int,
    max_steps: int,
) -> tuple[list[_Clip], list[_Clip], set[tuple[int, int]]]:
    """Demonstrations first, then held-out episodes round-robin over the splits."""
    demo_clips: list[_Clip] = []
    held: list[_Clip] = []
    shown: set[tuple[int, int]] = set()
    with tempfile.TemporaryDirectory(prefix="twolip-report-") as tmp:
        folder = Path(tmp)
        for inst, ro in demonstrations:
            if len(demo_clips) >= budget:
                break
            if not ro.states:
                continue
            demo_clips.append(
                _Clip(
                    f"demonstration: instance {inst}",
                    _steps_caption(ro, max_steps),
                    _gif(game, ro, folder, max_steps),
                    "demo",
                )
            )
        queues = [(k, _held_out_order(r)) for k, r in enumerate(evaluations)]
        left = budget - len(demo_clips)
        while left > 0 and any(q for _, q in queues):
            for k, queue in queues:
                if not queue or left <= 0:
                    continue
                i = queue.pop(0)
                report, ro = evaluations[k], evaluations[k].rollouts[i]
                if not ro.states:
                    continue
                ep = report.episodes[i]
                outcome = "success" if ep.success else "failure"
                caption = f"{outcome}, {_steps_caption(ro, max_steps)}"
                if ep.error:
                    caption += f"; stopped: {ep.error}"
                held.append(
                    _Clip(
                        f"{report.split}: instance {ep.instance}",
                        caption,
                        _gif(game, ro, folder, max_steps),
                        outcome,
                    )
                )
                shown.add((k, i))
                left -= 1
    return demo_clips, held, shown


def _figure(clip: _Clip) -> str:
    data = base64.b64encode(clip.gif).decode("ascii")
    return (
        f'<figure class="clip {_e(clip.outcome)}">'
        f'<img src="data:image/gif;base64,{data}" alt="{_e(clip.label)}">'
        f"<figcaption><b>{_e(clip.label)}</b><br>{_e(clip.caption)}</figcaption></figure>"
    )


def _gallery(clips: Sequence[_Clip], empty: str) -> str:
    if not clips:
        return f'<p class="muted">{_e(empty)}</p>'
    return '<div class="gallery">' + "".join(_figure(c) for c in clips) + "</div>"


# --------------------------------------------------------------------------- sections
def _results_section(results: Sequence[Mapping[str, Any]]) -> str:
    if not results:
        return '<p class="muted">No evaluation was run.</p>'
    columns: list[str] = []
    for row in results:
        columns.extend(k for k in row if k not in columns)
    return _table(columns, ([row.get(c, "") for c in columns] for row in results), "results")


def _feature_meta(policy: LearnedPolicy, i: int) -> str:
    f = policy.library[i]
    return f"{f.kind}, origin {f.origin}, log prior {f.log_prior:.2f}"


def _source_block(policy: LearnedPolicy, i: int) -> str:
    f = policy.library[i]
    name = "" if f.name == f.source else f" {_e(f.name)}"
    parts = [f'<div class="feature"><h4><code>{_e(f.id)}</code>{name}</h4>']
    parts.append(f'<p class="muted">{_e(_feature_meta(policy, i))}</p>')
    if f.description:
        parts.append(f"<p>{_e(f.description)}</p>")
    parts.append(_pre(f.source, "source"))
    parts.append("</div>")
    return "".join(parts)


def _rule_section(policy: LearnedPolicy) -> str:
    names = policy.feature_names()
    map_k = int(np.argmax(policy.weights))
    out = [
        "<p>MAP rule (the click is admissible when this holds; the policy acts by the "
        "posterior mixture of all particles):</p>",
        f'<pre id="map-rule" class="rule">{_e(str(policy))}</pre>',
        f'<p class="muted">MAP weight {policy.weights[map_k]:.3f} of '
        f"{len(policy.particles)} particles.</p>",
        "<h3>Features in the MAP rule</h3>",
    ]
    used = policy.map_particle.features
    if used:
        out.extend(_source_block(policy, i) for i in used)
    else:
        out.append('<p class="muted">The MAP rule is constant and reads no feature.</p>')
    order = np.argsort(-policy.weights, kind="stable")[:TOP_PARTICLES]
    out.append(f"<h3>Top {len(order)} particles</h3>")
    out.append(
        _table(
            ["rank", "weight", "rule"],
            (
                (rank, f"{policy.weights[k]:.3f}", policy.particles[k].to_str(names))
                for rank, k in enumerate(order, 1)
            ),
            "particles",
        )
    )
    out.append("<details><summary>explain() output</summary>")
    out.append(_pre(policy.explain(top=TOP_PARTICLES)))
    out.append("</details>")
    return "".join(out)


def _library_section(policy: LearnedPolicy, verdicts: Sequence[Verdict]) -> str:
    map_used = set(policy.map_particle.features)
    uses = Counter(i for p in policy.particles for i in p.features)
    origins = Counter(f.origin for f in policy.library)
    out = [
        f"<p>{len(policy.library)} features kept after filtering, by origin:</p>",
        _table(["origin", "features"], sorted(origins.items()), "origins"),
        '<p><label>Filter features: <input id="feature-filter" type="search" '
        'placeholder="id, name, origin or source text"></label> '
        '<button type="button" id="toggle-sources">show all sources</button></p>',
    ]
    rows = []
    for i, f in enumerate(policy.library):
        if f.kind == "dsl" and f.source == f.name:
            source = Markup(f"<code>{_e(f.source)}</code>")
        else:
            source = Markup(
                f"<details class='src'><summary>{len(f.source.splitlines())} lines</summary>"
                f"{_pre(f.source, 'source')}</details>"
            )
        role = "MAP" if i in map_used else (f"{uses[i]} particles" if uses[i] else "")
        name = "" if f.name == f.source else f.name
        rows.append(
            (f.id, name, f.kind, f.origin, f"{f.log_prior:.2f}", role, f.description, source)
        )
    out.append(
        _table(
            ["id", "name", "kind", "origin", "log prior", "used by", "description", "source"],
            rows,
            "library",
        )
    )
    rejected = [v for v in verdicts if not v.kept]
    kept = len(verdicts) - len(rejected)
    out.append("<h3>Filtering verdicts</h3>")
    if not verdicts:
        out.append('<p class="muted">No verdicts were recorded.</p>')
    else:
        out.append(
            f"<p>{len(verdicts)} features offered: {kept} kept, {len(rejected)} rejected.</p>"
        )
        if rejected:
            out.append(f"<details><summary>the {len(rejected)} rejected features</summary>")
            out.append(_table(["id", "reason"], ((v.feature_id, v.reason) for v in rejected)))
            out.append("</details>")
    out.append(_refused_section(policy.stats.get("refused") or []))
    return "".join(out)


def _refused_section(refused: Sequence[Mapping[str, Any]]) -> str:
    """Every proposal that did not enter the library, with the stage and the reason."""
    out = ["<h3>Refused proposals</h3>"]
    if not refused:
        out.append('<p class="muted">No proposal was refused.</p>')
        return "".join(out)
    kinds = Counter(str(r.get("kind", "?")) for r in refused)
    summary = ", ".join(f"{n} {k}" for k, n in sorted(kinds.items()))
    out.append(f"<p>{len(refused)} proposals refused ({_e(summary)}).</p>")
    rows = (
        tuple(str(r.get(k, "")) for k in ("stage", "feature_id", "name", "kind", "reason"))
        for r in refused
    )
    out.append(_table(["stage", "id", "name", "refused as", "reason"], rows, "refused"))
    return "".join(out)


def _series(rounds: Sequence[RoundRecord]) -> dict[str, list[tuple[int, float]]]:
    """Per metric, (round, value) points: round 0 is the state before the first repair."""
    first = rounds[0]
    out = {
        "R*": [(0, first.r_star_before)],
        "mixed buckets": [(0, float(first.mixed_before))],
        "collision pairs": [(0, float(first.pairs_before))],
    }
    for r in rounds:
        out["R*"].append((r.round, r.r_star_after))
        out["mixed buckets"].append((r.round, float(r.mixed_after)))
        out["collision pairs"].append((r.round, float(r.pairs_after)))
    return out


def _svg_panel(name: str, points: Sequence[tuple[int, float]], x_max: int) -> str:
    w, h, left, right, top, bottom = 240, 150, 44, 10, 22, 26
    values = [v if math.isfinite(v) else 0.0 for _, v in points]
    y_max = max(values) if max(values) > 0 else 1.0

    def x(r: float) -> float:
        return left + (w - left - right) * (r / x_max if x_max else 0.5)

    def y(v: float) -> float:
        return h - bottom - (h - top - bottom) * (v / y_max)

    coords = [(x(r), y(v)) for (r, _), v in zip(points, values, strict=True)]
    line = " ".join(f"{a:.1f},{b:.1f}" for a, b in coords)
    dots = "".join(
        f'<circle cx="{a:.1f}" cy="{b:.1f}" r="3"><title>round {r}: {_e(_fmt(v))}</title></circle>'
        for (a, b), (r, v) in zip(coords, points, strict=True)
    )
    return (
        f'<svg class="chart" width="{w}" height="{h}" viewBox="0 0 {w} {h}" role="img" '
        f'xmlns="http://www.w3.org/2000/svg"><title>{_e(name)} per round</title>'
        f'<text x="{w / 2:.0f}" y="14" text-anchor="middle" font-size="12" '
        f'font-weight="bold">{_e(name)}</text>'
        f'<line x1="{left}" y1="{h - bottom}" x2="{w - right}" y2="{h - bottom}" stroke="#888"/>'
        f'<line x1="{left}" y1="{top}" x2="{left}" y2="{h - bottom}" stroke="#888"/>'
        f'<text x="{left - 4}" y="{top + 4}" text-anchor="end" font-size="10">'
        f"{_e(_fmt(y_max))}</text>"
        f'<text x="{left - 4}" y="{h - bottom + 4}" text-anchor="end" font-size="10">0</text>'
        f'<text x="{left}" y="{h - 8}" text-anchor="middle" font-size="10">0</text>'
        f'<text x="{w - right}" y="{h - 8}" text-anchor="middle" font-size="10">{x_max}</text>'
        f'<text x="{(left + w - right) / 2:.0f}" y="{h - 8}" text-anchor="middle" '
        f'font-size="10">round</text>'
        f'<polyline points="{line}" fill="none" stroke="#2a6fdb" stroke-width="2"/>'
        f'<g fill="#2a6fdb">{dots}</g></svg>'
    )


def _collision_section(policy: LearnedPolicy, rounds: Sequence[RoundRecord]) -> str:
    stats = policy.stats
    final = [(k, stats[k]) for k in ("r_star", "mixed_buckets", "collision_pairs") if k in stats]
    out = []
    if final:
        out.append("<p>Collisions of the final library on the learner's dataset:</p>")
        out.append(_table(["measure", "value"], final, "kv"))
    if not rounds:
        out.append('<p class="muted">No repair rounds ran.</p>')
        return "".join(out)
    x_max = max(r.round for r in rounds)
    out.append('<div class="charts">')
    out.extend(_svg_panel(name, pts, x_max) for name, pts in _series(rounds).items())
    out.append("</div>")
    rows = [
        (
            r.round,
            len(r.proposed),
            ", ".join(r.accepted),
            len(r.rejected),
            f"{r.r_star_before:.4f} → {r.r_star_after:.4f}",
            f"{r.mixed_before} → {r.mixed_after}",
            f"{r.pairs_before} → {r.pairs_after}",
            r.library_size,
            f"{r.seconds:.1f}",
            r.note,
        )
        for r in rounds
    ]
    out.append(
        _table(
            [
                "round",
                "proposed",
                "accepted",
                "rejected",
                "R*",
                "mixed buckets",
                "pairs",
                "library",
                "seconds",
                "note",
            ],
            rows,
            "rounds",
        )
    )
    rejected = [(r.round, fid, why) for r in rounds for fid, why in r.rejected.items()]
    if rejected:
        out.append(f"<details><summary>{len(rejected)} rejected proposals</summary>")
        out.append(_table(["round", "feature", "reason"], rejected))
        out.append("</details>")
    return "".join(out)


def _episodes_section(evaluations: Sequence[EvaluationReport], shown: set[tuple[int, int]]) -> str:
    out = []
    for k, report in enumerate(evaluations):
        rows = [
            (
                e.instance,
                "yes" if e.success else "no",
                e.steps,
                e.error or "",
                "yes" if (k, i) in shown else "",
            )
            for i, e in enumerate(report.episodes)
        ]
        out.append(
            f"<details><summary>{_e(report.split)}: {report.success}/{report.total} "
            "episodes won</summary>"
        )
        out.append(_table(["instance", "success", "steps", "error", "animated"], rows))
        out.append("</details>")
    return "".join(out)


# --------------------------------------------------------------------------- page
_CSS = """
body{font:14px/1.45 system-ui,sans-serif;margin:0 auto;max-width:1200px;padding:0 16px 40px;
color:#1d1d1d}
h1{margin:18px 0 4px}h2{border-bottom:2px solid #ddd;padding-bottom:3px;margin-top:30px}
nav a{margin-right:12px}
table{border-collapse:collapse;margin:8px 0}
th,td{border:1px solid #d4d4d4;padding:3px 7px;vertical-align:top;text-align:left}
th{background:#f1f1f1}
pre{background:#f7f7f7;border:1px solid #e2e2e2;padding:6px 8px;overflow-x:auto;
white-space:pre-wrap;margin:4px 0}
pre.rule{font-size:15px;background:#eef5ff;border-color:#b9d2f5}
code{font-size:12.5px}
.muted{color:#666}
.gallery{display:flex;flex-wrap:wrap;gap:12px}
.clip{margin:0;padding:6px;border:2px solid #ccc;border-radius:4px;max-width:340px}
.clip.success{border-color:#43a047}.clip.failure{border-color:#e53935}
.clip.demo{border-color:#1e88e5}
.clip img{display:block;image-rendering:pixelated}
figcaption{font-size:12px;margin-top:4px;overflow-wrap:anywhere}
.feature{border-left:3px solid #b9d2f5;padding-left:8px;margin:10px 0}
.feature h4{margin:0}
.charts{display:flex;flex-wrap:wrap;gap:10px}
table.library td{max-width:420px;overflow-wrap:anywhere}
table.library td:first-child{white-space:nowrap}
#js-errors{color:#b00020;background:#fff0f0;border-color:#f3b3b3}
"""

_SCRIPT = """
(function () {
  "use strict";
  var errors = [];
  function showErrors() {
    var box = document.getElementById("js-errors");
    if (box) { box.textContent = errors.join("\\n"); box.hidden = errors.length === 0; }
  }
  window.onerror = function (message, source, line, column) {
    errors.push(String(message) + " at " + String(source) + ":" + line + ":" + column);
    showErrors();
    return false;
  };
  window.addEventListener("unhandledrejection", function (event) {
    errors.push("unhandled rejection: " + String(event.reason));
    showErrors();
  });
  document.addEventListener("DOMContentLoaded", function () {
    var toggle = document.getElementById("toggle-sources");
    if (toggle) {
      toggle.addEventListener("click", function () {
        var open = toggle.textContent.indexOf("show") === 0;
        document.querySelectorAll("details.src").forEach(function (d) { d.open = open; });
        toggle.textContent = open ? "hide all sources" : "show all sources";
      });
    }
    var filter = document.getElementById("feature-filter");
    if (filter) {
      filter.addEventListener("input", function () {
        var needle = filter.value.toLowerCase();
        document.querySelectorAll("table.library tbody tr").forEach(function (row) {
          row.hidden = needle !== "" && row.textContent.toLowerCase().indexOf(needle) < 0;
        });
      });
    }
    showErrors();
    document.body.dataset.loaded = "yes";
  });
})();
"""


def _sha256(text: str) -> str:
    digest = hashlib.sha256(text.encode("utf-8")).digest()
    return "'sha256-" + base64.b64encode(digest).decode("ascii") + "'"


_CSP = (
    "default-src 'none'; img-src data:; "
    f"style-src {_sha256(_CSS)}; script-src {_sha256(_SCRIPT)}; "
    "base-uri 'none'; form-action 'none'"
)


def _section(anchor: str, heading: str, body: str) -> str:
    return f'<section id="{anchor}"><h2>{_e(heading)}</h2>{body}</section>'


def render_report(
    *,
    title: str,
    game: Game,
    policy: LearnedPolicy,
    demonstrations: Sequence[tuple[int, Rollout]],
    evaluations: Sequence[EvaluationReport],
    rounds: Sequence[RoundRecord],
    verdicts: Sequence[Verdict],
    settings: Mapping[str, Any],
    usage: Mapping[str, Any] | None,
    results: Sequence[Mapping[str, Any]],
    max_animations: int = 12,
    max_steps: int = MAX_STEPS,
) -> str:
    """The report as one HTML string (see :func:`write_report`)."""
    demo_clips, held, shown = _clips(
        game, demonstrations, evaluations, max(0, max_animations), max_steps
    )
    animated = len(demo_clips) + len(held)
    available = len(demonstrations) + sum(min(len(r.rollouts), r.total) for r in evaluations)
    note = (
        f"{animated} episodes animated (at most {max_animations}; clicks outlined in magenta, "
        f"at most {max_steps} steps each)."
    )
    if available > animated:
        note += f" {available - animated} more are not animated; every held-out episode is listed below."
    if evaluations and not any(r.rollouts for r in evaluations):
        note += " Held-out rollouts were not kept, so none is animated."
    sections = [
        _section("results", "Results", _results_section(results)),
        _section(
            "episodes",
            "Demonstrations and held-out rollouts",
            f'<p class="muted">{_e(note)}</p><h3>Demonstrations</h3>'
            + _gallery(demo_clips, "No demonstration is animated.")
            + "<h3>Held-out rollouts</h3>"
            + _gallery(held, "No held-out rollout is animated.")
            + _episodes_section(evaluations, shown),
        ),
        _section("rule", "Learned rule", _rule_section(policy)),
        _section("library", "Feature library", _library_section(policy, verdicts)),
        _section("collisions", "Collision history", _collision_section(policy, rounds)),
        _section(
            "settings",
            "Settings",
            _kv_table(settings)
            + "<h3>Learner settings</h3>"
            + _kv_table(policy.settings)
            + "<h3>Learning statistics</h3>"
            + _kv_table({k: v for k, v in policy.stats.items() if k != "refused"}, "measure"),
        ),
        _section(
            "usage",
            "LLM usage",
            _kv_table(usage, "measure")
            if usage
            else '<p class="muted">No LLM was used in this run.</p>',
        ),
    ]
    nav = "".join(
        f'<a href="#{a}">{t}</a>'
        for a, t in [
            ("results", "results"),
            ("episodes", "episodes"),
            ("rule", "rule"),
            ("library", "library"),
            ("collisions", "collisions"),
            ("settings", "settings"),
            ("usage", "LLM usage"),
        ]
    )
    subtitle = (
        f"{game.name}: policy learned from demonstrations {policy.demonstrations} "
        f"(seed {policy.seed}), {len(policy.library)} features, "
        f"{len(policy.particles)} particles"
    )
    return (
        "<!DOCTYPE html>\n"
        '<html lang="en"><head><meta charset="utf-8">'
        f'<meta http-equiv="Content-Security-Policy" content="{_e(_CSP)}">'
        '<meta name="viewport" content="width=device-width, initial-scale=1">'
        f"<title>{_e(title)}</title><style>{_CSS}</style><script>{_SCRIPT}</script></head>"
        f"<body><h1>{_e(title)}</h1><p class='muted'>{_e(subtitle)}</p><nav>{nav}</nav>"
        '<pre id="js-errors" hidden></pre>' + "".join(sections) + "</body></html>\n"
    )


def write_report(
    path: Path,
    *,
    title: str,
    game: Game,
    policy: LearnedPolicy,
    demonstrations: Sequence[tuple[int, Rollout]],
    evaluations: Sequence[EvaluationReport],
    rounds: Sequence[RoundRecord],
    verdicts: Sequence[Verdict],
    settings: Mapping[str, Any],
    usage: Mapping[str, Any] | None,
    results: Sequence[Mapping[str, Any]],
    max_animations: int = 12,
) -> Path:
    """Write the run report to ``path`` (parents created) and return it.

    ``demonstrations`` are ``(instance id, rollout)`` pairs; ``evaluations`` need
    ``keep_rollouts=True`` for their episodes to be animated. At most ``max_animations``
    episodes are animated, demonstrations first, then held-out failures before successes.
    """
    text = render_report(
        title=title,
        game=game,
        policy=policy,
        demonstrations=demonstrations,
        evaluations=evaluations,
        rounds=rounds,
        verdicts=verdicts,
        settings=settings,
        usage=usage,
        results=results,
        max_animations=max_animations,
    )
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(text, encoding="utf-8")
    return out
