"""Choose the posterior's defaults on GENERATED instances (never the canonical test split).

For each setting, learn from 3 and 10 demonstrations of each paper task with the oracle DSL
(2000 programs) and count successes on freshly generated instances. Prints one line per setting.
Run: python studies/tune_posterior.py [--tasks ...] [--generated 20]
"""

from __future__ import annotations

import argparse
import itertools

import numpy as np

from twolip.data import build_dataset, choose_demonstrations, collect_demonstrations
from twolip.evaluation import evaluate
from twolip.features.featurize import featurize
from twolip.games import PAPER_TASKS, get_game
from twolip.induction.oracle import oracle_library
from twolip.learner import PolicyLearner


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--tasks", nargs="+", default=list(PAPER_TASKS))
    ap.add_argument("--generated", type=int, default=20)
    ap.add_argument("--demos", type=int, nargs="+", default=[3, 10])
    ap.add_argument("--programs", type=int, default=2000)
    args = ap.parse_args()
    grid = {
        "eps_fn": [1e-2, 1e-4, 1e-8],
        "eps_fp": [1e-2, 1e-1],
        "alpha": [0.0, 1.0],
        "feature_prior_weight": [1.0, 0.3],
    }
    combos = [dict(zip(grid, v, strict=True)) for v in itertools.product(*grid.values())]
    for task in args.tasks:
        game = get_game(task)
        library = oracle_library(game, args.programs)
        tests = game.generate_codes(args.generated, np.random.default_rng(12345))
        for n in args.demos:
            demos = collect_demonstrations(game, choose_demonstrations(n, seed=0))
            data = build_dataset(game, demos)
            feats = featurize(game, data, library)
            for combo in combos:
                learner = PolicyLearner(**combo).fit(game, demos, data, feats)
                policy = learner.policy_
                assert policy is not None
                rep = evaluate(game, policy.act, tests, list(range(len(tests))), split="gen")
                print(task, n, combo, f"{rep.success}/{rep.total}", flush=True)
                policy.close()


if __name__ == "__main__":
    main()
