"""Which role of the backup posterior helps or costs a 10-demonstration oracle policy.

At 10 demonstrations the MAP particle carries all the weight, so the posterior acts as the MAP
rule plus the backup posterior (``PolicyLearner.backoff``), which (1) decides where the rule
admits no cell and (2) breaks ties among the cells the rule admits. This learns the oracle's
policy from demonstrations 0-9 with and without the pair refit (``pair_features_above`` 20 and
None; learner seed 0) and rolls each out three ways on generated instances: as learned (both
roles), by the MAP rule alone (ties and abstentions uniform), and by the MAP rule with the
backup only where the rule admits no cell (role 1 alone).

Run:  python studies/diagnose_backup_ties.py [--task Chase] [--programs 2000]
      [--gen-seeds 777 4242 11 12 13 14] [--generated 100]
"""

from __future__ import annotations

import argparse
from collections.abc import Callable
from dataclasses import replace

import numpy as np

from twolip.evaluation import evaluate
from twolip.games import Action, CodeGrid, get_game
from twolip.learner import PolicyLearner
from twolip.pipeline import LearnSettings, learn_policy
from twolip.policy.learned import LearnedPolicy


def backup_where_abstaining(
    policy: LearnedPolicy,
) -> Callable[[CodeGrid, np.random.Generator], Action]:
    """Act by the MAP rule; the whole posterior only where the rule admits no cell."""
    alone = policy.with_map()

    def act(codes: CodeGrid, rng: np.random.Generator) -> Action:
        return alone.act(codes, rng) if alone.scores(codes).any() else policy.act(codes, rng)

    return act


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--task", default="Chase")
    ap.add_argument("--programs", type=int, default=2000)
    ap.add_argument("--gen-seeds", type=int, nargs="+", default=[777, 4242, 11, 12, 13, 14])
    ap.add_argument("--generated", type=int, default=100)
    args = ap.parse_args()
    game = get_game(args.task)
    base = LearnSettings(
        proposer="dsl", programs=args.programs, workers=1, learner=PolicyLearner(seed=0)
    )
    sets = [game.generate_codes(args.generated, np.random.default_rng(s)) for s in args.gen_seeds]
    print(f"{args.task}, oracle DSL, {args.programs} programs, demonstrations 0-9, seed 0")
    print(f"generated sets {args.gen_seeds}, {args.generated} each; wins per set and in all")
    for name, limit in (("no refit", None), ("pair refit", 20)):
        policy = learn_policy(
            args.task, list(range(10)), replace(base, pair_features_above=limit)
        ).policy
        modes = {
            "as learned": policy.act,
            "MAP alone": policy.with_map().act,
            "MAP, backup where it abstains": backup_where_abstaining(policy),
        }
        print(f"{name}: MAP rule {policy.map_particle.num_literals} literals")
        for mode, act in modes.items():
            wins = [
                evaluate(game, act, codes, list(range(len(codes))), split="generated").success
                for codes in sets
            ]
            print(f"  {mode:<30} {' '.join(f'{w:>3}' for w in wins)}  {sum(wins):>4}")
        policy.close()


if __name__ == "__main__":
    main()
