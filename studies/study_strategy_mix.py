"""Acting by the mean of several guided strategies' policies, at 2, 3 and 5 demonstrations.

A check for the few-shot study (``studies/results/fewshot/README.md``): each strategy named
runs alone (the few-shot learner settings apply), and the episode acts by the mean of the
policies' cell scores, ties broken uniformly. Rolled out on 20 generated instances (seed
12345), never on the canonical test split; prints the successes per task and count and the
total of 1500.

Run:  python studies/study_strategy_mix.py screen-map-wide screen-map-2000 [--jobs 2]
"""

from __future__ import annotations

import argparse
import json
from concurrent.futures import ProcessPoolExecutor
from typing import Any

import numpy as np

import study_strategies  # noqa: F401  (registers the strategies the studies name)
from twolip.data import choose_demonstrations
from twolip.evaluation import evaluate
from twolip.games import PAPER_TASKS, CodeGrid, get_game
from twolip.induction.strategies import check_strategies
from twolip.learner import PolicyLearner
from twolip.pipeline import LearnSettings, learn_policy


def run_job(job: tuple[str, int, int, tuple[str, ...]]) -> tuple[str, int, int]:
    task, n, seed, strategies = job
    game = get_game(task)
    tests = game.generate_codes(20, np.random.default_rng(12345))
    policies = []
    for name in strategies:
        settings = LearnSettings(proposer="guided", workers=1, guided_strategies=(name,))
        settings.learner = PolicyLearner(seed=seed)
        policies.append(learn_policy(task, choose_demonstrations(n, seed), settings).policy)

    def act(codes: CodeGrid, rng: np.random.Generator) -> tuple[int, int]:
        scores = sum(p.scores(codes) for p in policies) / len(policies)
        flat = np.asarray(scores).ravel()
        best = np.flatnonzero(flat >= flat.max() - 1e-12)
        row, col = divmod(int(rng.choice(best)), codes.shape[1])
        return row, col

    report = evaluate(game, act, tests, list(range(len(tests))), split="generated")
    for p in policies:
        p.close()
    return task, n, report.success


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("strategies", nargs="+")
    ap.add_argument("--jobs", type=int, default=2)
    args = ap.parse_args()
    strategies = check_strategies(args.strategies)
    jobs = [(t, n, s, strategies) for t in PAPER_TASKS for n in (2, 3, 5) for s in range(5)]
    totals: dict[str, int] = {}
    with ProcessPoolExecutor(args.jobs) as pool:
        for task, n, won in pool.map(run_job, jobs):
            totals[f"{task}{n}"] = totals.get(f"{task}{n}", 0) + won
    out: dict[str, Any] = {"strategies": list(strategies), "of_100": totals}
    print(json.dumps(out))
    print(f"total {sum(totals.values())}/1500")


if __name__ == "__main__":
    main()
