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

from twolip.baselines.lpp import read_anchor
from twolip.errors import TwolipError

ANCHOR = Path(__file__).resolve().parents[1].parent / "shared" / "anchors" / "lpp_fewshot.md"
ORDER = ("oracle-dsl", "twolip-guided", "lpp")
"""Columns in this order; any other method in the records after them."""


def anchor() -> dict[tuple[str, int, int], int]:
    """(task, demonstrations, seed) -> LPP's held-out successes of 10."""
    try:
        draws = read_anchor(ANCHOR)
    except TwolipError as exc:
        raise SystemExit(str(exc)) from exc
    return {(d.task, d.num_demos, d.seed): d.successes for d in draws}


def records(path: str) -> dict[tuple[str, str, int, int], int]:
    """(task, method, demonstrations, seed) -> held-out successes of the sweep's records."""
    con = sqlite3.connect(f"file:{path}?mode=ro", uri=True)
    out = {}
    for (text,) in con.execute("SELECT record FROM results"):
        rec = json.loads(text)
        if rec.get("status") == "ok" and "test_success" in rec:
            method = rec["method"].partition(":")[0]
            out[(rec["task"], method, rec["num_demos"], rec["seed"])] = rec["test_success"]
    return out


def main() -> None:
    sources = [arg.split("=", 1) for arg in sys.argv[1:]]
    if not sources or any(len(s) != 2 for s in sources):
        raise SystemExit(__doc__)
    lpp = anchor()
    runs = {name: records(path) for name, path in sources}
    cells = sorted({(t, n) for t, n, _ in lpp})
    found = {m for run in runs.values() for _, m, _, _ in run}
    methods = [m for m in ORDER if m in found] + sorted(found - set(ORDER))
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
