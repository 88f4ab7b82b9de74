"""The guided proposer against the oracle DSL: learning time and library size.

For each paper task, learns from the 10 training demonstrations (instances 0-9) with the oracle
DSL (the grammar's first 2000 programs, filtered) and with the default guided proposer (token
library, collision-guided repair under each strategy, the strategy chosen by held-out
demonstrations), and prints the best of ``--repeat`` wall times of the whole of
``learn_policy`` (dataset, features, repair, posterior), the features each learned from, and
the guided run's time per strategy (repair loop plus its cross-validation; the first strategy
also pays for evaluating the program pool; ``*`` marks the one kept).

Run: python benchmarks/bench_guided.py [--tasks ...] [--repeat 3]
"""

from __future__ import annotations

import argparse

from twolip.games import PAPER_TASKS
from twolip.pipeline import LearnResult, LearnSettings, learn_policy


def _best(task: str, settings: LearnSettings, repeat: int) -> tuple[float, LearnResult]:
    runs = [learn_policy(task, list(range(10)), settings) for _ in range(repeat)]
    for r in runs:
        r.policy.close()
    return min(r.seconds for r in runs), runs[0]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--tasks", nargs="+", default=list(PAPER_TASKS))
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    print(
        f"{'task':<16} {'oracle s':>9} {'guided s':>9} {'ratio':>6} "
        f"{'oracle feats':>12} {'guided feats':>12}  guided strategies (s, features, held-out acc.)"
    )
    for task in args.tasks:
        t_oracle, oracle = _best(task, LearnSettings(proposer="dsl", programs=2000), args.repeat)
        t_guided, guided = _best(task, LearnSettings(), args.repeat)
        chosen = guided.policy.stats["strategy"]
        trials = ", ".join(
            f"{t['strategy']} not run"
            if "not_run" in t
            else f"{t['strategy']}{'*' if t['strategy'] == chosen else ''}"
            f" {t['seconds']:.2f}s/{t['features']}/{t['held_out_accuracy']:.3f}"
            for t in guided.policy.stats["strategies"]
        )
        print(
            f"{task:<16} {t_oracle:>9.2f} {t_guided:>9.2f} {t_guided / t_oracle:>6.2f} "
            f"{len(oracle.policy.library):>12} {len(guided.policy.library):>12}  {trials}",
            flush=True,
        )


if __name__ == "__main__":
    main()
