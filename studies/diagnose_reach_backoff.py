"""Where the 10-demonstration ReachForTheStar policies fail on generated instances.

The generator (``ReachForTheStar._draw_layout``) starts the agent too close to the star in a
quarter of its layouts, so the expert first has to walk away before building the stairs; no
canonical layout needs that (checked below), so no demonstration shows it. This script learns
the 10-demonstration policies (learner seed 0, default settings, as in ``results/generated100``)
and splits their successes on the same 100 generated instances (seed 2026) by whether the
layout needs that back-off: the stairs from the agent's column to the star's need at least one
column per row of height, so a layout needs it when the agent stands fewer columns from the
star than the star is rows above the floor the agent stands on, plus one.

Run:  nice -n 10 python studies/diagnose_reach_backoff.py > results/generated100/reach_backoff.txt
"""

from __future__ import annotations

import argparse

import numpy as np

from twolip.evaluation import evaluate
from twolip.games import CodeGrid, Game, get_game
from twolip.pipeline import LearnSettings, learn_policy
from twolip.splits import TRAIN_POOL, generated_split


def needs_back_off(game: Game, codes: CodeGrid) -> bool:
    """True when the agent starts closer to the star (in columns) than the stairs need."""
    (ar, ac), (sr, sc) = (
        tuple(np.argwhere(codes == game.tokens.index(t))[0]) for t in ("agent", "star")
    )
    return bool(abs(int(ac) - int(sc)) < int(ar) - int(sr) + 1)


def main() -> None:
    argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    ).parse_args()
    game = get_game("ReachForTheStar")
    hard = [needs_back_off(game, c) for c in game.canonical_codes()]
    print(f"canonical layouts that need a back-off: {sum(hard)} of {len(hard)}")
    split = generated_split(game, 100)
    kinds = np.array([needs_back_off(game, c) for c in split.codes])
    print(f"generated layouts (100, seed 2026) that need a back-off: {int(kinds.sum())}")
    print("method          all     original recipe   needs back-off")
    for method, proposer in (("guided", "guided"), ("dsl", "dsl")):
        settings = LearnSettings(proposer=proposer, workers=1)
        policy = learn_policy(game.name, list(TRAIN_POOL), settings).policy
        report = evaluate(game, policy.act, split.codes, split.ids, split="generated")
        won = np.array([e.success for e in report.episodes])
        easy, back = won[~kinds], won[kinds]
        print(
            f"{method:<15} {won.sum():>3}/{len(won)}  {easy.sum():>3}/{len(easy)} "
            f"({easy.mean():.2f})       {back.sum():>3}/{len(back)} ({back.mean():.2f})"
        )
        policy.close()


if __name__ == "__main__":
    main()
