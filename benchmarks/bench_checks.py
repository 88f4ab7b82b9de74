"""Benchmark the behavioural shortcut checks against featurizing, per task.

    .venv/bin/python benchmarks/bench_checks.py [--tasks StopTheFall,NearestApple] [--demos 3]
        [--repeats 3]

For each task the honest features of the shortcut corpus (``tests/features/shortcut_corpus.py``)
stand in for an LLM reply. It times featurizing them on the demonstrations' dataset
(:func:`twolip.features.featurize.featurize`: a sandbox started, every click evaluated, the
features filtered), and, in one warm sandbox, the evaluation alone of those clicks, the
scan-order check and the moved-board check, each the best of ``--repeats`` runs. ``added_%`` is
the moved-board check's time as a share of featurizing (the target: at most 20%): the check runs
in the sandbox the scan-order check starts anyway, on the moved boards only where the scan-order
check has already run a feature on the original states, so that is what it adds to a reply.
``of_evaluation_%`` is its share of the warm evaluation alone, where on small boards the fixed
cost of one sandbox call (a few milliseconds) dominates both.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(REPO), str(REPO / "suite" / "src")]

import numpy as np  # noqa: E402
from tests.features.shortcut_corpus import CORPUS  # noqa: E402

import twolip_suite  # noqa: E402, F401  (registers the suite tasks)
from twolip.data import ContrastiveDataset, build_dataset, collect_demonstrations  # noqa: E402
from twolip.features.behaviour import BehaviourJudge, expert_clicks  # noqa: E402
from twolip.features.featurize import featurize  # noqa: E402
from twolip.features.library import Feature  # noqa: E402
from twolip.features.sandbox import FeatureSandbox  # noqa: E402
from twolip.features.scan_order import JUDGE_LIMITS  # noqa: E402
from twolip.games import Game, get_game  # noqa: E402

DEFAULT_TASKS = (
    "TwoPileNim,CheckmateTactic,StopTheFall,ReachForTheStar,Chase,NearestApple,KnightHop"
)


def best_of(repeats: int, run: Callable[[], object]) -> float:
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        run()
        times.append(time.perf_counter() - start)
    return min(times)


def dataset_batch(game: Game, data: ContrastiveDataset) -> tuple[list[Any], list[Any]]:
    """The dataset as the sandbox evaluates it when featurizing: each state, its clicks."""
    grids = [game.decode(codes) for codes in data.states]
    cells = [data.cells[data.state_of == i].astype(np.int32) for i in range(len(data.states))]
    return grids, cells


def bench_task(task: str, demos: int, repeats: int) -> tuple[str, float]:
    """One row of the table, and the moved-board check's share of featurizing time (%)."""
    game = get_game(task)
    data = build_dataset(game, collect_demonstrations(game, list(range(demos))))
    sources = [c.source for c in CORPUS if c.task == task and c.verdict == "honest"]
    features = [
        Feature(id=f"h{i}", name=f"h{i}", kind="source", source=src)
        for i, src in enumerate(sources)
    ]
    judge = BehaviourJudge(game, data.states, expert_clicks(data))
    scan, moves = judge.scan, judge.moves
    if scan is None or moves is None:
        raise SystemExit("both checks are on by default")
    grids, cells = dataset_batch(game, data)
    t_feat = best_of(repeats, lambda: featurize(game, data, features))
    with FeatureSandbox(JUDGE_LIMITS) as box:
        box.start()
        t_eval = best_of(repeats, lambda: box.evaluate(sources, grids, cells))
        t_scan = best_of(repeats, lambda: scan.judge(sources, box))
        known = [judge.known_verdicts(k) for k in range(len(sources))]
        t_moves = best_of(repeats, lambda: moves.judge(sources, box, known))
    share = 100 * t_moves / t_feat
    row = (
        f"{task}\t{len(sources)}\t{len(data)}\t{moves.clicks}\t{t_feat:.3f}\t{t_eval:.3f}"
        f"\t{t_scan:.3f}\t{t_moves:.3f}\t{share:+.1f}\t{100 * t_moves / t_eval:+.1f}"
    )
    return row, share


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tasks", default=DEFAULT_TASKS)
    parser.add_argument("--demos", type=int, default=3)
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    print(
        "task\tfeatures\tclicks\tmoved_clicks\tfeaturize_s\tevaluate_s\tscan_order_s"
        "\tmoved_board_s\tadded_%\tof_evaluation_%"
    )
    shares = []
    for task in args.tasks.split(","):
        row, share = bench_task(task, args.demos, args.repeats)
        print(row, flush=True)
        shares.append(share)
    print(f"largest added share of featurizing time: {max(shares):+.1f}%")


if __name__ == "__main__":
    main()
