"""The run report: one self-contained HTML file per ``twolip run``.

Everything is inline (CSS, one fixed script, images as base64 data URIs), so the file can be
archived or mailed alone and opens offline. Feature sources and names come from LLMs and are
hostile text: every string from the run goes through :func:`html.escape`, the script never
reads data into markup, and a Content-Security-Policy lets only the report's own script (by
hash) run and blocks every network request.
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from twolip.evaluation import EvaluationReport
from twolip.experiments.clips import MAX_STEPS, clips, gallery
from twolip.experiments.html import (
    CSP,
    CSS,
    SCRIPT,
    Markup,
    escape,
    format_value,
    kv_table,
    pre,
    section,
    table,
)
from twolip.features.filtering import Verdict
from twolip.games import Game, Rollout
from twolip.induction.loop import RoundRecord
from twolip.policy.learned import LearnedPolicy

TOP_PARTICLES = 10


# --------------------------------------------------------------------------- sections
def _results_section(results: Sequence[Mapping[str, Any]]) -> str:
    if not results:
        return '<p class="muted">No evaluation was run.</p>'
    columns: list[str] = []
    for row in results:
        columns.extend(k for k in row if k not in columns)
    return table(columns, ([row.get(c, "") for c in columns] for row in results), "results")


def _feature_meta(policy: LearnedPolicy, i: int) -> str:
    f = policy.library[i]
    return f"{f.kind}, origin {f.origin}, log prior {f.log_prior:.2f}"


def _source_block(policy: LearnedPolicy, i: int) -> str:
    f = policy.library[i]
    name = "" if f.name == f.source else f" {escape(f.name)}"
    parts = [f'<div class="feature"><h4><code>{escape(f.id)}</code>{name}</h4>']
    parts.append(f'<p class="muted">{escape(_feature_meta(policy, i))}</p>')
    if f.description:
        parts.append(f"<p>{escape(f.description)}</p>")
    parts.append(pre(f.source, "source"))
    parts.append("</div>")
    return "".join(parts)


def _rule_section(policy: LearnedPolicy) -> str:
    names = policy.feature_names()
    map_k = int(np.argmax(policy.weights))
    out = [
        "<p>MAP rule (the click is admissible when this holds; the policy acts by the "
        "posterior mixture of all particles):</p>",
        f'<pre id="map-rule" class="rule">{escape(str(policy))}</pre>',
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
        table(
            ["rank", "weight", "rule"],
            (
                (rank, f"{policy.weights[k]:.3f}", policy.particles[k].to_str(names))
                for rank, k in enumerate(order, 1)
            ),
            "particles",
        )
    )
    out.append("<details><summary>explain() output</summary>")
    out.append(pre(policy.explain(top=TOP_PARTICLES)))
    out.append("</details>")
    return "".join(out)


def _library_section(policy: LearnedPolicy, verdicts: Sequence[Verdict]) -> str:
    map_used = set(policy.map_particle.features)
    uses = Counter(i for p in policy.particles for i in p.features)
    origins = Counter(f.origin for f in policy.library)
    out = [
        f"<p>{len(policy.library)} features kept after filtering, by origin:</p>",
        table(["origin", "features"], sorted(origins.items()), "origins"),
        '<p><label>Filter features: <input id="feature-filter" type="search" '
        'placeholder="id, name, origin or source text"></label> '
        '<button type="button" id="toggle-sources">show all sources</button></p>',
    ]
    rows = []
    for i, f in enumerate(policy.library):
        if f.kind == "dsl" and f.source == f.name:
            source = Markup(f"<code>{escape(f.source)}</code>")
        else:
            source = Markup(
                f"<details class='src'><summary>{len(f.source.splitlines())} lines</summary>"
                f"{pre(f.source, 'source')}</details>"
            )
        role = "MAP" if i in map_used else (f"{uses[i]} particles" if uses[i] else "")
        name = "" if f.name == f.source else f.name
        rows.append(
            (f.id, name, f.kind, f.origin, f"{f.log_prior:.2f}", role, f.description, source)
        )
    out.append(
        table(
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
            out.append(table(["id", "reason"], ((v.feature_id, v.reason) for v in rejected)))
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
    out.append(f"<p>{len(refused)} proposals refused ({escape(summary)}).</p>")
    rows = (
        tuple(str(r.get(k, "")) for k in ("stage", "feature_id", "name", "kind", "reason"))
        for r in refused
    )
    out.append(table(["stage", "id", "name", "refused as", "reason"], rows, "refused"))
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
        f'<circle cx="{a:.1f}" cy="{b:.1f}" r="3"><title>round {r}: {escape(format_value(v))}</title></circle>'
        for (a, b), (r, v) in zip(coords, points, strict=True)
    )
    return (
        f'<svg class="chart" width="{w}" height="{h}" viewBox="0 0 {w} {h}" role="img" '
        f'xmlns="http://www.w3.org/2000/svg"><title>{escape(name)} per round</title>'
        f'<text x="{w / 2:.0f}" y="14" text-anchor="middle" font-size="12" '
        f'font-weight="bold">{escape(name)}</text>'
        f'<line x1="{left}" y1="{h - bottom}" x2="{w - right}" y2="{h - bottom}" stroke="#888"/>'
        f'<line x1="{left}" y1="{top}" x2="{left}" y2="{h - bottom}" stroke="#888"/>'
        f'<text x="{left - 4}" y="{top + 4}" text-anchor="end" font-size="10">'
        f"{escape(format_value(y_max))}</text>"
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
        out.append(table(["measure", "value"], final, "kv"))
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
        table(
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
        out.append(table(["round", "feature", "reason"], rejected))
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
            f"<details><summary>{escape(report.split)}: {report.success}/{report.total} "
            "episodes won</summary>"
        )
        out.append(table(["instance", "success", "steps", "error", "animated"], rows))
        out.append("</details>")
    return "".join(out)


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
    demo_clips, held, shown = clips(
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
        section("results", "Results", _results_section(results)),
        section(
            "episodes",
            "Demonstrations and held-out rollouts",
            f'<p class="muted">{escape(note)}</p><h3>Demonstrations</h3>'
            + gallery(demo_clips, "No demonstration is animated.")
            + "<h3>Held-out rollouts</h3>"
            + gallery(held, "No held-out rollout is animated.")
            + _episodes_section(evaluations, shown),
        ),
        section("rule", "Learned rule", _rule_section(policy)),
        section("library", "Feature library", _library_section(policy, verdicts)),
        section("collisions", "Collision history", _collision_section(policy, rounds)),
        section(
            "settings",
            "Settings",
            kv_table(settings)
            + "<h3>Learner settings</h3>"
            + kv_table(policy.settings)
            + "<h3>Learning statistics</h3>"
            + kv_table({k: v for k, v in policy.stats.items() if k != "refused"}, "measure"),
        ),
        section(
            "usage",
            "LLM usage",
            kv_table(usage, "measure")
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
        f'<meta http-equiv="Content-Security-Policy" content="{escape(CSP)}">'
        '<meta name="viewport" content="width=device-width, initial-scale=1">'
        f"<title>{escape(title)}</title><style>{CSS}</style><script>{SCRIPT}</script></head>"
        f"<body><h1>{escape(title)}</h1><p class='muted'>{escape(subtitle)}</p><nav>{nav}</nav>"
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
