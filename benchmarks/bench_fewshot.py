"""Learning time of the default learner per unit, on the paper's tasks and the development
suite: ``learn_policy`` with the product's default settings on the Figure-3 demonstration
draws (seeds 0-4), one unit at a time in one process (imports and the first unit's warm-up
not counted), and the share of units within the target (3 s at 5 demonstrations).

Run: python benchmarks/bench_fewshot.py [--demos 5] [--seeds 0 1 2 3 4] [--tasks ...]
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "suite" / "src"))

import twolip_suite  # noqa: E402  (registers the suite tasks)
from twolip.data import choose_demonstrations  # noqa: E402
from twolip.games import PAPER_TASKS  # noqa: E402
from twolip.pipeline import LearnSettings, learn_policy  # noqa: E402

TARGET_S = 3.0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--tasks", nargs="+", default=[*PAPER_TASKS, *twolip_suite.TASKS])
    ap.add_argument("--demos", type=int, default=5)
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2, 3, 4])
    args = ap.parse_args()
    learn_policy(args.tasks[0], choose_demonstrations(1, 0), LearnSettings()).policy.close()
    every: list[float] = []
    print(f"{'task':<18} {'mean s':>7} {'max s':>7}  per seed")
    for task in args.tasks:
        times = []
        for seed in args.seeds:
            demos = choose_demonstrations(args.demos, seed)
            start = time.perf_counter()
            learn_policy(task, demos, LearnSettings()).policy.close()
            times.append(time.perf_counter() - start)
        every += times
        per_seed = " ".join(f"{t:.2f}" for t in times)
        print(f"{task:<18} {statistics.mean(times):7.2f} {max(times):7.2f}  {per_seed}", flush=True)
    within = sum(t <= TARGET_S for t in every)
    print(
        f"all {len(every)} units: mean {statistics.mean(every):.2f} s, median "
        f"{statistics.median(every):.2f} s, {within} within {TARGET_S:g} s"
    )


if __name__ == "__main__":
    main()
