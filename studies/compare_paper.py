"""The default learner against the one before it on the paper's five tasks, draw by draw: the
canonical test split's success of ``studies/results/per_task.csv`` (today's defaults, seeds
0-4), or with ``--now`` of another Figure-3 sweep's records (all ten seeds), beside the
``guided`` records of the Figure-3 sweep in ``results/offline`` (the defaults they were
made with), on the same demonstration draws.

Run: python studies/compare_paper.py [--now RESULTS.sqlite] [--out studies/results/X.md]
"""

from __future__ import annotations

import argparse
from collections import defaultdict
from pathlib import Path
from statistics import mean

from common import GROUPS, ROOT, emit, read_rows
from twolip.experiments.store import ResultStore

PER_TASK = Path(__file__).parent / "results" / "per_task.csv"
FIGURE3 = ROOT / "results" / "offline" / "results.sqlite"


def guided_success(path: Path) -> dict[tuple[str, int], dict[int, float]]:
    """Test-split success of a sweep's guided records, by (task, demonstrations) and seed."""
    out: dict[tuple[str, int], dict[int, float]] = defaultdict(dict)
    for record in ResultStore(path).records():
        if record.get("method") == "guided" and record.get("status") == "ok":
            key = (record["task"], int(record["num_demos"]))
            out[key][int(record["seed"])] = record["test_success"] / record["test_total"]
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path)
    ap.add_argument("--now", type=Path, help="a Figure-3 sweep's results.sqlite to compare")
    args = ap.parse_args()
    now: dict[tuple[str, int], dict[int, float]] = defaultdict(dict)
    if args.now is not None:
        now = guided_success(args.now)
    else:
        for r in read_rows(PER_TASK):
            if r["task"] in GROUPS["paper"] and not r["error"]:
                now[(r["task"], int(r["n"]))][int(r["seed"])] = int(r["test_success"]) / int(
                    r["test_total"]
                )
    before = guided_success(FIGURE3)
    lines = [
        "# The paper's tasks: today's defaults against the Figure-3 records",
        "",
        "Canonical test split (instances 10-19), mean over the demonstration draws both ran "
        f"(seeds); now: {args.now or PER_TASK.relative_to(ROOT)}; before: `results/offline`, "
        "the records the Figure-3 sweep made with the defaults before this learner's.",
        "",
        "| task | demonstrations | seeds | before | now |",
        "|---|---|---|---|---|",
    ]
    for (task, n), seeds in sorted(now.items()):
        shared = sorted(set(seeds) & set(before.get((task, n), {})))
        if not shared:
            continue
        old = mean(before[(task, n)][s] for s in shared)
        new = mean(seeds[s] for s in shared)
        lines.append(f"| {task} | {n} | {','.join(map(str, shared))} | {old:.2f} | {new:.2f} |")
    text = "\n".join(lines) + "\n"
    emit(text, args.out)


if __name__ == "__main__":
    main()
