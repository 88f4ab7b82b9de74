"""Learning-time benchmark against the original LPP code's problem sizes.

The original LPP code, on this machine class (2 cores), takes 153 s to learn StopTheFall from
canonical instances 0-4 with the first 2000 programs, and 575 s for ReachForTheStar. This
script learns the same problems (same grammar, same 2000 programs in the same order, same
demonstrations) and prints the time of each stage (the posterior with the class defaults and
with the few-shot settings that ``learn_policy`` uses for up to 5 demonstrations), plus the time a plain per-(state, action)
Python interpreter of the same programs would need just to featurize the dataset (measured on
a sample of examples and extrapolated).

Run: python benchmarks/bench_learn.py [--tasks StopTheFall ReachForTheStar] [--sample 300]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from twolip.data import build_dataset, collect_demonstrations
from twolip.features.dsl.grammar import enumerate_programs
from twolip.features.dsl.reference import evaluate_reference
from twolip.features.featurize import featurize
from twolip.games import get_game
from twolip.induction.oracle import oracle_library
from twolip.learner import FEW_SHOT, PolicyLearner

LPP_SECONDS = {"StopTheFall": 153.0, "ReachForTheStar": 575.0}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--tasks", nargs="+", default=["StopTheFall", "ReachForTheStar"])
    ap.add_argument("--programs", type=int, default=2000)
    ap.add_argument("--demos", type=int, nargs="+", default=[0, 1, 2, 3, 4])
    ap.add_argument(
        "--sample", type=int, default=200, help="examples timed for the plain interpreter"
    )
    args = ap.parse_args()
    print(f"{'task':<16} {'stage':<34} {'seconds':>9}")
    for task in args.tasks:
        game = get_game(task)
        t_all = time.perf_counter()
        t = time.perf_counter()
        library = oracle_library(game, args.programs)
        t_enum = time.perf_counter() - t
        t = time.perf_counter()
        demos = collect_demonstrations(game, args.demos)
        learner = PolicyLearner()
        data = build_dataset(game, demos)
        t_data = time.perf_counter() - t
        t = time.perf_counter()
        feats = featurize(game, data, library)
        t_feat = time.perf_counter() - t
        t = time.perf_counter()
        learner.fit(game, demos, data, feats)
        t_fit = time.perf_counter() - t
        total = time.perf_counter() - t_all
        t = time.perf_counter()
        PolicyLearner(**FEW_SHOT).fit(game, demos, data, feats)  # what learn_policy uses <= 5 demos
        t_few = time.perf_counter() - t
        rows = [
            ("enumerate programs", t_enum),
            (f"demonstrations + dataset ({len(data)} ex.)", t_data),
            (f"featurize + filter ({len(feats.library)} kept)", t_feat),
            ("particles + posterior", t_fit),
            ("total (learn from scratch)", total),
            ("particles + posterior, FEW_SHOT", t_few),
            ("total with FEW_SHOT", total - t_fit + t_few),
        ]
        for stage, secs in rows:
            print(f"{task:<16} {stage:<34} {secs:>9.2f}")
        # the plain interpreter on a sample of (state, action) examples, all programs
        programs = enumerate_programs(game.dsl_tokens, args.programs)
        rng = np.random.default_rng(0)
        pick = rng.choice(len(data), size=min(args.sample, len(data)), replace=False)
        grids = {s: game.decode(data.states[s]) for s in set(data.state_of[pick].tolist())}
        t = time.perf_counter()
        for i in pick:
            grid = grids[int(data.state_of[i])]
            a = (int(data.cells[i, 0]), int(data.cells[i, 1]))
            for p in programs:
                evaluate_reference(p, grid, a)
        plain = (time.perf_counter() - t) / len(pick) * len(data)
        print(f"{task:<16} {'plain Python featurize (extrap.)':<34} {plain:>9.1f}")
        if task in LPP_SECONDS:
            print(f"{task:<16} {'original LPP code (reported)':<34} {LPP_SECONDS[task]:>9.1f}")
        print()


if __name__ == "__main__":
    main()
