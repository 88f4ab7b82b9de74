"""Steps per second of every game, replaying expert rollouts on the 20 canonical instances.

Columns: ``step_codes`` (the int8 hot path), ``step`` (the token-level API, which encodes and
decodes every step) and ``rollout`` (``expert_codes`` + ``step_codes``, what demonstrations and
generator checks pay). Run: ``python benchmarks/bench_games.py [--repeat N] [--tasks A B]``.
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable
from functools import partial

from twolip.games import Game, get_game, rollout_codes, task_names
from twolip.games.grids import Action, CodeGrid

Episode = tuple[CodeGrid, list[Action]]


def _episodes(game: Game) -> list[Episode]:
    return [
        (codes, rollout_codes(game, codes, game.expert_codes).actions)
        for codes in game.canonical_codes()
    ]


def _replay_codes(game: Game, episodes: list[Episode]) -> int:
    n = 0
    for codes, actions in episodes:
        state = codes
        for a in actions:
            state, _, _ = game.step_codes(state, a)
        n += len(actions)
    return n


def _replay_tokens(game: Game, episodes: list[Episode]) -> int:
    n = 0
    for codes, actions in episodes:
        grid = game.decode(codes)
        for a in actions:
            grid, _, _ = game.step(grid, a)
        n += len(actions)
    return n


def _rollouts(game: Game, episodes: list[Episode]) -> int:
    return sum(rollout_codes(game, codes, game.expert_codes).num_steps for codes, _ in episodes)


def _rate(run: Callable[[], int], repeat: int | None, budget: float) -> tuple[float, int]:
    """Steps per second; with ``repeat`` None, repeat until about ``budget`` seconds have passed."""
    steps, reps = 0, 0
    start = time.perf_counter()
    while True:
        steps += run()
        reps += 1
        elapsed = time.perf_counter() - start
        if (repeat is not None and reps >= repeat) or (repeat is None and elapsed >= budget):
            return steps / elapsed, reps


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--repeat",
        type=int,
        default=None,
        help="passes over the 20 instances per measurement (default: as many as fit --seconds)",
    )
    parser.add_argument(
        "--seconds", type=float, default=0.5, help="time per task and column without --repeat"
    )
    parser.add_argument("--tasks", nargs="+", default=list(task_names()), choices=task_names())
    args = parser.parse_args(argv)
    if args.repeat is not None and args.repeat < 1:
        parser.error("--repeat must be at least 1")
    budget = args.seconds / 3

    header = f"{'task':<16} {'steps/ep':>8} {'step_codes/s':>13} {'step/s':>10} {'rollout/s':>10} {'passes':>7}"
    print(header)
    print("-" * len(header))
    for task in args.tasks:
        try:
            game = get_game(task)
            episodes = _episodes(game)
        except ImportError as exc:
            print(f"{task:<16} not available ({exc})")
            continue
        mean_len = sum(len(a) for _, a in episodes) / len(episodes)
        fast, reps = _rate(partial(_replay_codes, game, episodes), args.repeat, budget)
        tokens, _ = _rate(partial(_replay_tokens, game, episodes), args.repeat, budget)
        roll, _ = _rate(partial(_rollouts, game, episodes), args.repeat, budget)
        print(
            f"{task:<16} {mean_len:>8.1f} {fast:>13,.0f} {tokens:>10,.0f} {roll:>10,.0f} {reps:>7}"
        )


if __name__ == "__main__":
    main()
