"""The per-task table of the default learner: every task of the paper and of the development
suite, 1, 2, 3, 5 and 10 demonstrations, seeds 0-4, success on the canonical test split and on
100 generated layouts (seed 2026), and the MAP rule's length; one command, resumable.

Writes ``studies/results/per_task.csv`` (one row per run) and ``studies/results/per_task.md``
(the table the docs show). Run: python studies/per_task.py [--jobs 2]
"""

from __future__ import annotations

import argparse
import subprocess
from collections import defaultdict
from pathlib import Path
from statistics import mean

from common import GROUPS, ROOT, read_rows
from evaluate_arms import jobs_of, run_jobs

DEMOS = [1, 2, 3, 5, 10]
SEEDS = [0, 1, 2, 3, 4]
OUT = Path(__file__).parent / "results" / "per_task.csv"


def table(rows: list[dict[str, str]], commit: str) -> str:
    cells: dict[tuple[str, int], dict[str, list[float]]] = defaultdict(lambda: defaultdict(list))
    for r in rows:
        key = (r["task"], int(r["n"]))
        if r["error"]:
            cells[key]["test"].append(0.0)
            cells[key]["gen"].append(0.0)
            continue
        cells[key]["test"].append(int(r["test_success"]) / int(r["test_total"]))
        cells[key]["gen"].append(int(r["gen_success"]) / int(r["gen_total"]))
        cells[key]["literals"].append(float(r["map_literals"]))
        cells[key]["seconds"].append(float(r["seconds"]))
    lines = [
        "# The default learner, task by task",
        "",
        f"Made by `python studies/per_task.py` at commit {commit}: the product's default settings, "
        "seeds 0-4 (the Figure-3 demonstration draws), success on the canonical test split "
        "(instances 10-19) / on 100 generated layouts (seed 2026), mean over seeds; the last "
        "column is the MAP rule's literals at 10 demonstrations (the most over the seeds).",
        "",
        "| group | task | "
        + " | ".join(f"{n} demo{'s' if n > 1 else ''}" for n in DEMOS)
        + " | literals at 10 |",
        "|---|---|" + "---|" * (len(DEMOS) + 1),
    ]
    for group, tasks in GROUPS.items():
        for task in tasks:
            parts = []
            for n in DEMOS:
                c = cells.get((task, n))
                parts.append(
                    f"{mean(c['test']):.2f} / {mean(c['gen']):.2f}" if c and c["test"] else "-"
                )
            ten = cells.get((task, 10))
            longest = f"{max(ten['literals']):.0f}" if ten and ten["literals"] else "-"
            lines.append(f"| {group} | {task} | " + " | ".join(parts) + f" | {longest} |")
    lines += ["", "| runs | test split | generated layouts |", "|---|---|---|"]
    for label, keep in (
        ("all", lambda task, n: True),
        *((f"{n} demo{'s' if n > 1 else ''}", lambda task, n, m=n: n == m) for n in DEMOS),
        *((f"{g}, all demos", lambda task, n, ts=ts: task in ts) for g, ts in GROUPS.items()),
    ):
        kept = [c for (task, n), c in cells.items() if keep(task, n)]
        test = [x for c in kept for x in c["test"]]
        gen = [x for c in kept for x in c["gen"]]
        if test:
            lines.append(f"| {label} ({len(test)}) | {mean(test):.3f} | {mean(gen):.3f} |")
    for n in DEMOS:
        seconds = [s for (t, m), c in cells.items() if m == n for s in c["seconds"]]
        if seconds:
            lines.append("")
            lines.append(
                f"Learning at {n} demonstration(s): {mean(seconds):.2f} s per run on average."
            )
    return "\n".join(lines) + "\n"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--jobs", type=int, default=2)
    args = ap.parse_args()
    tasks = [t for group in GROUPS.values() for t in group]
    run_jobs(jobs_of(tasks, {"default": {}}, DEMOS, SEEDS, 100, 2026), OUT, args.jobs)
    commit = subprocess.run(
        ["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True, text=True
    ).stdout.strip()
    OUT.with_suffix(".md").write_text(table(read_rows(OUT), commit or "unknown"))
    print(OUT.with_suffix(".md").read_text())


if __name__ == "__main__":
    main()
