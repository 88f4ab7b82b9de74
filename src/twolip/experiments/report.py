"""The run report: one self-contained HTML file per ``twolip run``.

Everything is inline (CSS, one fixed script, images as base64 data URIs), so the file can be
archived or mailed alone and opens offline. The page is the Jinja2 template
``templates/report.html.j2`` with autoescaping on: feature sources and names come from LLMs
and are hostile text, and every value from the run is escaped; only the report's own CSS and
script (``templates/report.css``, ``report.js``) go in as they are. The script never reads
data into markup, and a Content-Security-Policy lets only that script (by hash) run and blocks
every network request. This module prepares plain data for the template (:mod:`twolip.experiments.html` renders
it, :mod:`twolip.experiments.clips` makes the animations).
"""

from __future__ import annotations

import base64
import io
import math
from collections import Counter
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from PIL import Image as PILImage

from twolip.evaluation import EvaluationReport
from twolip.experiments.clips import MAX_STEPS, clips
from twolip.experiments.html import cells, columns, format_value, is_rows, render_page
from twolip.features.filtering import Verdict
from twolip.games import Game, Rollout
from twolip.induction.loop import MAX_REFUSALS_SHOWN, RoundRecord
from twolip.policy.learned import LearnedPolicy

TOP_PARTICLES = 10
LEGEND_CELL = 24
"""Side in pixels of each token's picture in the legend."""


# --------------------------------------------------------------------------- sections
def _legend(game: Game) -> list[dict[str, Any]]:
    """Each token's name with its picture (PNG data URI), in the game's code order."""
    out = []
    for token in game.tokens:
        buf = io.BytesIO()
        PILImage.fromarray(np.ascontiguousarray(game.sprite(token, LEGEND_CELL))).save(buf, "PNG")
        src = "data:image/png;base64," + base64.b64encode(buf.getvalue()).decode("ascii")
        out.append({"name": token, "src": src, "size": LEGEND_CELL})
    return out


