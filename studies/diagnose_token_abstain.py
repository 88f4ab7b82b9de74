"""Why the token-grown rule alone trades tasks at 10 demonstrations, and the backup posterior
does not: success and abstaining-state rate of the dsl policy on fresh instances.

For each task: the oracle's first 2000 programs, demonstrations 0-9, learner seed 0, rolled
out on 100 generated instances (seed 777), under three learners: no token rule and no backup,
the token rule alone, and both (the class defaults).
Run:  python studies/diagnose_token_abstain.py [TASK ...] > studies/results/fewshot/token_abstain.txt
"""

from __future__ import annotations

import argparse

import numpy as np

from twolip.data import DatasetSettings, collect_demonstrations
from twolip.evaluation import evaluate
from twolip.features.featurize import featurize
from twolip.games import get_game, task_names
from twolip.induction.oracle import oracle_library
from twolip.learner import PolicyLearner

ARMS = {
    "neither": {"token_trees": False, "backoff": 0.0},
    "token rule alone": {"token_trees": True, "backoff": 0.0},
    "token rule + backup": {"token_trees": True, "backoff": 1e-6},
}


def main() -> None:
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument(
        "tasks",
        nargs="*",
        metavar="TASK",
        default=["ReachForTheStar", "Chase"],
        help=f"tasks, of {', '.join(task_names())} (default: ReachForTheStar Chase)",
    )
    tasks = ap.parse_args().tasks
    unknown = [t for t in tasks if t not in task_names()]
    if unknown:  # not choices=: argparse would check the default list against them
        ap.error(
            f"unknown task(s) {', '.join(unknown)}: expected some of {', '.join(task_names())}"
        )
    print("task             learner               success  abstaining states  MAP literals")
    for task in tasks:
        game = get_game(task)
        demos = collect_demonstrations(game, list(range(10)))
        data = DatasetSettings().build(game, demos, seed=0)
        featurized = featurize(game, data, oracle_library(game, 2000), workers=1)
        tests = game.generate_codes(100, np.random.default_rng(777))
        for name, arm in ARMS.items():
            learner = PolicyLearner(seed=0, **arm).fit(game, demos, data, featurized)
            policy = learner.policy_
            assert policy is not None
            rep = evaluate(
                game,
                policy.act,
                tests,
                list(range(len(tests))),
                split="gen",
                abstains=policy.abstains,
            )
            print(
                f"{task:16s} {name:21s} {rep.success:3d}/{rep.total}  {rep.abstain_rate:17.3f}"
                f"  {policy.particles[0].num_literals:12d}",
                flush=True,
            )
            policy.close()


if __name__ == "__main__":
    main()
