"""Choose the guided proposer's design on GENERATED instances (never the canonical test split).

Each configuration learns each paper task from 3 and 10 demonstrations (seeds 0-1) and counts
successes on 20 freshly generated instances (seed 12345, not the 2026 of docs/results.md). Prints one
line per (configuration, task) with the successes of each run and the strategy chosen, then
the total per configuration.

The configurations are an earlier design (the grammar's first 20 programs, coordinate anchors
allowed, greedy splitting only), each change on its own, and their combinations.
Run: python studies/tune_guided.py [--tasks ...] [--demos 3 10] [--rounds 8] [--only 4 5]
"""

from __future__ import annotations

import argparse
import itertools
from dataclasses import dataclass

import numpy as np

import study_strategies  # noqa: F401  (registers the strategies the studies name)
from twolip.data import choose_demonstrations
from twolip.evaluation import evaluate
from twolip.games import PAPER_TASKS, get_game
from twolip.pipeline import LearnSettings, learn_policy


@dataclass(frozen=True)
class Config:
    name: str
    initial: int | None
    anchors: bool
    strategies: tuple[str, ...]


CONFIGS = (
    Config("first-20, anchors, split", 20, True, ("split",)),
    Config("token library, anchors, split", None, True, ("split",)),
    Config("token library, split", None, False, ("split",)),
    Config("token library, screen-map only", None, False, ("screen-map",)),
    Config("token library, split|screen-map", None, False, ("split", "screen-map")),
    Config("token library, anchors, split|screen-map", None, True, ("split", "screen-map")),
    Config(
        "token library, split|screen-map|screen-top3",
        None,
        False,
        ("split", "screen-map", "screen-top3"),
    ),
)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--tasks", nargs="+", default=list(PAPER_TASKS))
    ap.add_argument("--demos", nargs="+", type=int, default=[3, 10])
    ap.add_argument("--seeds", nargs="+", type=int, default=[0, 1])
    ap.add_argument("--generated", type=int, default=20)
    ap.add_argument("--rounds", type=int, default=8)
    ap.add_argument("--only", nargs="+", type=int, help="run only these configurations (0-based)")
    args = ap.parse_args()
    tests = {
        t: get_game(t).generate_codes(args.generated, np.random.default_rng(12345))
        for t in args.tasks
    }
    for k, cfg in enumerate(CONFIGS):
        if args.only is not None and k not in args.only:
            continue
        wins = total = 0
        for task in args.tasks:
            game = get_game(task)
            runs = []
            for n, seed in itertools.product(args.demos, args.seeds):
                settings = LearnSettings(
                    rounds=args.rounds,
                    guided_initial=cfg.initial,
                    guided_allow_anchors=cfg.anchors,
                    guided_strategies=cfg.strategies,
                )
                settings.learner.seed = seed
                result = learn_policy(task, choose_demonstrations(n, seed), settings)
                ids = list(range(len(tests[task])))
                rep = evaluate(game, result.policy.act, tests[task], ids, split="gen")
                result.policy.close()
                wins += rep.success
                total += rep.total
                chosen = result.policy.stats.get("strategy")
                runs.append(f"{n}d/s{seed}: {rep.success} ({chosen}, {len(result.policy.library)})")
            print(f"{cfg.name:45s} {task:16s} " + "  ".join(runs), flush=True)
        print(f"{cfg.name:45s} TOTAL {wins}/{total}", flush=True)


if __name__ == "__main__":
    main()