def _results(results: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    return {"columns": columns(results), "rows": cells(results)}


def _summary(
    game: Game, policy: LearnedPolicy, evaluations: Sequence[EvaluationReport]
) -> dict[str, Any]:
    """The facts of the run and one success bar per evaluated split."""
    facts = {
        "task": game.name,
        "demonstrations": ", ".join(str(i) for i in policy.demonstrations),
        "seed": policy.seed,
        "features": len(policy.library),
        "rule literals": policy.map_particle.num_literals,
        "learning seconds": policy.stats.get("learn_seconds", "–"),
    }
    left, width = 260, 360
    rows = [
        {
            "label": report.split,
            "y": 8 + 26 * k,
            "fill": width * report.rate,
            "text": f"{report.success}/{report.total} ({report.rate:.0%})",
        }
        for k, report in enumerate(evaluations)
    ]
    bars = {"rows": rows, "left": left, "width": width, "w": left + width + 110}
    bars["h"] = 16 + 26 * len(rows)
    return {"facts": facts, "bars": bars}


def _rule(policy: LearnedPolicy) -> dict[str, Any]:
    names = policy.feature_names()
    map_k = int(np.argmax(policy.weights))
    order = np.argsort(-policy.weights, kind="stable")[:TOP_PARTICLES]
    return {
        "map": policy.rule,
        "map_weight": float(policy.weights[map_k]),
        "particles": len(policy.particles),
        "features": [policy.library[i] for i in policy.map_particle.features],
        "top": [
            (rank, f"{policy.weights[k]:.3f}", policy.particles[k].to_str(names))
            for rank, k in enumerate(order, 1)
        ],
        "explain": policy.explain(top=TOP_PARTICLES),
    }


def _library(policy: LearnedPolicy, verdicts: Sequence[Verdict]) -> dict[str, Any]:
    map_used = set(policy.map_particle.features)
    uses = Counter(i for p in policy.particles for i in p.features)
    features = [
        {
            "id": f.id,
            "name": "" if f.name == f.source else f.name,
            "kind": f.kind,
            "origin": f.origin,
            "log_prior": f"{f.log_prior:.2f}",
            "role": "MAP" if i in map_used else (f"{uses[i]} particles" if uses[i] else ""),
            "description": f.description,
            "inline": f.kind == "dsl" and f.source == f.name,
            "source": f.source,
            "lines": len(f.source.splitlines()),
        }
        for i, f in enumerate(policy.library)
    ]
    return {
        "features": features,
        "origins": sorted(Counter(f.origin for f in policy.library).items()),
        "verdicts": len(verdicts),
        "rejected": [(v.feature_id, v.reason) for v in verdicts if not v.kept],
        "refused": _refused(policy.stats.get("refused") or []),
    }


def _refused(refused: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """Every proposal that did not enter the library (stats.refused): a count by kind, the
    first :data:`~twolip.induction.loop.MAX_REFUSALS_SHOWN` rows (stage, id, name, kind, reason) and the rest."""
    kinds = Counter(str(r.get("kind", "?")) for r in refused)
    rows = [
        tuple(str(r.get(k, "")) for k in ("stage", "feature_id", "name", "kind", "reason"))
        for r in refused
    ]
    return {
        "kinds": kinds.most_common(),
        "rows": rows,
        "first": rows[:MAX_REFUSALS_SHOWN],
        "rest": rows[MAX_REFUSALS_SHOWN:],
    }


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


def _panel(name: str, points: Sequence[tuple[int, float]], x_max: int) -> dict[str, Any]:
    """Coordinates of one small line chart; the left margin fits the longest axis label."""
    values = [v if math.isfinite(v) else 0.0 for _, v in points]
    y_max = max(values) if max(values) > 0 else 1.0
    left = 12 + 7 * len(format_value(y_max))  # ~7 px per 10 px digit, so the label is never cut
    w, h, right_pad, top, bottom = 200 + left, 150, 12, 22, 26
    right, base = w - right_pad, h - bottom

    def x(r: float) -> float:
        return left + (right - left) * (r / x_max if x_max else 0.5)

    def y(v: float) -> float:
        return base - (base - top) * (v / y_max)

    pts = [
        {"x": x(r), "y": y(v), "round": r, "value": raw}
        for (r, raw), v in zip(points, values, strict=True)
    ]
    return {
        "name": name,
        "w": w,
        "h": h,
        "left": left,
        "right": right,
        "top": top,
        "base": base,
        "x_max": x_max,
        "y_max": y_max,
        "points": pts,
        "line": " ".join(f"{p['x']:.1f},{p['y']:.1f}" for p in pts),
    }


def _collisions(policy: LearnedPolicy, rounds: Sequence[RoundRecord]) -> dict[str, Any]:
    stats = policy.stats
    final = [(k, stats[k]) for k in ("r_star", "mixed_buckets", "collision_pairs") if k in stats]
    if not rounds:
        return {"final": final, "rounds": [], "panels": [], "rejected": []}
    x_max = max(r.round for r in rounds)
    return {
        "final": final,
        "panels": [_panel(name, pts, x_max) for name, pts in _series(rounds).items()],
        "rounds": [
            (
                r.round,
                len(r.proposed),
                ", ".join(r.accepted),
                len(r.rejected),
                f"{r.r_star_before:.4f} → {r.r_star_after:.4f}",
                f"{r.mixed_before} → {r.mixed_after}",
                f"{r.pairs_before} → {r.pairs_after}",
                r.library_size,
                "" if r.seconds is None else f"{r.seconds:.1f}",
                r.note,
            )
            for r in rounds
        ],
        "rejected": [(r.round, fid, why) for r in rounds for fid, why in r.rejected.items()],
    }


def _episodes(
    evaluations: Sequence[EvaluationReport], shown: set[tuple[int, int]]
) -> list[dict[str, Any]]:
    return [
        {
            "name": report.split,
            "success": report.success,
            "total": report.total,
            "rows": [
                (
                    e.instance,
                    "yes" if e.success else "no",
                    e.steps,
                    e.error or "",
                    "yes" if (k, i) in shown else "",
                )
                for i, e in enumerate(report.episodes)
            ],
        }
        for k, report in enumerate(evaluations)
    ]


def merge_settings(*parts: Mapping[str, Any]) -> list[tuple[str, Any]]:
    """One row per setting over the run's, the learner's and the dataset's settings.

    Nested mappings (``dataset``, ``learning``) are merged in without a prefix; a setting given
    twice with one value appears once. Where a nested part records None for a setting set
    above (the dataset's ``num_negatives`` when every negative is used), it was not applied,
    and the row says so; any other disagreement keeps both rows, the nested one prefixed.
    A top-level setting wins over a nested one wherever either comes, and a nested value over a
    nested None (so the "not used here" note does not depend on the order of the keys); of two
    nested parts that disagree, the first keeps the name and the other is shown with its
    prefix. Rows keep the order in which their settings first appear.
    """
    leaves: list[tuple[str, Any, str]] = []  # (name, value, prefix) in order of appearance

    def walk(name: str, value: Any, prefix: str) -> None:
        if isinstance(value, Mapping):
            for k, v in value.items():
                walk(str(k), v, f"{prefix}{name}.")
        else:
            leaves.append((name, value, prefix))

    for part in parts:
        for key, value in part.items():
            walk(str(key), value, "")

    def rank(i: int) -> tuple[int, int]:
        _, value, prefix = leaves[i]
        return (0 if not prefix else 1 if value is not None else 2), i

    first_seen: dict[str, int] = {}
    for i, (name, _, _) in enumerate(leaves):
        first_seen.setdefault(name, i)
    merged: dict[str, Any] = {}
    position: dict[str, int] = {}
    noted: set[str] = set()
    for i in sorted(range(len(leaves)), key=rank):
        name, value, prefix = leaves[i]
        if name not in merged:
            merged[name] = value
            position[name] = first_seen[name]
        elif merged[name] == value:
            continue
        elif value is None and prefix:
            if name not in noted:
                noted.add(name)
                merged[name] = f"{format_value(merged[name])} (not used here)"
        else:
            merged[prefix + name] = value
            position[prefix + name] = i
    return sorted(merged.items(), key=lambda row: position[row[0]])


def _stats(stats: Mapping[str, Any]) -> list[tuple[str, Any]]:
    """Learning statistics as rows; the per-round records are the collision history's."""
    rows: list[tuple[str, Any]] = []
    for key, value in stats.items():
        if key == "rounds" and is_rows(value):
            rows.append((key, f"{len(value)} (see the collision history)"))
        elif key == "refused" and isinstance(value, list):
            rows.append((key, f"{len(value)} (see the feature library)"))
        else:
            rows.append((key, value))
    return rows


def _animation_note(animated: int, available: int, max_animations: int, max_steps: int) -> str:
    note = (
        f"{animated} episode{'s' if animated != 1 else ''} animated (at most {max_animations}; "
        f"clicks outlined in magenta, at most {max_steps} steps each)."
    )
    more = available - animated
    if more > 0:
        verb = "is" if more == 1 else "are"
        note += f" {more} more {verb} not animated; every held-out episode is listed below."
    return note


NAV = (
    ("summary", "summary"),
    ("episodes", "episodes"),
    ("rule", "rule's features"),
    ("library", "library"),
    ("collisions", "collisions"),
    ("settings", "settings"),
    ("usage", "LLM usage"),
)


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
    available = len(demonstrations) + sum(min(len(r.rollouts), r.total) for r in evaluations)
    note = _animation_note(len(demo_clips) + len(held), available, max_animations, max_steps)
    if evaluations and not any(r.rollouts for r in evaluations):
        note += " Held-out rollouts were not kept, so none is animated."
    subtitle = (
        f"{game.name}: policy learned from demonstrations {policy.demonstrations} "
        f"(seed {policy.seed}), {len(policy.library)} features, "
        f"{len(policy.particles)} particles"
    )
    return render_page(
        "report.html.j2",
        title=title,
        subtitle=subtitle,
        nav=NAV,
        results=_results(results),
        summary=_summary(game, policy, evaluations),
        animation_note=note,
        legend=_legend(game),
        demo_clips=demo_clips,
        held_clips=held,
        episodes=_episodes(evaluations, shown),
        rule=_rule(policy),
        library=_library(policy, verdicts),
        collisions=_collisions(policy, rounds),
        settings=merge_settings(settings, policy.settings),
        stats=_stats(policy.stats),
        usage=usage,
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
