"""The few-shot study: which learning settings generalize from 2-5 demonstrations.

Settings are chosen here on GENERATED instances (``game.generate_codes``, seed 12345 by default),
never on the canonical test split. Each arm is a set of PolicyLearner fields (and, for the guided
proposer, LearnSettings fields) given as JSON; every arm learns every (task, demonstrations, seed)
draw of the Figure-3 protocol and is rolled out on the same generated instances. One CSV line is
printed per run (task, n, seed, method, arm, successes, total, abstain rate, MAP literals,
learn seconds), and a summary per arm at the end.

Run:  python studies/study_fewshot.py --methods dsl --arms ARMS.json [--jobs 2]
      [--generated N --gen-seed S] [--scale 1 2]   (--scale: larger boards, as in results/larger)
      [--map]   (also roll out each arm's MAP rule alone: the map_success column)
ARMS.json: {"name": {"likelihood": "state", "eps_fn": 1e-6, ...}, ...}
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
import time
from collections import defaultdict
from concurrent.futures import ProcessPoolExecutor
from dataclasses import fields
from typing import Any

import numpy as np

from twolip.data import DatasetSettings, choose_demonstrations, collect_demonstrations
from twolip.evaluation import evaluate
from twolip.features.featurize import featurize
from twolip.games import PAPER_TASKS, get_game
from twolip.induction import pairs
from twolip.learner import PolicyLearner
from twolip.pipeline import LearnSettings, learn_policy

LEARNER_FIELDS = {f.name for f in fields(PolicyLearner) if f.init}
SETTINGS_FIELDS = {f.name for f in fields(LearnSettings) if f.init} - {"learner"}


def _tuples(value: Any) -> Any:
    """JSON lists as (nested) tuples, the form settings take."""
    return tuple(_tuples(v) for v in value) if isinstance(value, list) else value


_PAIR_ROUNDS = pairs.PAIR_ROUNDS


def _split(arm: dict[str, Any]) -> tuple[dict[str, Any], dict[str, Any]]:
    learner = {k: _tuples(v) for k, v in arm.items() if k in LEARNER_FIELDS}
    settings = {k: _tuples(v) for k, v in arm.items() if k in SETTINGS_FIELDS}
    if isinstance(settings.get("dataset"), dict):  # {"negatives": "sampled", ...}
        settings["dataset"] = DatasetSettings(**settings["dataset"])
    unknown = set(arm) - LEARNER_FIELDS - SETTINGS_FIELDS - {"pair_rounds"}
    if unknown:
        raise SystemExit(f"unknown setting(s) {sorted(unknown)}")
    return learner, settings


def run_job(job: dict[str, Any]) -> list[dict[str, Any]]:
    """Every arm on one (task, method, n, seed) draw; the oracle featurizes once per draw."""
    task, method, n, seed = job["task"], job["method"], job["n"], job["seed"]
    game = get_game(task)
    scale = tuple(job["scale"]) if job.get("scale") else None
    tests = game.generate_codes(
        job["generated"], np.random.default_rng(job["gen_seed"]), scale=scale
    )
    ids = choose_demonstrations(n, seed)
    out = []
    shared: Any = None
    for name, arm in job["arms"].items():
        learner_kw, settings_kw = _split(arm)
        # the pair refit's round limit was a setting when these arms ran; now a constant
        pairs.PAIR_ROUNDS = int(arm.get("pair_rounds", _PAIR_ROUNDS))
        t0 = time.perf_counter()
        if method == "dsl" and not settings_kw:
            from twolip.induction.oracle import oracle_library

            base = PolicyLearner(seed=seed, **learner_kw)
            demos = collect_demonstrations(game, ids)
            if shared is None:
                data = DatasetSettings().build(game, demos, seed=seed)
                lib = oracle_library(game, int(settings_kw.get("programs", job["programs"])))
                shared = (data, featurize(game, data, lib, workers=1))
            policy = base.fit(game, demos, shared[0], shared[1]).policy_
            cv = None
            if job["cv"]:
                from twolip.validation import held_out_accuracy

                priors = np.array([f.log_prior for f in shared[1].library], dtype=np.float64)
                cv = held_out_accuracy(base.single_seed(), shared[0], shared[1].X, priors)
        else:
            proposer = "dsl" if method == "dsl" else "guided"
            settings_kw.setdefault("programs", job["programs"])
            settings_kw.setdefault("few_shot_max_demos", 0)  # the arm's learner, as given
            settings = LearnSettings(proposer=proposer, workers=1, **settings_kw)
            settings.learner = PolicyLearner(seed=seed, **learner_kw)
            policy = learn_policy(task, ids, settings).policy
            cv = None
        assert policy is not None
        seconds = time.perf_counter() - t0
        rep = evaluate(
            game, policy.act, tests, list(range(len(tests))), split="gen", abstains=policy.abstains
        )
        alone = (
            evaluate(game, policy.with_map().act, tests, list(range(len(tests))), split="gen-map")
            if job.get("map")
            else None
        )
        out.append(
            {
                "task": task,
                "n": n,
                "seed": seed,
                "method": method,
                "arm": name,
                "success": rep.success,
                "total": rep.total,
                "abstain": round(rep.abstain_rate, 4),
                "map_literals": policy.particles[0].num_literals,
                "features": len(policy.library),
                "seconds": round(seconds, 2),
                "cv": None if cv is None else round(cv, 4),
                "map_success": None if alone is None else alone.success,
            }
        )
        policy.close()
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--tasks", nargs="+", default=list(PAPER_TASKS))
    ap.add_argument("--methods", nargs="+", default=["dsl"])
    ap.add_argument("--demos", type=int, nargs="+", default=[2, 3, 5])
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2, 3, 4])
    ap.add_argument("--arms", required=True, help="JSON file or inline JSON of named arms")
    ap.add_argument("--generated", type=int, default=20)
    ap.add_argument("--gen-seed", type=int, default=12345)
    ap.add_argument(
        "--scale",
        type=float,
        nargs=2,
        metavar=("LO", "HI"),
        help="generate larger boards: longer side LO-HI times the largest canonical one",
    )
    ap.add_argument("--programs", type=int, default=2000)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--out", help="also write the CSV rows here")
    ap.add_argument("--cv", action="store_true", help="also score each arm by held-out demos")
    ap.add_argument(
        "--map", action="store_true", help="also roll out each arm's MAP rule alone (map_success)"
    )
    args = ap.parse_args()
    text = args.arms
    if not text.lstrip().startswith("{"):
        with open(text) as f:
            text = f.read()
    arms: dict[str, dict[str, Any]] = json.loads(text)
    for arm in arms.values():
        _split(arm)
    jobs = [
        {
            "task": t,
            "method": m,
            "n": n,
            "seed": s,
            "arms": arms,
            "generated": args.generated,
            "gen_seed": args.gen_seed,
            "scale": args.scale,
            "programs": args.programs,
            "cv": args.cv,
            "map": args.map,
        }
        for t in args.tasks
        for m in args.methods
        for n in args.demos
        for s in args.seeds
    ]
    cols = [
        "task",
        "n",
        "seed",
        "method",
        "arm",
        "success",
        "total",
        "abstain",
        "map_literals",
        "features",
        "seconds",
        "cv",
        "map_success",
    ]
    writer = csv.DictWriter(sys.stdout, fieldnames=cols)
    writer.writeheader()
    sink = open(args.out, "w", newline="") if args.out else None  # noqa: SIM115
    file_writer = csv.DictWriter(sink, fieldnames=cols) if sink else None
    if file_writer:
        file_writer.writeheader()
    totals: dict[tuple[str, str, str, int], list[int]] = defaultdict(lambda: [0, 0])
    rows_all = []
    with ProcessPoolExecutor(max_workers=args.jobs) as pool:
        for rows in pool.map(run_job, jobs):
            for row in rows:
                writer.writerow(row)
                if file_writer and sink:
                    file_writer.writerow(row)
                    sink.flush()
                rows_all.append(row)
                key = (row["method"], row["arm"], row["task"], row["n"])
                totals[key][0] += row["success"]
                totals[key][1] += row["total"]
            sys.stdout.flush()
    if sink:
        sink.close()
    print("\nsummary (successes on generated instances)")
    for method in args.methods:
        for arm in arms:
            cells = []
            grand = [0, 0]
            for t in args.tasks:
                for n in args.demos:
                    s, tot = totals[(method, arm, t, n)]
                    grand[0] += s
                    grand[1] += tot
                    cells.append(f"{t[:5]}{n}:{s}")
            print(f"{method:12s} {arm:24s} total {grand[0]}/{grand[1]}  " + " ".join(cells))


if __name__ == "__main__":
    main()
