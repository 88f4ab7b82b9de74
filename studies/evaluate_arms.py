"""Learn every (task, demonstrations, seed) draw under each arm of settings and roll the policy
out on generated layouts; one CSV row per run, resumable.

Arms are overrides of the product's defaults (an empty arm is exactly what ``twolip learn``
does). Success is measured on layouts the task's generator draws from ``--gen-seed`` (never the
canonical test split, which is recorded beside it only to be reported), so that settings chosen
from these rows (``studies/loto.py``) are not fitted to the test split.

Run: python studies/evaluate_arms.py --tasks paper suite --arms '{"default": {}}'
     --demos 1 2 3 5 10 --seeds 0 1 2 3 4 --generated 100 --out studies/results/defaults.csv
"""

from __future__ import annotations

import argparse
import csv
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np

from common import apply_globals, arm_settings, load_arms, read_rows, tasks_of
from twolip.data import choose_demonstrations
from twolip.evaluation import evaluate
from twolip.games import get_game
from twolip.pipeline import learn_policy
from twolip.splits import canonical_split

COLUMNS = [
    "task",
    "n",
    "seed",
    "arm",
    "gen_success",
    "gen_total",
    "test_success",
    "test_total",
    "map_literals",
    "features",
    "seconds",
    "error",
]


def run_one(job: dict[str, Any]) -> dict[str, Any]:
    task, n, seed, name, arm = job["task"], job["n"], job["seed"], job["arm"], job["overrides"]
    game = get_game(task)
    row: dict[str, Any] = {"task": task, "n": n, "seed": seed, "arm": name, "error": ""}
    try:
        apply_globals(arm)
        t0 = time.perf_counter()
        policy = learn_policy(task, choose_demonstrations(n, seed), arm_settings(arm, seed)).policy
        row["seconds"] = round(time.perf_counter() - t0, 2)
        gen = game.generate_codes(job["generated"], np.random.default_rng(job["gen_seed"]))
        rep = evaluate(game, policy.act, gen, list(range(len(gen))), split="generated", seed=seed)
        test = canonical_split(game, "test")
        held = evaluate(game, policy.act, test.codes, test.ids, split="test", seed=seed)
        row.update(
            gen_success=rep.success,
            gen_total=rep.total,
            test_success=held.success,
            test_total=held.total,
            map_literals=policy.particles[0].num_literals,
            features=len(policy.library),
        )
        policy.close()
    except Exception as exc:  # a study records a failed run and goes on
        row["error"] = f"{type(exc).__name__}: {exc}"[:300]
    return row


def run_jobs(jobs: list[dict[str, Any]], out: Path, workers: int) -> None:
    """Run ``jobs`` (skipping those ``out`` already holds) and append their rows to ``out``."""
    done = {(r["task"], r["n"], r["seed"], r["arm"]) for r in read_rows(out)}
    todo = [j for j in jobs if (j["task"], str(j["n"]), str(j["seed"]), j["arm"]) not in done]
    new = not out.exists()
    out.parent.mkdir(parents=True, exist_ok=True)
    with out.open("a", newline="") as sink, ProcessPoolExecutor(workers) as pool:
        writer = csv.DictWriter(sink, fieldnames=COLUMNS)
        if new:
            writer.writeheader()
        for row in pool.map(run_one, todo):
            writer.writerow(row)
            sink.flush()
            shown = f"{row.get('gen_success', '-')}/{row.get('gen_total', '-')}"
            print(
                f"{row['task']:16} n={row['n']:<2} s={row['seed']} {row['arm']:18} {shown}"
                f" {row.get('seconds', '')}s {row['error']}",
                flush=True,
            )
    print(f"{len(todo)} runs written to {out}", file=sys.stderr)


def jobs_of(
    tasks: list[str],
    arms: dict[str, dict[str, Any]],
    demos: list[int],
    seeds: list[int],
    generated: int,
    gen_seed: int,
) -> list[dict[str, Any]]:
    return [
        {
            "task": t,
            "n": n,
            "seed": s,
            "arm": name,
            "overrides": arm,
            "generated": generated,
            "gen_seed": gen_seed,
        }
        for t in tasks
        for n in demos
        for s in seeds
        for name, arm in arms.items()
    ]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--tasks", nargs="+", default=["paper", "suite"])
    ap.add_argument("--arms", required=True, help="JSON object of name -> overrides, or a file")
    ap.add_argument("--demos", type=int, nargs="+", default=[1, 2, 3, 5, 10])
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2, 3, 4])
    ap.add_argument("--generated", type=int, default=100)
    ap.add_argument("--gen-seed", type=int, default=777)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--out", type=Path, required=True)
    args = ap.parse_args()
    jobs = jobs_of(
        tasks_of(args.tasks),
        load_arms(args.arms),
        args.demos,
        args.seeds,
        args.generated,
        args.gen_seed,
    )
    run_jobs(jobs, args.out, args.jobs)


if __name__ == "__main__":
    main()
