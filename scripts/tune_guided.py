"""Choose the guided proposer's defaults on GENERATED instances (never the canonical test split).

For each setting, learn each paper task from 3 and 10 demonstrations (seeds 0-1) with the guided
proposer and count successes on 20 freshly generated instances (seed 12345, not the README's
2026). Prints one line per (task, setting) with the total over the runs.
Run: python scripts/tune_guided.py [--tasks ...]
"""

from __future__ import annotations

import argparse
import itertools

import numpy as np

from twolip.data import choose_demonstrations
from twolip.evaluation import evaluate
from twolip.games import PAPER_TASKS, get_game
from twolip.induction.guided import GuidedProposer
from twolip.pipeline import LearnSettings, learn_policy


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--tasks", nargs="+", default=list(PAPER_TASKS))
    ap.add_argument("--generated", type=int, default=20)
    args = ap.parse_args()
    grid = {"initial": [20, 100], "rounds": [8, 25]}
    for task in args.tasks:
        game = get_game(task)
        tests = game.generate_codes(args.generated, np.random.default_rng(12345))
        for initial, rounds in itertools.product(grid["initial"], grid["rounds"]):
            wins = total = 0
            for n, seed in itertools.product((3, 10), (0, 1)):
                settings = LearnSettings(rounds=rounds)
                settings.learner.seed = seed
                proposer = GuidedProposer(initial_programs=initial)
                result = learn_policy(
                    task, choose_demonstrations(n, seed), settings, proposer=proposer
                )
                rep = evaluate(game, result.policy.act, tests, list(range(len(tests))), split="gen")
                result.policy.close()
                wins += rep.success
                total += rep.total
            print(f"{task} initial={initial} rounds={rounds}: {wins}/{total}", flush=True)


if __name__ == "__main__":
    main()
