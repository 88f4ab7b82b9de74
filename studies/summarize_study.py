"""Sum a few-shot study's CSV (studies/study_fewshot.py --out) per arm, task and demonstrations.

Prints one line per (method, arm): successes on the generated instances per (task, number of
demonstrations) cell, their total, the mean share of visited states where the policy admitted
no cell (abstain), and the mean number of literals of the MAP rule.
Run: python studies/summarize_study.py studies/results/fewshot/guided4.csv [...]
"""

from __future__ import annotations

import argparse
import csv
from collections import defaultdict


def summarize(path: str) -> None:
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    success: dict[tuple[str, str, str], int] = defaultdict(int)
    literals: dict[str, list[float]] = defaultdict(list)
    abstain: dict[str, list[float]] = defaultdict(list)
    arms: list[str] = []
    cells: list[str] = []
    for r in rows:
        arm = f"{r['method']}:{r['arm']}"
        cell = f"{r['task'][:5]}{r['n']}"
        arms += [arm] if arm not in arms else []
        cells += [cell] if cell not in cells else []
        success[(arm, cell, "")] += int(r["success"])
        literals[arm].append(float(r["map_literals"]))
        abstain[arm].append(float(r["abstain"]))
    print(f"== {path}")
    print("arm".ljust(30), " ".join(c.rjust(7) for c in cells), " total abstain literals")
    for arm in arms:
        vals = [success[(arm, c, "")] for c in cells]
        mean_abs = sum(abstain[arm]) / len(abstain[arm])
        mean_lit = sum(literals[arm]) / len(literals[arm])
        print(
            arm.ljust(30),
            " ".join(str(v).rjust(7) for v in vals),
            str(sum(vals)).rjust(6),
            f"{mean_abs:7.3f}",
            f"{mean_lit:8.1f}",
        )


if __name__ == "__main__":
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("csv", nargs="+", help="a study's CSV (studies/study_fewshot.py --out)")
    for p in ap.parse_args().csv:
        summarize(p)
