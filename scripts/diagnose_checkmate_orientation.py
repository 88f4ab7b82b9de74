"""Why CheckmateTactic stops near 0.84 at 5 demonstrations: the kings' orientation.

Every CheckmateTactic instance puts the black king on an edge with the white king two cells
away in one of four directions, and the mating click is the cell between them. A rule over
the DSL's local programs names that cell by a direction ("the cell below the black king"), so a
direction the demonstrations never show is a case the rule has not learned. For each
Figure-3 draw of 5 demonstrations (seeds 0-9) this prints the directions shown, and each
method's held-out successes (instances 10-19, horizon 200, the unit's seed, as the sweep
learns and evaluates them) on instances whose direction was shown and on the others.
Run:  python scripts/diagnose_checkmate_orientation.py > results/offline/checkmate_orientation.txt
"""

from __future__ import annotations

import numpy as np

from twolip.data import choose_demonstrations
from twolip.evaluation import evaluate
from twolip.games import get_game
from twolip.learner import PolicyLearner
from twolip.pipeline import LearnSettings, learn_policy

NAMES = {(-1, 0): "up", (1, 0): "down", (0, -1): "left", (0, 1): "right"}
METHODS = {"oracle-dsl": {"proposer": "dsl", "programs": 2000}, "twolip-guided": {}}


def direction(codes: np.ndarray, tokens: list[str]) -> str:
    """Where the white king stands as seen from the black king."""
    black = np.argwhere(codes == tokens.index("black_king"))[0]
    white = np.argwhere(codes == tokens.index("white_king"))[0]
    step = np.sign(white - black)
    return NAMES[(int(step[0]), int(step[1]))]


def main() -> None:
    game = get_game("CheckmateTactic")
    tokens = list(game.tokens)
    canonical = game.canonical_codes()
    test_ids = list(range(10, 20))
    dirs = [direction(c, tokens) for c in canonical]
    print("held-out directions:", " ".join(f"{i}:{dirs[i]}" for i in test_ids))
    print(
        "seed  demonstrations   shown                     bound  "
        + "  ".join(f"{m} (shown / other)" for m in METHODS)
    )
    totals = {m: [0, 0] for m in METHODS}
    bound_total = 0
    for seed in range(10):
        ids = choose_demonstrations(5, seed)
        shown = sorted({dirs[i] for i in ids})
        seen = [i for i in test_ids if dirs[i] in shown]
        bound_total += len(seen)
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
                seed=seed,
                abstains=policy.abstains,
            )
            won = {e.instance for e in rep.episodes if e.success}
            on_seen, on_other = len(won & set(seen)), len(won - set(seen))
            totals[method][0] += on_seen
            totals[method][1] += on_other
            cells.append(f"{on_seen:2d} / {on_other}".ljust(len(method) + 17))
            policy.close()
        print(
            f"{seed:4d}  {ids!s:16s} {','.join(shown):25s} {len(seen):5d}  " + "  ".join(cells),
            flush=True,
        )
    print(
        f"all   {'':16s} {'':25s} {bound_total:5d}  "
        + "  ".join(f"{a:2d} / {b}".ljust(len(m) + 17) for m, (a, b) in totals.items())
    )


if __name__ == "__main__":
    main()
