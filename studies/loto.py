"""Choose a default by leave-one-task-out: for each task, the arm that does best on the other
tasks, scored on the task left out; and whether choosing per number of demonstrations does
better on the tasks left out than one choice for every number.

Reads the rows of ``studies/evaluate_arms.py`` (generated layouts only) and writes a markdown
report: each arm's success per task, the arm each left-out task would have been given and its
score there, and the arm chosen on all tasks.
Run: python studies/loto.py studies/results/A.csv [B.csv ...] --out studies/results/loto.md
"""

from __future__ import annotations

import argparse
from collections import defaultdict
from pathlib import Path
from statistics import mean

from common import emit, read_rows

Score = dict[tuple[str, str, int], float]


def scores(rows: list[dict[str, str]]) -> Score:
    """(arm, task, n) -> mean success rate on generated layouts over seeds (failed runs: 0)."""
    runs: dict[tuple[str, str, int], list[float]] = defaultdict(list)
    for r in rows:
        total = int(r["gen_total"] or 0)
        rate = int(r["gen_success"]) / total if total and not r["error"] else 0.0
        runs[(r["arm"], r["task"], int(r["n"]))].append(rate)
    return {k: mean(v) for k, v in runs.items()}


def arm_means(rows: list[dict[str, str]], column: str) -> dict[str, float]:
    """Each arm's mean of a numeric column over its runs that recorded it without an error."""
    values: dict[str, list[float]] = defaultdict(list)
    for r in rows:
        if r.get(column) and not r["error"]:
            values[r["arm"]].append(float(r[column]))
    return {arm: mean(v) for arm, v in values.items()}


def choose(score: Score, arms: list[str], tasks: list[str], counts: list[int]) -> str:
    """The arm with the best mean over ``tasks`` and ``counts`` (ties: the first listed)."""
    return max(arms, key=lambda a: mean(score.get((a, t, n), 0.0) for t in tasks for n in counts))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("csv", type=Path, nargs="+")
    ap.add_argument("--out", type=Path)
    args = ap.parse_args()
    rows = [r for path in args.csv for r in read_rows(path)]
    score = scores(rows)
    arms = list(dict.fromkeys(r["arm"] for r in rows))
    tasks = list(dict.fromkeys(r["task"] for r in rows))
    counts = sorted({int(r["n"]) for r in rows})
    complete = [a for a in arms if all((a, t, n) in score for t in tasks for n in counts)]
    lines = [
        "# Leave-one-task-out",
        "",
        f"Success on generated layouts, mean over seeds; {len(rows)} runs from "
        + ", ".join(f"`{p.name}`" for p in args.csv)
        + ". Arms missing a cell are left out of the choice: "
        + (
            ", ".join(sorted(set(arms) - set(complete)))
            + " (their cells: means over the numbers of demonstrations they ran)"
            if set(arms) - set(complete)
            else "none"
        )
        + ".",
        "",
        "| arm | " + " | ".join(tasks) + " | mean |",
        "|---|" + "---|" * (len(tasks) + 1),
    ]
    for a in arms:
        # An incomplete arm's cells are its means over the counts it ran (it is not chosen).
        cells = [
            mean([score[(a, t, n)] for n in counts if (a, t, n) in score] or [0.0]) for t in tasks
        ]
        lines.append(
            f"| {a} | " + " | ".join(f"{c:.2f}" for c in cells) + f" | {mean(cells):.3f} |"
        )
    for column, label, unit in (
        ("seconds", "Learning time", " s"),
        ("map_literals", "MAP rule literals", ""),
    ):
        means = arm_means(rows, column)
        if means:
            shown = ", ".join(f"{a} {means[a]:.2f}{unit}" for a in arms if a in means)
            lines += ["", f"{label} per run, mean: {shown}."]
    if complete:
        lines += ["", "## One arm for every number of demonstrations", ""]
        lines += ["| left out | chosen on the others | its score there |", "|---|---|---|"]
        held_one = []
        for t in tasks:
            pick = choose(score, complete, [u for u in tasks if u != t], counts)
            value = mean(score[(pick, t, n)] for n in counts)
            held_one.append(value)
            lines.append(f"| {t} | {pick} | {value:.3f} |")
        lines += ["", f"Mean over left-out tasks: **{mean(held_one):.3f}**."]
        lines += ["", "## One arm per number of demonstrations", ""]
        lines += ["| left out | " + " | ".join(f"n={n}" for n in counts) + " | its score |"]
        lines += ["|---|" + "---|" * (len(counts) + 1)]
        held_split = []
        for t in tasks:
            others = [u for u in tasks if u != t]
            picks = [choose(score, complete, others, [n]) for n in counts]
            value = mean(score[(p, t, n)] for p, n in zip(picks, counts, strict=True))
            held_split.append(value)
            lines.append(f"| {t} | " + " | ".join(picks) + f" | {value:.3f} |")
        lines += ["", f"Mean over left-out tasks: **{mean(held_split):.3f}**."]
        best = choose(score, complete, tasks, counts)
        verdict = (
            "a split by the number of demonstrations does better on the tasks left out"
            if mean(held_split) > mean(held_one)
            else "one arm for every number does as well or better on the tasks left out"
        )
        lines += ["", f"Chosen on all tasks: **{best}**; {verdict}."]
    text = "\n".join(lines) + "\n"
    emit(text, args.out)


if __name__ == "__main__":
    main()
