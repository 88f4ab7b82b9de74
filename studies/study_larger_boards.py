"""Generalization to larger boards: learn, then roll out on bigger instances.

Each case learns one policy per method (dsl, guided; learner seed 0, the library's
default settings) from canonical demonstrations, and rolls it out on N instances generated with
``scale=(1, 2)`` (every board's longer side 1 to 2 times the largest canonical side; fixed gen
seed), on the canonical test instances 10-19 and on as many instances of the generator's usual
sizes (same seed) for reference, and on the larger instances again acting by the MAP rule alone.
Cases: the headline ones (CheckmateTactic, StopTheFall, ReachForTheStar and TwoPileNim from
demonstrations 0-4, Chase from 0-9; ``--cases headline``) and every task from demonstrations 0-9
(``--cases ten``).
Oracle programs as in the LPP anchor: 31 for TwoPileNim, 1000 for Chase, 2000 otherwise.
``--methods lpp`` adds the LPP baseline (:mod:`twolip.baselines.lpp`) on the same boards.

Run:  nice -n 10 python studies/study_larger_boards.py [--jobs 2] [--generated 30]
Writes results/larger/larger_boards.csv and prints a table. ``--arm JSON`` measures other
settings (PolicyLearner and LearnSettings fields, e.g. ``'{"balance": "plain"}'``; at 5 or fewer
demonstrations the few-shot values still apply unless it sets ``few_shot_max_demos``;
``"dataset"`` takes DatasetSettings fields, e.g. ``'{"dataset": {"mirror": true}}'``).
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import fields, replace
from pathlib import Path
from typing import Any

import numpy as np

from twolip.baselines.lpp import lpp_programs, lpp_settings
from twolip.data import DatasetSettings
from twolip.evaluation import evaluate
from twolip.games import PAPER_TASKS, get_game
from twolip.learner import PolicyLearner
from twolip.pipeline import LearnSettings, ProposerName, learn_policy
from twolip.splits import canonical_split

HEADLINE_DEMOS = {"Chase": tuple(range(10))}
"""The headline cases: demonstrations 0-4, except Chase from 0-9."""
METHODS: dict[str, ProposerName] = {"dsl": "dsl", "guided": "guided", "lpp": "dsl"}
"""``lpp`` is the LPP baseline (:mod:`twolip.baselines.lpp`): the oracle's programs through the
original LPP code's learning and acting choices, which an arm's fields override."""
LEARNER_FIELDS = {f.name for f in fields(PolicyLearner) if f.init} - {"seed"}
SETTINGS_FIELDS = {f.name for f in fields(LearnSettings) if f.init} - {"learner", "proposer"}
COLUMNS = [
    "arm",
    "task",
    "demos",
    "method",
    "programs",
    "sides",
    "larger",
    "larger_map",
    "larger_total",
    "larger_abstain",
    "usual",
    "canonical",
    "canonical_total",
    "map_literals",
    "learn_seconds",
]


def run_case(job: dict[str, Any]) -> dict[str, Any]:
    """Learn one (task, demonstrations, method) policy and roll it out on the three sets."""
    task, demos, method = job["task"], job["demos"], job["method"]
    game = get_game(task)
    scale = (job["lo"], job["hi"])
    larger = game.generate_codes(job["generated"], np.random.default_rng(job["gen_seed"]), scale)
    arm = job["arm"]
    learner_fields = {k: v for k, v in arm.items() if k in LEARNER_FIELDS}
    given = {k: v for k, v in arm.items() if k in SETTINGS_FIELDS}
    if isinstance(given.get("dataset"), dict):  # {"mirror": true}
        given["dataset"] = DatasetSettings(**given["dataset"])
    given.setdefault("programs", lpp_programs(task))
    if method == "lpp":
        base = lpp_settings(0, given.pop("programs"), workers=1)
        settings = replace(base, learner=replace(base.learner, **learner_fields), **given)
    else:
        learner = PolicyLearner(seed=0, **learner_fields)
        settings = LearnSettings(proposer=METHODS[method], workers=1, learner=learner, **given)
    t0 = time.perf_counter()
    policy = learn_policy(task, list(demos), settings).policy
    seconds = time.perf_counter() - t0
    ids = list(range(len(larger)))
    big = evaluate(game, policy.act, larger, ids, split="larger", abstains=policy.abstains)
    big_map = evaluate(game, policy.with_map().act, larger, ids, split="larger-map")
    test = canonical_split(game, "test")
    canon = evaluate(game, policy.act, test.codes, test.ids, split="test")
    usual = game.generate_codes(job["generated"], np.random.default_rng(job["gen_seed"]))
    same = evaluate(game, policy.act, usual, ids, split="generated")
    if job.get("models"):
        Path(job["models"]).mkdir(parents=True, exist_ok=True)
        policy.save(Path(job["models"]) / f"{task}-{method}-{len(demos)}.json")
    lo, hi = game.side_range(scale)
    row = {
        "arm": job["arm_name"],
        "task": task,
        "demos": f"{demos[0]}-{demos[-1]}",
        "method": method,
        "programs": settings.programs if METHODS[method] == "dsl" else "",
        "sides": f"{lo}-{hi}",
        "larger": big.success,
        "larger_map": big_map.success,
        "larger_total": big.total,
        "larger_abstain": round(big.abstain_rate, 4),
        "usual": same.success,
        "canonical": canon.success,
        "canonical_total": canon.total,
        "map_literals": policy.particles[0].num_literals,
        "learn_seconds": round(seconds, 1),
    }
    policy.close()
    return row


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--tasks", nargs="+", default=list(PAPER_TASKS))
    ap.add_argument("--methods", nargs="+", default=["dsl", "guided"], choices=list(METHODS))
    ap.add_argument("--generated", type=int, default=30, help="larger instances per task")
    ap.add_argument("--gen-seed", type=int, default=2026)
    ap.add_argument("--lo", type=float, default=1.0, help="scale: smallest longer side")
    ap.add_argument("--hi", type=float, default=2.0, help="scale: largest longer side")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--out", default="results/larger/larger_boards.csv")
    ap.add_argument("--models", help="also save every learned policy in this folder")
    ap.add_argument("--arm", default="{}", help="settings as JSON (default: the library's)")
    ap.add_argument("--arm-name", default="default", help="the arm's name in the CSV")
    ap.add_argument(
        "--cases", choices=["all", "headline", "ten"], default="all", help="which demonstrations"
    )
    args = ap.parse_args()
    arm = {k: tuple(v) if isinstance(v, list) else v for k, v in json.loads(args.arm).items()}
    unknown = set(arm) - LEARNER_FIELDS - SETTINGS_FIELDS
    if unknown:
        raise SystemExit(f"unknown setting(s) in --arm: {sorted(unknown)}")
    jobs = []
    for task in args.tasks:
        cases = [HEADLINE_DEMOS.get(task, tuple(range(5))), tuple(range(10))]
        cases = (
            cases[:1] if args.cases == "headline" else cases[1:] if args.cases == "ten" else cases
        )
        for demos in dict.fromkeys(cases):
            for method in args.methods:
                jobs.append(
                    {
                        "task": task,
                        "demos": demos,
                        "method": method,
                        "generated": args.generated,
                        "gen_seed": args.gen_seed,
                        "lo": args.lo,
                        "hi": args.hi,
                        "models": args.models,
                        "arm": arm,
                        "arm_name": args.arm_name,
                    }
                )
    with ProcessPoolExecutor(max_workers=args.jobs) as pool:
        rows = list(pool.map(run_case, jobs))
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    with out.open("w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=COLUMNS)
        writer.writeheader()
        writer.writerows(rows)
    head = f"{'task':<16} {'demos':<5} {'method':<14} {'sides':<6} larger  (MAP)  usual  canonical  lits"
    print(f"arm {args.arm_name}: {json.dumps(json.loads(args.arm))}", file=sys.stdout)
    print(head, file=sys.stdout)
    for r in rows:
        print(
            f"{r['task']:<16} {r['demos']:<5} {r['method']:<14} {r['sides']:<6} "
            f"{r['larger']:>2}/{r['larger_total']:<3} ({r['larger_map']:>2})  {r['usual']:>2}/{r['larger_total']:<3} "
            f"{r['canonical']:>2}/{r['canonical_total']:<6}  {r['map_literals']}"
        )
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
