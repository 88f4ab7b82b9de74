"""Which held-out episodes the demonstrations can teach: the expert's cases they show.

A rule over the DSL's local programs learns a case of the expert only from demonstrations
that show it: on CheckmateTactic the direction in which the white king stands from the black
king (the mating click is the cell between them, named by that direction); on Chase the
rabbit's corner with what the expert does there (draw beside it, press an arrow) or the wait.
A turned test (``any_rotation``, the guided proposer's rotation family) is not tied to one
direction, and a demonstration's mirror image (a few-shot default) shows the
mirrored case, so the "other" column counts the episodes won beyond the cases shown.
For each Figure-3 draw of N demonstrations (seeds 0-9) this prints the cases shown, how many
held-out instances (10-19) need only shown cases (the expert's own rollout of each instance
lists its cases), and each method's held-out successes, as the sweep learns and evaluates
them (horizon 200, the unit's seed), on those instances and on the others.
Run:  python studies/diagnose_case_coverage.py CheckmateTactic 5 > results/offline/case_coverage_checkmate.txt
      python studies/diagnose_case_coverage.py Chase 5 > results/offline/case_coverage_chase.txt
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable

import numpy as np

from twolip.data import choose_demonstrations
from twolip.evaluation import evaluate
from twolip.games import Game, get_game
from twolip.games.rollout import rollout_codes
from twolip.learner import PolicyLearner
from twolip.pipeline import LearnSettings, learn_policy

STEPS = {(-1, 0): "up", (1, 0): "down", (0, -1): "left", (0, 1): "right"}
METHODS = {"dsl": {"proposer": "dsl", "programs": 2000}, "guided": {}}
HORIZON = 200


def _find(codes: np.ndarray, tokens: list[str], name: str) -> tuple[int, int]:
    r, c = np.argwhere(codes == tokens.index(name))[0]
    return int(r), int(c)


def checkmate_cases(game: Game, codes: np.ndarray) -> set[str]:
    """The white king's direction as seen from the black king."""
    tokens = list(game.tokens)
    (br, bc), (wr, wc) = _find(codes, tokens, "black_king"), _find(codes, tokens, "white_king")
    return {STEPS[(int(np.sign(wr - br)), int(np.sign(wc - bc)))]}


CORNERS = (
    ("top-left", (-1, -1)),
    ("top-right", (-1, 1)),
    ("bottom-left", (1, -1)),
    ("bottom-right", (1, 1)),
)
"""The expert's corner checks, in its order: a wall above or below, and one left or right."""


def _is_wall(codes: np.ndarray, wall: int, r: int, c: int) -> bool:
    h, w = codes.shape
    return 0 <= r < h and 0 <= c < w and codes[r, c] == wall


def chase_cases(game: Game, codes: np.ndarray) -> set[str]:
    """Along the expert's rollout: the rabbit's wall corner and the kind of click made there."""
    tokens = list(game.tokens)
    wall = tokens.index("wall")
    cases: set[str] = set()
    episode = rollout_codes(game, codes, game.expert_codes, HORIZON)
    for state, action in zip(episode.states, episode.actions, strict=False):
        r, c = _find(state, tokens, "target")
        corner = next(
            (
                name
                for name, (dr, dc) in CORNERS
                if _is_wall(state, wall, r + dr, c) and _is_wall(state, wall, r, c + dc)
            ),
            None,
        )
        clicked = tokens[state[action]]
        kind = "draw" if clicked == "empty" else clicked
        cases.add("wait" if corner is None else f"{corner}:{kind}")
    return cases


CASES: dict[str, Callable[[Game, np.ndarray], set[str]]] = {
    "CheckmateTactic": checkmate_cases,
    "Chase": chase_cases,
}


def main() -> None:
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("task", choices=sorted(CASES), help="the task whose cases are counted")
    ap.add_argument("num_demos", type=int, help="demonstrations per draw, e.g. 5")
    args = ap.parse_args()
    task, num_demos = args.task, args.num_demos
    game = get_game(task)
    canonical = game.canonical_codes()
    cases = [CASES[task](game, c) for c in canonical]
    test_ids = list(range(10, 20))
    print(f"{task}, {num_demos} demonstrations; cases of each held-out instance:")
    for i in test_ids:
        print(f"  {i}: {', '.join(sorted(cases[i]))}")
    header = "  ".join(f"{m} (taught / other)" for m in METHODS)
    print(f"seed  demonstrations    cases not shown{'':28s} taught  {header}")
    totals = {m: [0, 0] for m in METHODS}
    taught_total = 0
    every = set().union(*cases)
    for seed in range(10):
        ids = choose_demonstrations(num_demos, seed)
        shown = set().union(*(cases[i] for i in ids))
        taught = {i for i in test_ids if cases[i] <= shown}
        taught_total += len(taught)
        cells = []
        for method, changes in METHODS.items():
            settings = LearnSettings(workers=1, learner=PolicyLearner(seed=seed), **changes)
            policy = learn_policy(game.name, ids, settings).policy
            rep = evaluate(
                game,
                policy.act,
                [canonical[i] for i in test_ids],
                test_ids,
                split="test",
                horizon=HORIZON,
                seed=seed,
                abstains=policy.abstains,
            )
            won = {e.instance for e in rep.episodes if e.success}
            totals[method][0] += len(won & taught)
            totals[method][1] += len(won - taught)
            cells.append(f"{len(won & taught):2d} / {len(won - taught)}".ljust(len(method) + 17))
            policy.close()
        missing = ", ".join(sorted(every - shown)) or "-"
        print(f"{seed:4d}  {ids!s:17s} {missing:43s} {len(taught):6d}  " + "  ".join(cells))
        sys.stdout.flush()
    sums = "  ".join(f"{a:2d} / {b}".ljust(len(m) + 17) for m, (a, b) in totals.items())
    print(f"all   {'':17s} {'':43s} {taught_total:6d}  {sums}")


if __name__ == "__main__":
    main()
