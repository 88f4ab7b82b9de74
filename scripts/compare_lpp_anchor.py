"""Held-out successes against the LPP anchor, seed by seed, on the same demonstration subsets.

Reads the anchor table (``../shared/anchors/lpp_fewshot.md``: the original LPP code trained on
``choose_demonstrations(n, seed)`` for seeds 0-4, tested on canonical instances 10-19) and the
``results.sqlite`` of one or more sweeps, and prints, per task and number of demonstrations,
the successes summed over seeds 0-4 (of 50) and on how many of the 5 seeds each method matches
or beats LPP, for every method in the records (``lpp``, the reimplemented LPP baseline, also
draw by draw). Run:

    python scripts/compare_lpp_anchor.py NAME=results/fewshot/results.sqlite [NAME=...]
"""

from __future__ import annotations

import json
import sqlite3
import sys
from collections import defaultdict
from pathlib import Path
from typing import Any

from twolip.baselines.lpp import read_anchor
from twolip.errors import TwolipError
from twolip.experiments.method_names import canonical_method
from twolip.experiments.outputs import method_label

ANCHOR = Path(__file__).resolve().parents[1].parent / "shared" / "anchors" / "lpp_fewshot.md"
ORDER = ("dsl", "guided", "lpp")
"""Columns in this order; any other method in the records after them."""


def anchor() -> dict[tuple[str, int, int], int]:
    """(task, demonstrations, seed) -> LPP's held-out successes of 10."""
    try:
        draws = read_anchor(ANCHOR)
    except TwolipError as exc:
        raise SystemExit(str(exc)) from exc
    return {(d.task, d.num_demos, d.seed): d.successes for d in draws}


def records(path: str) -> dict[tuple[str, str, int, int], int]:
    """(task, method label, demonstrations, seed) -> held-out successes of the sweep's records.

    The method label is the tables' (``twolip.experiments.outputs.method_label``: the method
    with its budget and options), so ``guided[use_map=False]`` and ``[use_map=True]``
    are columns of their own. Two records of one label, task, count and seed with different
    successes (units that differ by scale, generated instances or horizon) are refused."""
    p = Path(path)
    if not p.is_file():
        raise SystemExit(
            f"compare_lpp_anchor: expected a sweep's results.sqlite, got {path!r}, which "
            f"{'is a folder' if p.is_dir() else 'does not exist'}; give NAME=PATH/results.sqlite"
        )
    out: dict[tuple[str, str, int, int], int] = {}
    units: dict[tuple[str, str, int, int], str] = {}
    try:
        con = sqlite3.connect(p.resolve().as_uri() + "?mode=ro", uri=True)
        try:
            rows = con.execute("SELECT record FROM results").fetchall()
        finally:
            con.close()
    except sqlite3.Error as exc:
        raise SystemExit(
            f"compare_lpp_anchor: cannot read the records of {path}: {exc}; expected the "
            "results.sqlite of a twolip sweep (curves, ablate, transfer)"
        ) from None
    for (text,) in rows:
        rec = json.loads(text)
        if isinstance(rec.get("method"), str):  # an alias reads as its method
            rec["method"] = canonical_method(rec["method"])
        if rec.get("status") == "ok" and "test_success" in rec:
            key = (rec["task"], method_label(rec), rec["num_demos"], rec["seed"])
            unit = _unit_text(rec)
            if key in out and out[key] != rec["test_success"]:
                raise SystemExit(
                    f"compare_lpp_anchor: {path} holds two records of {key[1]} on {key[0]} "
                    f"with {key[2]} demonstration(s), seed {key[3]}, with different held-out "
                    f"successes ({out[key]} and {rec['test_success']}): units {units[key]} and "
                    f"{unit}; expected one per label, task, count and seed; compare a store "
                    "of one sweep"
                )
            out[key] = rec["test_success"]
            units[key] = unit
    return out


def _unit_text(rec: dict[str, Any]) -> str:
    fields = ("generated", "gen_seed", "horizon", "scale")
    return json.dumps({k: rec[k] for k in fields if k in rec}, sort_keys=True)


def _base(label: str) -> str:
    """The method of a label, less its budget and options (``dsl:100[...]``)."""
    return label.partition("[")[0].partition(":")[0]


def main() -> None:
    sources = [arg.split("=", 1) for arg in sys.argv[1:]]
    if not sources or any(len(s) != 2 for s in sources):
        raise SystemExit(__doc__)
    lpp = anchor()
    runs = {name: records(path) for name, path in sources}
    cells = sorted({(t, n) for t, n, _ in lpp})
    found = {m for run in runs.values() for _, m, _, _ in run}
    methods = sorted(
        found, key=lambda m: (ORDER.index(_base(m)) if _base(m) in ORDER else len(ORDER), m)
    )
    head = ["task", "n", "LPP"] + [f"{m} ({name})" for name, _ in sources for m in methods]
    print("| " + " | ".join(head) + " |")
    print("|" + "---|" * len(head))
    totals: dict[str, list[int]] = defaultdict(lambda: [0, 0])
    for task, n in cells:
        seeds = range(5)
        row = [task, str(n), str(sum(lpp[(task, n, s)] for s in seeds))]
        for name, _ in sources:
            for m in methods:
                got = [runs[name].get((task, m, n, s)) for s in seeds]
                if any(g is None for g in got):
                    row.append("–")
                    continue
                wins = sum(g >= lpp[(task, n, s)] for s, g in zip(seeds, got, strict=True))  # type: ignore[operator]
                total = sum(g for g in got if g is not None)
                ok = total >= sum(lpp[(task, n, s)] for s in seeds) and wins >= 4
                totals[f"{m} ({name})"][0] += ok
                totals[f"{m} ({name})"][1] += 1
                row.append(f"{total} ({wins}/5){' ✓' if ok else ''}")
        print("| " + " | ".join(row) + " |")
    print()
    for key, (ok, n) in totals.items():
        print(f"{key}: matches LPP (total and >= 4 of 5 seeds) in {ok} of {n} cells")
    for name, _ in sources:
        for m in methods:
            pairs = [
                (lpp[k], runs[name][(k[0], m, k[1], k[2])])
                for k in sorted(lpp)
                if (k[0], m, k[1], k[2]) in runs[name]
            ]
            if pairs:
                same = sum(a == b for a, b in pairs)
                gap = sum(abs(a - b) for a, b in pairs) / len(pairs)
                print(
                    f"{m} ({name}), draw by draw: equal to LPP on {same} of {len(pairs)}, "
                    f"mean |difference| {gap:.2f} of 10"
                )


if __name__ == "__main__":
    main()
